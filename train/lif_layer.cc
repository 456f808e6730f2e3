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
    // Neurons are independent: pieces of columns run the whole time axis.
    For(w, [&](size_t first, size_t last) {
      for (uint32_t b = 0; b < in.batch; ++b) {
        for (uint32_t t = 0; t < in.steps; ++t) {
          const size_t r = size_t{b} * in.steps + t;
          const float* current = in.row(r);
          float* v = membrane_.data() + r * w;
          float* s = out.row(r);
          if (t == 0) {
            for (size_t i = first; i < last; ++i) v[i] = current[i];  // v and s start at 0
          } else if (to_zero) {
            const float* v_prev = v - w;
            const float* s_prev = s - w;
            for (size_t i = first; i < last; ++i) v[i] = ((v_prev[i] * decay) * (1.f - s_prev[i])) + current[i];
          } else {
            const float* v_prev = v - w;
            const float* s_prev = s - w;
            for (size_t i = first; i < last; ++i) v[i] = (v_prev[i] - threshold * s_prev[i]) * decay + current[i];
          }
          if (listing) {
            for (size_t i = first; i < last; ++i) s[i] = v[i] > threshold ? 1.f : 0.f;
          } else {
            float* d = surrogate_.data() + r * w;
            for (size_t i = first; i < last; ++i) {
              const double sig = 1.0 / (1.0 + std::exp(-(double{v[i]} - threshold) / spike_.smooth_width));
              s[i] = static_cast<float>(sig);
              d[i] = static_cast<float>(sig * (1.0 - sig) / spike_.smooth_width);
            }
          }
        }
      }
    }, 64);
    if (!listing) return;
    // The spike lists for the layer above and, in training, which gradients backward will use;
    // rows are independent once each knows where its list starts.
    const size_t rows = in.rows();
    const float half_width = spike_.surrogate_half_width;
    For(rows, [&](size_t first, size_t last) {
      for (size_t r = first; r < last; ++r) {
        const float* s = out.row(r);
        uint32_t count = 0;
        for (uint32_t i = 0; i < w; ++i) count += s[i] != 0.f;
        out.active_begin[r + 1] = count;
        if (mode != Mode::kTrain) continue;
        const float* v = membrane_.data() + r * w;
        uint32_t* bits = surrogate_nonzero_.words.data() + r * surrogate_nonzero_.words_per_row;
        for (uint32_t word = 0; word < surrogate_nonzero_.words_per_row; ++word) {
          const uint32_t base = word * 32, size = std::min(32u, w - base);
          uint32_t packed = 0;
          for (uint32_t j = 0; j < size; ++j) {
            packed |= static_cast<uint32_t>(std::fabs(v[base + j] - threshold) < half_width) << j;
          }
          bits[word] = packed;
        }
      }
    }, 16);
    for (size_t r = 0; r < rows; ++r) out.active_begin[r + 1] += out.active_begin[r];
    For(rows, [&](size_t first, size_t last) {
      // The branch-free fill writes one slot past a row's list, which is the next row's first: a
      // piece fills its own scratch and copies the list out.
      std::vector<uint32_t> scratch(w + 1);
      for (size_t r = first; r < last; ++r) {
        const float* s = out.row(r);
        uint32_t* list = scratch.data();
        uint32_t listed = 0;
        // Spikes are sparse: 16 entries without one are skipped at once.
        uint32_t i = 0;
        for (; i + 16 <= w; i += 16) {
          int any = 0;
          for (uint32_t j = 0; j < 16; ++j) any |= s[i + j] != 0.f;
          if (!any) continue;
          for (uint32_t j = 0; j < 16; ++j) {
            list[listed] = i + j;
            listed += s[i + j] != 0.f;
          }
        }
        for (; i < w; ++i) {
          list[listed] = i;
          listed += s[i] != 0.f;
        }
        std::copy(list, list + listed, out.active.data() + out.active_begin[r]);
      }
    }, 16);
  }

  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t w = in.width;
    const float decay = lif_.decay, threshold = lif_.threshold;
    const bool to_zero = lif_.reset != ir::LifReset::kSubtract;
    const bool step = spike_.kind == SpikeFunction::kStepWithRectangularSurrogate;
    const float half_width = spike_.surrogate_half_width;
    For(w, [&](size_t first, size_t last) {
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
          auto update = [&](size_t i, float surrogate) {
            const float dv_next_dv = to_zero ? decay * (1.f - s[i]) : decay;
            const float dv_next_ds = to_zero ? -decay * v[i] : -threshold * decay;
            const float gs = g[i] + next[i] * dv_next_ds;
            const float gv = next[i] * dv_next_dv + gs * surrogate;
            gi[i] = gv;
            next[i] = gv;
          };
          if (step) {
            for (size_t i = first; i < last; ++i) update(i, std::fabs(v[i] - threshold) < half_width ? 1.f : 0.f);
          } else {
            for (size_t i = first; i < last; ++i) update(i, d[i]);
          }
        }
      }
    }, 64);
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
