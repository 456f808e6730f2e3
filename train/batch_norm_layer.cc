// Threshold-dependent batch norm (tdBN): y = alpha * V_th * gamma * (x - mean) / sqrt(var + eps)
// + beta per channel. Training uses the statistics of the batch over (samples, time, taxels) and
// updates the running ones as PyTorch's BatchNorm does (momentum, unbiased variance); evaluation
// uses the running statistics, in the same double arithmetic as the compiler's fold.
#include <cassert>
#include <cmath>

#include "train/layers.h"

namespace taxel::train {
namespace {

class BatchNormLayer final : public TrainLayer {
 public:
  BatchNormLayer(const std::string& name, const ir::BatchNorm& bn, float momentum)
      : TrainLayer(name), bn_(bn), channels_(bn.channels), momentum_(momentum) {
    gamma_.name = name + ".gamma";
    gamma_.value = bn.gamma.values;
    gamma_.grad.assign(channels_, 0.f);
    beta_.name = name + ".beta";
    beta_.value = bn.beta.values;
    beta_.grad.assign(channels_, 0.f);
    running_mean_.name = name + ".running_mean";
    running_mean_.value = bn.running_mean.values;
    running_var_.name = name + ".running_var";
    running_var_.value = bn.running_var.values;
  }

  // Values are blocks of `channels_` (one taxel at one step); loops walk the blocks so that the
  // channel is the inner index and no element needs a division to find its channel.
  void Forward(const Activation& in, Activation& out, Mode mode) override {
    assert(in.width % channels_ == 0);
    out.Resize(in.batch, in.steps, in.width);
    const uint32_t c_count = channels_;
    const size_t blocks = in.values.size() / c_count;
    const double gain = double{bn_.alpha} * bn_.v_th;
    const float* x = in.values.data();
    float* y = out.values.data();
    if (mode == Mode::kEval) {
      for (uint32_t c = 0; c < c_count; ++c) {
        scale_[c] = gain * gamma_.value[c] / std::sqrt(double{running_var_.value[c]} + bn_.eps);
      }
      For(blocks, [&](size_t first, size_t last) {
        for (size_t b = first; b < last; ++b) {
          for (uint32_t c = 0; c < c_count; ++c) {
            const size_t i = b * c_count + c;
            y[i] = static_cast<float>(scale_[c] * (double{x[i]} - running_mean_.value[c]) + beta_.value[c]);
          }
        }
      }, 256);
      return;
    }
    const double count = static_cast<double>(blocks);
    std::vector<double> sum(c_count, 0.0), squares(c_count, 0.0);
    // Each piece owns a range of channels and sums them over every block, in block order.
    For(c_count, [&](size_t c_first, size_t c_last) {
      for (size_t b = 0; b < blocks; ++b) {
        for (size_t c = c_first; c < c_last; ++c) sum[c] += x[b * c_count + c];
      }
      for (size_t c = c_first; c < c_last; ++c) mean_[c] = sum[c] / count;
      for (size_t b = 0; b < blocks; ++b) {
        for (size_t c = c_first; c < c_last; ++c) {
          const double d = x[b * c_count + c] - mean_[c];
          squares[c] += d * d;
        }
      }
    }, 8);
    for (uint32_t c = 0; c < c_count; ++c) {
      const double var = squares[c] / count;
      inv_std_[c] = 1.0 / std::sqrt(var + bn_.eps);
      const double unbiased = count > 1 ? var * count / (count - 1) : var;
      running_mean_.value[c] = static_cast<float>((1.0 - momentum_) * running_mean_.value[c] + momentum_ * mean_[c]);
      running_var_.value[c] = static_cast<float>((1.0 - momentum_) * running_var_.value[c] + momentum_ * unbiased);
      scale_[c] = gain * gamma_.value[c];
    }
    normalized_.resize(in.values.size());
    For(blocks, [&](size_t first, size_t last) {
      for (size_t b = first; b < last; ++b) {
        for (uint32_t c = 0; c < c_count; ++c) {
          const size_t i = b * c_count + c;
          const double xhat = (x[i] - mean_[c]) * inv_std_[c];
          normalized_[i] = static_cast<float>(xhat);
          y[i] = static_cast<float>(scale_[c] * xhat + beta_.value[c]);
        }
      }
    }, 256);
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t c_count = channels_;
    const size_t blocks = in.values.size() / c_count;
    const double count = static_cast<double>(blocks);
    const double gain = double{bn_.alpha} * bn_.v_th;
    std::vector<double> sum_g(c_count, 0.0), sum_g_xhat(c_count, 0.0);
    For(c_count, [&](size_t c_first, size_t c_last) {
      for (size_t b = 0; b < blocks; ++b) {
        for (size_t c = c_first; c < c_last; ++c) {
          const size_t i = b * c_count + c;
          sum_g[c] += grad_out[i];
          sum_g_xhat[c] += double{grad_out[i]} * normalized_[i];
        }
      }
    }, 8);
    for (uint32_t c = 0; c < c_count; ++c) {
      beta_.grad[c] += static_cast<float>(sum_g[c]);
      gamma_.grad[c] += static_cast<float>(gain * sum_g_xhat[c]);
    }
    if (grad_in == nullptr) return;
    // dx = a * inv_std * (g - mean(g) - xhat * mean(g xhat)), with a = gain * gamma.
    std::vector<double> a(c_count), mean_g(c_count), mean_g_xhat(c_count);
    for (uint32_t c = 0; c < c_count; ++c) {
      a[c] = gain * gamma_.value[c] * inv_std_[c];
      mean_g[c] = sum_g[c] / count;
      mean_g_xhat[c] = sum_g_xhat[c] / count;
    }
    For(blocks, [&](size_t first, size_t last) {
      for (size_t b = first; b < last; ++b) {
        for (uint32_t c = 0; c < c_count; ++c) {
          const size_t i = b * c_count + c;
          grad_in[i] = static_cast<float>(a[c] * (grad_out[i] - mean_g[c] - normalized_[i] * mean_g_xhat[c]));
        }
      }
    }, 256);
  }

  std::vector<Parameter*> parameters() override { return {&gamma_, &beta_}; }

  void WriteBack(ir::LayerKind& kind) const override {
    auto& bn = std::get<ir::BatchNorm>(kind);
    bn.gamma.values = gamma_.value;
    bn.beta.values = beta_.value;
    bn.running_mean.values = running_mean_.value;
    bn.running_var.values = running_var_.value;
  }

  std::vector<Parameter*> buffers() override { return {&running_mean_, &running_var_}; }

 private:
  ir::BatchNorm bn_;
  uint32_t channels_;
  double momentum_;
  Parameter gamma_, beta_;
  Parameter running_mean_, running_var_;  // no gradient
  std::vector<double> mean_ = std::vector<double>(channels_), inv_std_ = std::vector<double>(channels_),
                      scale_ = std::vector<double>(channels_);
  std::vector<float> normalized_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeBatchNorm(const std::string& name, const ir::BatchNorm& bn, float momentum) {
  return std::make_unique<BatchNormLayer>(name, bn, momentum);
}

}  // namespace taxel::train
