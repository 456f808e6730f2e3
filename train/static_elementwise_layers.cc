// ReLU, sigmoid and feature max-pool for training static models. None has parameters, so
// WriteBack leaves the IR layer as it is.
#include <algorithm>

#include "executor/static_kernels.h"
#include "train/static_layers.h"

namespace taxel::train {
namespace {

class ReluLayer final : public TrainLayer {
 public:
  explicit ReluLayer(const std::string& name) : TrainLayer(name) {}
  void Forward(const Activation& in, Activation& out, Mode) override {
    out.Resize(in.batch, 1, in.width);
    const size_t n = in.values.size();
    std::copy_n(in.values.begin(), n, out.values.begin());
    kernels::Activate(plan::Activation::kRelu, out.values.data(), n);  // the executor's ReLU
  }
  void Backward(const Activation&, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    if (grad_in == nullptr) return;
    const size_t n = out.values.size();
    // The gradient at 0 is 0, as torch.relu's.
    for (size_t i = 0; i < n; ++i) grad_in[i] = out.values[i] > 0.f ? grad_out[i] : 0.f;
  }
  void WriteBack(ir::LayerKind&) const override {}
};

class SigmoidLayer final : public TrainLayer {
 public:
  explicit SigmoidLayer(const std::string& name) : TrainLayer(name) {}
  void Forward(const Activation& in, Activation& out, Mode) override {
    out.Resize(in.batch, 1, in.width);
    const size_t n = in.values.size();
    std::copy_n(in.values.begin(), n, out.values.begin());
    kernels::Activate(plan::Activation::kSigmoid, out.values.data(), n);  // the executor's sigmoid
  }
  void Backward(const Activation&, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    if (grad_in == nullptr) return;
    const size_t n = out.values.size();
    for (size_t i = 0; i < n; ++i) grad_in[i] = grad_out[i] * out.values[i] * (1.f - out.values[i]);
  }
  void WriteBack(ir::LayerKind&) const override {}
};

class FeatureMaxPoolLayer final : public TrainLayer {
 public:
  FeatureMaxPoolLayer(const std::string& name, uint32_t ratio) : TrainLayer(name), ratio_(ratio) {}
  void Forward(const Activation& in, Activation& out, Mode) override {
    out.Resize(in.batch, 1, in.width / ratio_);
    const size_t groups = out.values.size();
    arg_max_.resize(groups);
    for (size_t g = 0; g < groups; ++g) {
      const float* x = in.values.data() + g * ratio_;
      uint32_t best = 0;
      for (uint32_t j = 1; j < ratio_; ++j) {
        if (x[j] > x[best]) best = j;
      }
      arg_max_[g] = best;
      out.values[g] = x[best];
    }
  }
  void Backward(const Activation& in, const Activation& out, const float* grad_out, float* grad_in,
                const RowBits*) override {
    if (grad_in == nullptr) return;
    std::fill(grad_in, grad_in + in.values.size(), 0.f);
    const size_t groups = out.values.size();
    for (size_t g = 0; g < groups; ++g) grad_in[g * ratio_ + arg_max_[g]] = grad_out[g];
  }
  void WriteBack(ir::LayerKind&) const override {}

 private:
  uint32_t ratio_;
  std::vector<uint32_t> arg_max_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeRelu(const std::string& name) { return std::make_unique<ReluLayer>(name); }
std::unique_ptr<TrainLayer> MakeSigmoid(const std::string& name) { return std::make_unique<SigmoidLayer>(name); }
std::unique_ptr<TrainLayer> MakeFeatureMaxPool(const std::string& name, uint32_t ratio) {
  return std::make_unique<FeatureMaxPoolLayer>(name, ratio);
}

}  // namespace taxel::train
