// What a training run is configured with, apart from the trainers themselves: the spike
// function and its surrogate, the network's fast paths and threads, and the augmentation of
// training samples. A public header (installed with the train component): no layer internals.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace taxel::train {

struct SpikeFunction {
  enum Kind { kStepWithRectangularSurrogate, kSmooth } kind = kStepWithRectangularSurrogate;
  float surrogate_half_width = 0.5f;  // |v - threshold| < this passes gradient 1
  float smooth_width = 0.1f;
};

struct NetworkOptions {
  SpikeFunction spike;
  float batch_norm_momentum = 0.1f;
  // Train each LIF layer's decay and threshold along with the weights (PLIF-style).
  bool learn_lif_parameters = false;
  // Compute input gradients of linear layers only where the LIF below uses them (its surrogate
  // is nonzero). Off gives the plain dense computation, for tests of the skip.
  bool skip_unused_input_gradients = true;
  // Let a LIF layer take a linear layer's input gradient block by block instead of as an array
  // (TrainLayer::BackwardThroughKernel). The same bits either way; off is the plain layer-by-layer
  // pass, for tests and the benchmarks' reference.
  bool fuse_linear_into_lif_backward = true;
  // Register-accumulator kernels where the shape has them: the graph conv's per-node products
  // (tag_conv_kernels.h) and the linear layers' binary forward and weight gradient at widths 128
  // and 256; off: the plain loops. The same bits either way.
  bool register_kernels = true;
  // Threads for one step. Every layer cuts its work by outputs, so any count gives the same bits.
  unsigned threads = 1;
};

struct Augmentation {
  uint32_t max_shift = 0;       // the whole sample moved by s in [-max_shift, max_shift] bins, zero-filled
  uint32_t jitter = 0;          // each spike moved by d in [-jitter, jitter] bins on its own
  double taxel_dropout = 0.0;   // each taxel silenced for the whole sample with this probability
  double polarity_flip = 0.0;   // each spike moved to the other channel (2-channel inputs) with this probability
  // Half of the samples mirrored across this axis of the sensor layout ('x' or 'y'; 0: none).
  // Trainer::Create resolves it into `mirror` with MirrorPermutation.
  char mirror_axis = 0;
  // A taxel permutation (taxel i's events go to mirror[i]), applied to half of the samples; empty:
  // none.
  std::vector<uint32_t> mirror;

  bool enabled() const {
    return max_shift > 0 || jitter > 0 || taxel_dropout > 0 || polarity_flip > 0 || mirror_axis != 0 ||
           !mirror.empty();
  }
  // The options as one line, for run identities and model descriptions ("none" when disabled).
  std::string Describe() const;
};

}  // namespace taxel::train
