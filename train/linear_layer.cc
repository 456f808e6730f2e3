// Fully connected layer for training. The weight is held transposed, [in][out], because all three
// uses walk it by input: forward adds the rows of the active inputs, the weight gradient adds the
// output gradient into those rows, and an input's gradient is the dot of its row with it.
#include <algorithm>

#include "train/layers.h"
#include "train/vector_math.h"

namespace taxel::train {
namespace {

class LinearLayer final : public TrainLayer {
 public:
  LinearLayer(const std::string& name, const ir::Linear& linear, bool needs_input_gradient)
      : TrainLayer(name),
        in_(linear.in_features),
        out_(linear.out_features),
        has_bias_(linear.bias.present),
        needs_input_gradient_(needs_input_gradient) {
    weight_.name = name + ".weight";
    weight_.value.resize(size_t{in_} * out_);
    for (uint32_t o = 0; o < out_; ++o) {
      for (uint32_t i = 0; i < in_; ++i) weight_.value[size_t{i} * out_ + o] = linear.weight.values[size_t{o} * in_ + i];
    }
    weight_.grad.assign(weight_.value.size(), 0.f);
    bias_.name = name + ".bias";
    bias_.value = has_bias_ ? linear.bias.values : std::vector<float>(out_, 0.f);
    bias_.grad.assign(out_, 0.f);
  }

  void Forward(const Activation& in, Activation& out, Mode) override {
    out.Resize(in.batch, in.steps, out_);
    For(in.rows(), [&](size_t first, size_t last) {
      for (size_t r = first; r < last; ++r) ForwardRow(in, r, out.row(r));
    }, 8);
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const RowBits* grad_in_needed) override {
    if (has_bias_) {
      for (size_t r = 0; r < in.rows(); ++r) {
        const float* g = grad_out + r * out_;
        for (uint32_t o = 0; o < out_; ++o) bias_.grad[o] += g[o];
      }
    }
    // Each piece owns a range of inputs: the weight rows it adds into are its own.
    For(in_, [&](size_t first, size_t last) { WeightGradient(in, grad_out, static_cast<uint32_t>(first),
                                                             static_cast<uint32_t>(last)); }, 64);
    if (grad_in == nullptr) return;
    if (!needs_input_gradient_) {
      std::fill(grad_in, grad_in + in.rows() * in_, 0.f);
      return;
    }
    const uint32_t blocks = (in_ + 31) / 32;
    For(blocks, [&](size_t first, size_t last) {
      InputGradient(in.rows(), grad_out, grad_in, grad_in_needed, static_cast<uint32_t>(first),
                    static_cast<uint32_t>(last));
    });
  }

 private:
  void ForwardRow(const Activation& in, size_t r, float* y) const {
    for (uint32_t o = 0; o < out_; ++o) y[o] = 0.f;
    if (in.binary) {
      for (uint32_t a = in.active_begin[r]; a < in.active_begin[r + 1]; ++a) {
        const float* w = Row(in.active[a]);
        for (uint32_t o = 0; o < out_; ++o) y[o] += w[o];
      }
    } else {
      const float* x = in.row(r);
      for (uint32_t i = 0; i < in_; ++i) {
        if (x[i] == 0.f) continue;
        const float* w = Row(i);
        for (uint32_t o = 0; o < out_; ++o) y[o] += x[i] * w[o];
      }
    }
    for (uint32_t o = 0; o < out_; ++o) y[o] += bias_.value[o];
  }

  // dL/dW^T[i] += x[r][i] g[r] over the rows, for inputs in [first, last).
  void WeightGradient(const Activation& in, const float* grad_out, uint32_t first, uint32_t last) {
    for (size_t r = 0; r < in.rows(); ++r) {
      const float* g = grad_out + r * out_;
      if (in.binary) {
        for (uint32_t a = in.active_begin[r]; a < in.active_begin[r + 1]; ++a) {
          const uint32_t i = in.active[a];
          if (i < first || i >= last) continue;
          float* gw = weight_.grad.data() + size_t{i} * out_;
          for (uint32_t o = 0; o < out_; ++o) gw[o] += g[o];
        }
      } else {
        const float* x = in.row(r);
        for (uint32_t i = first; i < last; ++i) {
          if (x[i] == 0.f) continue;
          float* gw = weight_.grad.data() + size_t{i} * out_;
          for (uint32_t o = 0; o < out_; ++o) gw[o] += x[i] * g[o];
        }
      }
    }
  }

  // dL/dx[r][i] = dot(g[r], W^T[i]) for the needed entries (all when `needed` is null), over
  // input blocks [first_block, last_block) of 32; the others are set to 0. A block's weight rows
  // stay in L1 while every row of the batch uses them (row by row, fc1's 1.3 MB of weights would
  // stream from L3 for each row); a row's needed inputs in a block are one word of bits, and
  // their dots run four at a time.
  void InputGradient(size_t rows, const float* grad_out, float* grad_in, const RowBits* needed,
                     uint32_t first_block, uint32_t last_block) const {
    uint32_t listed[32];
    for (uint32_t b = first_block; b < last_block; ++b) {
      const uint32_t block = b * 32;
      const uint32_t size = std::min(32u, in_ - block);
      for (size_t r = 0; r < rows; ++r) {
        float* gi = grad_in + r * in_;
        for (uint32_t i = 0; i < size; ++i) gi[block + i] = 0.f;
        uint32_t word = size == 32 ? ~0u : (1u << size) - 1;
        if (needed) word &= needed->words[r * needed->words_per_row + b];
        uint32_t count = 0;
        for (; word != 0; word &= word - 1) listed[count++] = block + static_cast<uint32_t>(__builtin_ctz(word));
        const float* g = grad_out + r * out_;
        uint32_t k = 0;
        for (; k + 4 <= count; k += 4) {
          const float* w[4] = {Row(listed[k]), Row(listed[k + 1]), Row(listed[k + 2]), Row(listed[k + 3])};
          float dots[4];
          Dot4(g, w, out_, dots);
          for (uint32_t j = 0; j < 4; ++j) gi[listed[k + j]] = dots[j];
        }
        for (; k < count; ++k) gi[listed[k]] = Dot(g, Row(listed[k]), out_);
      }
    }
  }

 public:
  std::vector<Parameter*> parameters() override {
    if (has_bias_) return {&weight_, &bias_};
    return {&weight_};
  }

  void WriteBack(ir::LayerKind& kind) const override {
    auto& linear = std::get<ir::Linear>(kind);
    linear.weight.shape = {out_, in_};
    linear.weight.values.resize(size_t{in_} * out_);
    linear.weight.present = true;
    for (uint32_t o = 0; o < out_; ++o) {
      for (uint32_t i = 0; i < in_; ++i) linear.weight.values[size_t{o} * in_ + i] = weight_.value[size_t{i} * out_ + o];
    }
    if (has_bias_) linear.bias.values = bias_.value;
  }

 private:
  const float* Row(uint32_t input) const { return weight_.value.data() + size_t{input} * out_; }

  uint32_t in_, out_;
  bool has_bias_;
  bool needs_input_gradient_;
  Parameter weight_, bias_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeLinear(const std::string& name, const ir::Linear& linear,
                                       bool needs_input_gradient) {
  return std::make_unique<LinearLayer>(name, linear, needs_input_gradient);
}

}  // namespace taxel::train
