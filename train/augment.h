// Training-time augmentation of event samples [taxels][channels][T] of 0/1 spikes. Each sample of
// each step is transformed with its own random stream, drawn from (seed, epoch, position in the
// epoch) alone, so a resumed run, any thread count and any batch size see the same samples.
// Evaluation never augments. Every transform keeps the input binary.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "support/status.h"
#include "train/train_options.h"

namespace taxel::train {


// Checks the probabilities and the permutation against the sample shape.
Status CheckAugmentation(const Augmentation& augmentation, uint32_t taxels, uint32_t channels, uint32_t time_bins);

// Writes the augmented `in` to `out` (both [taxels][channels][time_bins]; they must not overlap).
void AugmentSample(const Augmentation& augmentation, const float* in, float* out, uint32_t taxels, uint32_t channels,
                   uint32_t time_bins, uint64_t seed, uint32_t epoch, uint64_t position);

// The permutation that mirrors the layout across the x axis (y -> -y) or the y axis (x -> -x):
// each taxel goes to the taxel at its mirrored position, within `tolerance`. Refused, with the
// taxel that has no partner or the edge that is not mapped onto an edge, unless the mirror maps
// every taxel to one and the graph's edge set (undirected) onto itself: only then does a mirrored
// sample look like a touch on the same sensor.
struct LayoutEdge {
  uint32_t a = 0, b = 0;
};
Expected<std::vector<uint32_t>> MirrorPermutation(const std::vector<float>& x, const std::vector<float>& y,
                                                  const std::vector<LayoutEdge>& edges, char axis, float tolerance);

}  // namespace taxel::train
