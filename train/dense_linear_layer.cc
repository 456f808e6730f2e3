// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Fully connected layer on real-valued rows (static models): Y = X W^T + b with W [out][in] as
// the model stores it, so every product is one Eigen GEMM over the batch.
#include <algorithm>

#include "train/dense_math.h"
#include "train/static_layers.h"

namespace taxel::train {
namespace {

class DenseLinearLayer final : public TrainLayer {
 public:
  DenseLinearLayer(const std::string& name, const ir::Linear& linear, bool needs_input_gradient)
      : TrainLayer(name), in_(linear.in_features), out_(linear.out_features), has_bias_(linear.bias.present),
        needs_input_gradient_(needs_input_gradient) {
    weight_.name = name + ".weight";
    weight_.value = linear.weight.values;
    weight_.grad.assign(weight_.value.size(), 0.f);
    bias_.name = name + ".bias";
    bias_.value = has_bias_ ? linear.bias.values : std::vector<float>(out_, 0.f);
    bias_.grad.assign(out_, 0.f);
  }

  void Forward(const Activation& in, Activation& out, Mode) override {
    const uint32_t batch = in.batch;
    out.Resize(batch, 1, out_);
    ProductABt(pool_, in.values.data(), weight_.value.data(), out.values.data(), batch, in_, out_, false);
    for (uint32_t b = 0; b < batch; ++b) {
      float* y = out.row(b);
      for (uint32_t o = 0; o < out_; ++o) y[o] += bias_.value[o];
    }
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t batch = in.batch;
    if (has_bias_) {
      for (uint32_t b = 0; b < batch; ++b) {
        const float* g = grad_out + size_t{b} * out_;
        for (uint32_t o = 0; o < out_; ++o) bias_.grad[o] += g[o];
      }
    }
    AccumulateAtB(pool_, grad_out, in.values.data(), weight_.grad.data(), batch, out_, in_);
    if (grad_in == nullptr) return;
    if (!needs_input_gradient_) {
      std::fill(grad_in, grad_in + size_t{batch} * in_, 0.f);
      return;
    }
    ProductAB(pool_, grad_out, weight_.value.data(), grad_in, batch, out_, in_, false);
  }

  std::vector<Parameter*> parameters() override {
    if (has_bias_) return {&weight_, &bias_};
    return {&weight_};
  }

  void WriteBack(ir::LayerKind& kind) const override {
    auto& linear = std::get<ir::Linear>(kind);
    linear.weight.shape = {out_, in_};
    linear.weight.values = weight_.value;
    linear.weight.present = true;
    if (has_bias_) linear.bias.values = bias_.value;
  }

 private:
  uint32_t in_, out_;
  bool has_bias_, needs_input_gradient_;
  Parameter weight_, bias_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeDenseLinear(const std::string& name, const ir::Linear& linear,
                                            bool needs_input_gradient) {
  return std::make_unique<DenseLinearLayer>(name, linear, needs_input_gradient);
}

}  // namespace taxel::train
