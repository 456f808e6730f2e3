// Fully connected layer for training. The weight is held transposed, [in][out], because all three
// uses walk it by input: forward adds the rows of the active inputs, the weight gradient adds the
// output gradient into those rows, and an input's gradient is the dot of its row with it.
#include "train/layers.h"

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
    for (size_t r = 0; r < in.rows(); ++r) {
      float* y = out.row(r);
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
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const float* grad_in_mask) override {
    for (size_t r = 0; r < in.rows(); ++r) {
      const float* g = grad_out + r * out_;
      if (has_bias_) {
        for (uint32_t o = 0; o < out_; ++o) bias_.grad[o] += g[o];
      }
      if (in.binary) {
        for (uint32_t a = in.active_begin[r]; a < in.active_begin[r + 1]; ++a) {
          float* gw = weight_.grad.data() + size_t{in.active[a]} * out_;
          for (uint32_t o = 0; o < out_; ++o) gw[o] += g[o];
        }
      } else {
        const float* x = in.row(r);
        for (uint32_t i = 0; i < in_; ++i) {
          if (x[i] == 0.f) continue;
          float* gw = weight_.grad.data() + size_t{i} * out_;
          for (uint32_t o = 0; o < out_; ++o) gw[o] += x[i] * g[o];
        }
      }
      if (grad_in == nullptr) continue;
      float* gi = grad_in + r * in_;
      const float* mask = grad_in_mask ? grad_in_mask + r * in_ : nullptr;
      for (uint32_t i = 0; i < in_; ++i) {
        if (!needs_input_gradient_ || (mask && mask[i] == 0.f)) {
          gi[i] = 0.f;
          continue;
        }
        const float* w = Row(i);
        float dot = 0.f;
        for (uint32_t o = 0; o < out_; ++o) dot += g[o] * w[o];
        gi[i] = dot;
      }
    }
  }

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
