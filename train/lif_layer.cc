// Leaky integrate-and-fire over time with backpropagation through time. Forward is the
// reference's update in its float order (TO_ZERO: v = ((v * decay) * (1 - s)) + I); backward
// follows every path autograd would, including through the reset term's previous spike.
#include <algorithm>
#include <cmath>

#include "train/layers.h"

namespace taxel::train {
namespace {

class LifLayer final : public TrainLayer {
 public:
  LifLayer(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike)
      : TrainLayer(name), lif_(lif), spike_(spike) {}

  void Forward(const Activation& in, Activation& out, Mode mode) override {
    out.Resize(in.batch, in.steps, in.width);
    membrane_.resize(in.values.size());
    // The rectangular surrogate is recomputed from the membrane in Backward; only the smooth
    // stand-in keeps it (saving a pass over the largest array of the step).
    const bool listing = spike_.kind == SpikeFunction::kStepWithRectangularSurrogate;
    if (!listing) surrogate_.resize(in.values.size());
    const uint32_t w = in.width;
    const float decay = lif_.decay, threshold = lif_.threshold;
    const bool to_zero = lif_.reset != ir::LifReset::kSubtract;
    if (listing) {
      out.binary = true;
      // Room for every entry plus the branch-free write; kept (not shrunk) between calls.
      if (out.active.size() < in.values.size() + 1) out.active.resize(in.values.size() + 1);
      out.active_begin.assign(in.rows() + 1, 0);
      surrogate_nonzero_.words_per_row = (in.width + 31) / 32;
      surrogate_nonzero_.words.resize(in.rows() * surrogate_nonzero_.words_per_row);
    }
    size_t listed = 0;
    const std::vector<float> zeros(w, 0.f);
    for (uint32_t b = 0; b < in.batch; ++b) {
      for (uint32_t t = 0; t < in.steps; ++t) {
        const size_t r = size_t{b} * in.steps + t;
        const float* current = in.row(r);
        float* v = membrane_.data() + r * w;
        float* s = out.row(r);
        float* d = listing ? nullptr : surrogate_.data() + r * w;
        const float* v_prev = t == 0 ? zeros.data() : v - w;
        const float* s_prev = t == 0 ? zeros.data() : s - w;
        if (to_zero) {
          for (uint32_t i = 0; i < w; ++i) v[i] = ((v_prev[i] * decay) * (1.f - s_prev[i])) + current[i];
        } else {
          for (uint32_t i = 0; i < w; ++i) v[i] = (v_prev[i] - threshold * s_prev[i]) * decay + current[i];
        }
        if (listing) {
          const float half_width = spike_.surrogate_half_width;
          for (uint32_t i = 0; i < w; ++i) s[i] = v[i] > threshold ? 1.f : 0.f;
          // The lists for the layer above and for backward, while the row is in cache. Spikes are
          // sparse: 16 entries without one are skipped at once.
          uint32_t i = 0;
          for (; i + 16 <= w; i += 16) {
            int any = 0;
            for (uint32_t j = 0; j < 16; ++j) any |= s[i + j] != 0.f;
            if (!any) continue;
            for (uint32_t j = 0; j < 16; ++j) {
              out.active[listed] = i + j;
              listed += s[i + j] != 0.f;
            }
          }
          for (; i < w; ++i) {
            out.active[listed] = i;
            listed += s[i] != 0.f;
          }
          out.active_begin[r + 1] = static_cast<uint32_t>(listed);
          // Which gradients backward will use: not needed to evaluate.
          uint32_t* bits = surrogate_nonzero_.words.data() + r * surrogate_nonzero_.words_per_row;
          for (uint32_t word = 0; mode == Mode::kTrain && word < surrogate_nonzero_.words_per_row; ++word) {
            const uint32_t first = word * 32, count = std::min(32u, w - first);
            uint32_t packed = 0;
            for (uint32_t j = 0; j < count; ++j) {
              packed |= static_cast<uint32_t>(std::fabs(v[first + j] - threshold) < half_width) << j;
            }
            bits[word] = packed;
          }
        } else {
          for (uint32_t i = 0; i < w; ++i) {
            const double sig = 1.0 / (1.0 + std::exp(-(double{v[i]} - threshold) / spike_.smooth_width));
            s[i] = static_cast<float>(sig);
            d[i] = static_cast<float>(sig * (1.0 - sig) / spike_.smooth_width);
          }
        }
      }
    }
  }

  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t w = in.width;
    const float decay = lif_.decay, threshold = lif_.threshold;
    const bool to_zero = lif_.reset != ir::LifReset::kSubtract;
    const bool step = spike_.kind == SpikeFunction::kStepWithRectangularSurrogate;
    const float half_width = spike_.surrogate_half_width;
    std::vector<float> next(w);  // dL/dv at t + 1
    for (uint32_t b = 0; b < in.batch; ++b) {
      std::fill(next.begin(), next.end(), 0.f);
      for (uint32_t t = in.steps; t-- > 0;) {
        const size_t r = size_t{b} * in.steps + t;
        const float* v = membrane_.data() + r * w;
        const float* s = out.row(r);
        const float* d = step ? nullptr : surrogate_.data() + r * w;
        const float* g = grad_out + r * w;
        float* gi = grad_in + r * w;
        // v[t+1] depends on v[t] and s[t] through the leak and the reset.
        auto update = [&](uint32_t i, float surrogate) {
          const float dv_next_dv = to_zero ? decay * (1.f - s[i]) : decay;
          const float dv_next_ds = to_zero ? -decay * v[i] : -threshold * decay;
          const float gs = g[i] + next[i] * dv_next_ds;
          const float gv = next[i] * dv_next_dv + gs * surrogate;
          gi[i] = gv;
          next[i] = gv;
        };
        if (step) {
          for (uint32_t i = 0; i < w; ++i) update(i, std::fabs(v[i] - threshold) < half_width ? 1.f : 0.f);
        } else {
          for (uint32_t i = 0; i < w; ++i) update(i, d[i]);
        }
      }
    }
  }

  const RowBits* output_gradient_needed() const override {
    // Only the rectangular surrogate is zero often enough to be worth skipping.
    return spike_.kind == SpikeFunction::kStepWithRectangularSurrogate ? &surrogate_nonzero_ : nullptr;
  }

  void WriteBack(ir::LayerKind&) const override {}

 private:
  ir::Lif lif_;
  SpikeFunction spike_;
  std::vector<float> membrane_;   // [rows][width]
  std::vector<float> surrogate_;  // ds/dv
  RowBits surrogate_nonzero_;     // where ds/dv != 0
};

}  // namespace

std::unique_ptr<TrainLayer> MakeLif(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike) {
  return std::make_unique<LifLayer>(name, lif, spike);
}

}  // namespace taxel::train
