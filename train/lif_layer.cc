// Leaky integrate-and-fire over time with backpropagation through time. Forward is the
// reference's update in its float order (TO_ZERO: v = ((v * decay) * (1 - s)) + I); backward
// follows every path autograd would, including through the reset term's previous spike.
#include <cmath>

#include "train/layers.h"

namespace taxel::train {
namespace {

class LifLayer final : public TrainLayer {
 public:
  LifLayer(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike)
      : TrainLayer(name), lif_(lif), spike_(spike) {}

  void Forward(const Activation& in, Activation& out, Mode) override {
    out.Resize(in.batch, in.steps, in.width);
    membrane_.resize(in.values.size());
    surrogate_.resize(in.values.size());
    const uint32_t w = in.width;
    const float decay = lif_.decay, threshold = lif_.threshold;
    const bool to_zero = lif_.reset != ir::LifReset::kSubtract;
    for (uint32_t b = 0; b < in.batch; ++b) {
      for (uint32_t t = 0; t < in.steps; ++t) {
        const size_t r = size_t{b} * in.steps + t;
        const float* current = in.row(r);
        float* v = membrane_.data() + r * w;
        float* s = out.row(r);
        float* d = surrogate_.data() + r * w;
        const float* v_prev = t == 0 ? nullptr : v - w;
        const float* s_prev = t == 0 ? nullptr : s - w;
        for (uint32_t i = 0; i < w; ++i) {
          const float vp = v_prev ? v_prev[i] : 0.f, sp = s_prev ? s_prev[i] : 0.f;
          v[i] = to_zero ? ((vp * decay) * (1.f - sp)) + current[i] : (vp - threshold * sp) * decay + current[i];
        }
        if (spike_.kind == SpikeFunction::kStepWithRectangularSurrogate) {
          for (uint32_t i = 0; i < w; ++i) {
            s[i] = v[i] > threshold ? 1.f : 0.f;
            d[i] = std::fabs(v[i] - threshold) < spike_.surrogate_half_width ? 1.f : 0.f;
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
    if (spike_.kind == SpikeFunction::kStepWithRectangularSurrogate) out.ListActive();
  }

  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const float*) override {
    const uint32_t w = in.width;
    const float decay = lif_.decay, threshold = lif_.threshold;
    const bool to_zero = lif_.reset != ir::LifReset::kSubtract;
    std::vector<float> next(w);  // dL/dv at t + 1
    for (uint32_t b = 0; b < in.batch; ++b) {
      std::fill(next.begin(), next.end(), 0.f);
      for (uint32_t t = in.steps; t-- > 0;) {
        const size_t r = size_t{b} * in.steps + t;
        const float* v = membrane_.data() + r * w;
        const float* s = out.row(r);
        const float* d = surrogate_.data() + r * w;
        const float* g = grad_out + r * w;
        float* gi = grad_in + r * w;
        for (uint32_t i = 0; i < w; ++i) {
          // v[t+1] depends on v[t] and s[t] through the leak and the reset.
          const float dv_next_dv = to_zero ? decay * (1.f - s[i]) : decay;
          const float dv_next_ds = to_zero ? -decay * v[i] : -threshold * decay;
          const float gs = g[i] + next[i] * dv_next_ds;
          const float gv = next[i] * dv_next_dv + gs * d[i];
          gi[i] = gv;
          next[i] = gv;
        }
      }
    }
  }

  const float* output_gradient_mask() const override {
    // Only the rectangular surrogate is zero often enough to be worth skipping.
    return spike_.kind == SpikeFunction::kStepWithRectangularSurrogate ? surrogate_.data() : nullptr;
  }

  void WriteBack(ir::LayerKind&) const override {}

 private:
  ir::Lif lif_;
  SpikeFunction spike_;
  std::vector<float> membrane_;   // [rows][width]
  std::vector<float> surrogate_;  // ds/dv
};

}  // namespace

std::unique_ptr<TrainLayer> MakeLif(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike) {
  return std::make_unique<LifLayer>(name, lif, spike);
}

}  // namespace taxel::train
