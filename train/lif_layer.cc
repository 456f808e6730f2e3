// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Leaky integrate-and-fire over time with backpropagation through time. Forward is the
// reference's update in its float order (TO_ZERO: v = ((v * decay) * (1 - s)) + I); backward
// follows every path autograd would, including through the reset term's previous spike.
#include <algorithm>
#include <cmath>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "executor/lif_update.h"
#include "train/layers.h"

namespace taxel::train {
namespace {

// One neuron's step of backpropagation through time: v[t+1] depends on v[t] and s[t] through the
// leak and the reset. `next` is dL/dv[t+1] on entry and dL/dv[t] on return.
struct BackwardStep {
  float decay, threshold;
  bool to_zero;

  // dL/ds[t]: the spike's own gradient and its path through v[t+1]'s reset.
  float SpikeGradient(float v, float grad_s, float next) const {
    const float dv_next_ds = to_zero ? -decay * v : -threshold * decay;
    return grad_s + next * dv_next_ds;
  }

  void operator()(float v, float s, float grad_s, float surrogate, float& next, float& grad_in) const {
    const float dv_next_dv = to_zero ? decay * (1.f - s) : decay;
    const float gs = SpikeGradient(v, grad_s, next);
    const float gv = next * dv_next_dv + gs * surrogate;
    grad_in = gv;
    next = gv;
  }
};

// One row (time step) of the rectangular-surrogate forward over neurons [first, last), `first` a
// multiple of 32: membranes and spikes in the reference's float order (TO_ZERO: ((v * decay) *
// (1 - s)) + I), then for each 32 neurons a word of spike bits and a word of where the surrogate
// is nonzero (|v - threshold| < half width), bit i for neuron 32 word + i.
struct LifStep {
  float decay, threshold;
  bool to_zero;
  float half_width;

  // The membranes of neurons [first, last) at one step; previous_v null at the first step.
  void Membrane(const float* current, const float* previous_v, const float* previous_s, size_t first, size_t last,
                float* v) const {
    if (previous_v == nullptr) {
      for (size_t i = first; i < last; ++i) v[i] = current[i];  // v and s start at 0
    } else if (to_zero) {
      for (size_t i = first; i < last; ++i) v[i] = kernels::LifToZero(previous_v[i], previous_s[i], current[i], decay);
    } else {
      for (size_t i = first; i < last; ++i) {
        v[i] = kernels::LifSubtract(previous_v[i], previous_s[i], current[i], decay, threshold);
      }
    }
  }

  void Row(const float* current, const float* previous_v, const float* previous_s, uint32_t first, uint32_t last,
           float* v, float* s, uint32_t* spike_words, uint32_t* surrogate_words) const {
    Membrane(current, previous_v, previous_s, first, last, v);
    for (uint32_t i = first; i < last; ++i) s[i] = v[i] > threshold ? 1.f : 0.f;
    for (uint32_t base = first; base < last; base += 32) {
      const uint32_t word = base / 32;
      const uint32_t size = std::min(32u, last - base);
#if defined(__AVX512F__)
      if (size == 32) {
        const __m512 low = _mm512_loadu_ps(v + base), high = _mm512_loadu_ps(v + base + 16);
        const __m512 th = _mm512_set1_ps(threshold), hw = _mm512_set1_ps(half_width);
        spike_words[word] = uint32_t{_mm512_cmp_ps_mask(low, th, _CMP_GT_OQ)} |
                            uint32_t{_mm512_cmp_ps_mask(high, th, _CMP_GT_OQ)} << 16;
        surrogate_words[word] = uint32_t{_mm512_cmp_ps_mask(_mm512_abs_ps(_mm512_sub_ps(low, th)), hw, _CMP_LT_OQ)} |
                                uint32_t{_mm512_cmp_ps_mask(_mm512_abs_ps(_mm512_sub_ps(high, th)), hw, _CMP_LT_OQ)} << 16;
        continue;
      }
#endif
      uint32_t spikes = 0, surrogate = 0;
      for (uint32_t j = 0; j < size; ++j) {
        spikes |= static_cast<uint32_t>(v[base + j] > threshold) << j;
        surrogate |= static_cast<uint32_t>(std::fabs(v[base + j] - threshold) < half_width) << j;
      }
      spike_words[word] = spikes;
      surrogate_words[word] = surrogate;
    }
  }
};

// The gradient of the loss with respect to the layer's decay and threshold, from one neuron's
// step of backpropagation through time (called before BackwardStep, with `next` = dL/dv[t+1]):
// the transition v[t] -> v[t+1] uses the decay (and, for SUBTRACT, the threshold), and the spike
// s[t] = H(v[t] - threshold) uses the threshold through the surrogate.
struct ParameterGradientStep {
  BackwardStep step;

  void operator()(float v, float s, float grad_s, float surrogate, float next, double& grad_decay,
                  double& grad_threshold) const {
    grad_decay += double{next} * (step.to_zero ? v * (1.f - s) : v - step.threshold * s);
    grad_threshold -= double{step.SpikeGradient(v, grad_s, next)} * surrogate;
    if (!step.to_zero) grad_threshold -= double{next} * step.decay * s;
  }
};

class LifLayer final : public TrainLayer {
 public:
  LifLayer(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike, bool learn)
      : TrainLayer(name), lif_(lif), spike_(spike), learn_(learn) {
    decay_ = Parameter{name + ".decay", {lif.decay}, {0.f}};
    threshold_ = Parameter{name + ".threshold", {lif.threshold}, {0.f}};
  }

  std::vector<Parameter*> parameters() override {
    if (!learn_) return {};
    return {&decay_, &threshold_};
  }

  void Forward(const Activation& in, Activation& out, Mode) override {
    if (learn_) {
      // Kept where the IR's validation accepts them: a decay in [0, 1], a positive threshold.
      lif_.decay = std::clamp(decay_.value[0], 0.f, 1.f);
      lif_.threshold = std::max(threshold_.value[0], 1e-3f);
    }
    out.Resize(in.batch, in.steps, in.width);
    membrane_.resize(in.values.size());
    if (spike_.kind == SpikeFunction::kStepWithRectangularSurrogate) {
      ForwardRectangular(in, out);
    } else {
      ForwardSmooth(in, out);
    }
  }

  // One pass over the membranes: a piece of whole 32-neuron words runs the time axis, writing the
  // membranes and spikes and, as bits, the spikes and where the surrogate is nonzero (the
  // gradients Backward will use; in evaluation too, since they cost next to nothing beside the
  // spike bits); the spike lists for the layer above come from the bits.
  void ForwardRectangular(const Activation& in, Activation& out) {
    const uint32_t w = in.width;
    const uint32_t words = (w + 31) / 32;
    const LifStep step{lif_.decay, lif_.threshold, lif_.reset != ir::LifReset::kSubtract,
                       spike_.surrogate_half_width};
    out.binary = true;
    // Room for every entry; kept (not shrunk) between calls.
    if (out.active.size() < in.values.size()) out.active.resize(in.values.size());
    out.active_begin.assign(in.rows() + 1, 0);
    spikes_.words_per_row = words;
    spikes_.words.resize(in.rows() * words);
    surrogate_nonzero_.words_per_row = words;
    surrogate_nonzero_.words.resize(in.rows() * words);
    For(words, [&](size_t first_word, size_t last_word) {
      const uint32_t first = static_cast<uint32_t>(first_word) * 32;
      const uint32_t last = std::min(w, static_cast<uint32_t>(last_word) * 32);
      for (uint32_t b = 0; b < in.batch; ++b) {
        for (uint32_t t = 0; t < in.steps; ++t) {
          const size_t r = size_t{b} * in.steps + t;
          const float* previous_v = t == 0 ? nullptr : membrane_.data() + (r - 1) * w;
          const float* previous_s = t == 0 ? nullptr : out.row(r - 1);
          step.Row(in.row(r), previous_v, previous_s, first, last, membrane_.data() + r * w, out.row(r),
                   spikes_.words.data() + r * words, surrogate_nonzero_.words.data() + r * words);
        }
      }
    }, 2);
    const size_t rows = in.rows();
    for (size_t r = 0; r < rows; ++r) {
      const uint32_t* bits = spikes_.words.data() + r * words;
      uint32_t count = 0;
      for (uint32_t word = 0; word < words; ++word) count += static_cast<uint32_t>(__builtin_popcount(bits[word]));
      out.active_begin[r + 1] = out.active_begin[r] + count;
    }
    For(rows, [&](size_t first, size_t last) {
      for (size_t r = first; r < last; ++r) {
        const uint32_t* bits = spikes_.words.data() + r * words;
        uint32_t* list = out.active.data() + out.active_begin[r];
        for (uint32_t word = 0; word < words; ++word) {
          for (uint32_t set = bits[word]; set != 0; set &= set - 1) {
            *list++ = word * 32 + static_cast<uint32_t>(__builtin_ctz(set));
          }
        }
      }
    }, 16);
  }

  // The smooth stand-in for tests: the sigmoid and its derivative in double.
  void ForwardSmooth(const Activation& in, Activation& out) {
    surrogate_.resize(in.values.size());
    const uint32_t w = in.width;
    const float threshold = lif_.threshold;
    const LifStep step{lif_.decay, threshold, lif_.reset != ir::LifReset::kSubtract, spike_.surrogate_half_width};
    For(w, [&](size_t first, size_t last) {
      for (uint32_t b = 0; b < in.batch; ++b) {
        for (uint32_t t = 0; t < in.steps; ++t) {
          const size_t r = size_t{b} * in.steps + t;
          float* v = membrane_.data() + r * w;
          float* s = out.row(r);
          step.Membrane(in.row(r), t == 0 ? nullptr : v - w, s - w, first, last, v);
          float* d = surrogate_.data() + r * w;
          for (size_t i = first; i < last; ++i) {
            const double sig = 1.0 / (1.0 + std::exp(-(double{v[i]} - threshold) / spike_.smooth_width));
            s[i] = static_cast<float>(sig);
            d[i] = static_cast<float>(sig * (1.0 - sig) / spike_.smooth_width);
          }
        }
      }
    }, 64);
  }

  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t w = in.width;
    const BackwardStep step{lif_.decay, lif_.threshold, lif_.reset != ir::LifReset::kSubtract};
    const ParameterGradientStep parameter_step{step};
    const bool rectangular = spike_.kind == SpikeFunction::kStepWithRectangularSurrogate;
    const float half_width = spike_.surrogate_half_width;
    StartParameterGradients(w);
    For(w, [&](size_t first, size_t last) {
      std::vector<float> next(w);  // dL/dv at t + 1
      for (uint32_t b = 0; b < in.batch; ++b) {
        std::fill(next.begin(), next.end(), 0.f);
        for (uint32_t t = in.steps; t-- > 0;) {
          const size_t r = size_t{b} * in.steps + t;
          const float* v = membrane_.data() + r * w;
          const float* s = out.row(r);
          const float* g = grad_out + r * w;
          float* gi = grad_in + r * w;
          for (size_t i = first; i < last; ++i) {
            const float surrogate = rectangular ? (std::fabs(v[i] - step.threshold) < half_width ? 1.f : 0.f)
                                                : surrogate_[r * w + i];
            if (learn_) parameter_step(v[i], s[i], g[i], surrogate, next[i], grad_decay_[i], grad_threshold_[i]);
            step(v[i], s[i], g[i], surrogate, next[i], gi[i]);
          }
        }
      }
    }, 64);
    FinishParameterGradients();
  }

  bool takes_input_gradient_kernel() const override {
    return spike_.kind == SpikeFunction::kStepWithRectangularSurrogate;
  }

  // Backward's rectangular case, 32 neurons at a time over the whole time axis: the 32 output
  // gradients of a step come from the kernel into a buffer on the stack where the surrogate is
  // nonzero (its bits are the kernel's `needed`) and are 0 elsewhere, as in Backward's array.
  void BackwardThroughKernel(const Activation& in, const Activation& out, const LinearInputGradient& kernel,
                             float* grad_in) override {
    const uint32_t w = in.width;
    const uint32_t words = surrogate_nonzero_.words_per_row;
    const BackwardStep step{lif_.decay, lif_.threshold, lif_.reset != ir::LifReset::kSubtract};
    const ParameterGradientStep parameter_step{step};
    StartParameterGradients(w);
    For(words, [&](size_t first_block, size_t last_block) {
      float g[32], next[32];
      for (size_t block = first_block; block < last_block; ++block) {
        const uint32_t base = static_cast<uint32_t>(block) * 32, size = std::min(32u, w - base);
        for (uint32_t b = 0; b < in.batch; ++b) {
          std::fill(next, next + 32, 0.f);
          for (uint32_t t = in.steps; t-- > 0;) {
            const size_t r = size_t{b} * in.steps + t;
            const uint32_t needed = surrogate_nonzero_.words[r * words + block];
            std::fill(g, g + 32, 0.f);
            kernel.Block(r, static_cast<uint32_t>(block), needed, g);
            const float* v = membrane_.data() + r * w + base;
            const float* s = out.row(r) + base;
            float* gi = grad_in + r * w + base;
            for (uint32_t i = 0; i < size; ++i) {
              const float surrogate = (needed >> i) & 1u ? 1.f : 0.f;
              if (learn_) {
                parameter_step(v[i], s[i], g[i], surrogate, next[i], grad_decay_[base + i], grad_threshold_[base + i]);
              }
              step(v[i], s[i], g[i], surrogate, next[i], gi[i]);
            }
          }
        }
      }
    });
    FinishParameterGradients();
  }

  const RowBits* output_gradient_needed() const override {
    // Only the rectangular surrogate is zero often enough to be worth skipping.
    return spike_.kind == SpikeFunction::kStepWithRectangularSurrogate ? &surrogate_nonzero_ : nullptr;
  }

  void WriteBack(ir::LayerKind& kind) const override {
    if (!learn_) return;
    auto& lif = std::get<ir::Lif>(kind);
    lif.decay = lif_.decay;
    lif.threshold = lif_.threshold;
  }

 private:
  // Per-neuron sums (over batch and time), then one sum over neurons in index order: the same
  // bits for any split of the neurons over threads.
  void StartParameterGradients(uint32_t width) {
    if (!learn_) return;
    grad_decay_.assign(width, 0.0);
    grad_threshold_.assign(width, 0.0);
  }
  void FinishParameterGradients() {
    if (!learn_) return;
    double decay = 0, threshold = 0;
    for (size_t i = 0; i < grad_decay_.size(); ++i) decay += grad_decay_[i], threshold += grad_threshold_[i];
    // A clamped value does not move with its parameter.
    const bool decay_free = decay_.value[0] > 0.f && decay_.value[0] < 1.f;
    const bool threshold_free = threshold_.value[0] > 1e-3f;
    decay_.grad[0] += decay_free ? static_cast<float>(decay) : 0.f;
    threshold_.grad[0] += threshold_free ? static_cast<float>(threshold) : 0.f;
  }

  ir::Lif lif_;
  SpikeFunction spike_;
  bool learn_ = false;
  Parameter decay_, threshold_;
  std::vector<double> grad_decay_, grad_threshold_;
  std::vector<float> membrane_;   // [rows][width]
  std::vector<float> surrogate_;  // ds/dv
  RowBits surrogate_nonzero_;     // where ds/dv != 0
  RowBits spikes_;                // where the output is 1
};

}  // namespace

std::unique_ptr<TrainLayer> MakeLif(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike,
                                    bool learn_parameters) {
  return std::make_unique<LifLayer>(name, lif, spike, learn_parameters);
}

}  // namespace taxel::train
