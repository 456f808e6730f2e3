// TAGConv for training: out = bias + sum_k (P^k X) W_k per step, with the hop features P^k X kept
// for the weight gradient. Weights are held as [hop][in][out] so that each input value scales one
// contiguous row of outputs.
#include <algorithm>
#include <cassert>

#include "compiler/lower_to_plan.h"
#include "executor/csr_kernels.h"
#include "train/layers.h"
#include "train/tag_conv_kernels.h"
#include "train/vector_math.h"

namespace taxel::train {
namespace {

class TagConvLayer final : public TrainLayer {
 public:
  TagConvLayer(const std::string& name, const ir::TagConv& conv, uint32_t nodes, bool needs_input_gradient,
               bool register_kernels)
      : TrainLayer(name),
        register_kernels_(register_kernels),
        nodes_(nodes),
        in_(conv.in_channels),
        out_(conv.out_channels),
        hops_(conv.k + 1),
        has_bias_(conv.bias.present),
        needs_input_gradient_(needs_input_gradient) {
    assert(conv.propagation.has_value());
    p_ = compiler::LowerCsr(*conv.propagation);
    p_transposed_ = plan::Transposed(p_);
    weight_.name = name + ".hop_weights";
    weight_.decays = true;
    weight_.value.resize(size_t{hops_} * in_ * out_);
    for (uint32_t k = 0; k < hops_; ++k) {
      const std::vector<float>& w = conv.hop_weights[k].values;  // [out][in]
      for (uint32_t c = 0; c < in_; ++c) {
        for (uint32_t o = 0; o < out_; ++o) weight_.value[(size_t{k} * in_ + c) * out_ + o] = w[size_t{o} * in_ + c];
      }
    }
    weight_.grad.assign(weight_.value.size(), 0.f);
    bias_.name = name + ".bias";
    bias_.value = has_bias_ ? conv.bias.values : std::vector<float>(out_, 0.f);
    bias_.grad.assign(out_, 0.f);
  }

  void Forward(const Activation& in, Activation& out, Mode) override {
    assert(in.width == nodes_ * in_);
    out.Resize(in.batch, in.steps, nodes_ * out_);
    const size_t step_features = size_t{hops_} * nodes_ * in_;
    features_.resize(in.rows() * step_features);
    // Most steps of event data have no event: their hop features are 0 and their output is the
    // bias (0 + bias, as the full computation forms it), which need not be computed again.
    empty_row_.resize(in.rows());
    for (size_t r = 0; r < in.rows(); ++r) empty_row_[r] = RowIsEmpty(in, r);
    bias_row_.resize(size_t{nodes_} * out_);
    for (uint32_t n = 0; n < nodes_; ++n) {
      for (uint32_t o = 0; o < out_; ++o) bias_row_[size_t{n} * out_ + o] = 0.f + bias_.value[o];
    }
    For(in.rows(), [&](size_t first, size_t last) {
      for (size_t r = first; r < last; ++r) {
        float* z = features_.data() + r * step_features;
        if (empty_row_[r]) {  // its hop features are never read (Backward skips empty rows)
          std::copy(bias_row_.begin(), bias_row_.end(), out.row(r));
        } else {
          ForwardRow(in.row(r), z, out.row(r));
        }
      }
    }, 8);
  }

  static bool RowIsEmpty(const Activation& in, size_t r) {
    if (in.binary) return in.active_begin[r] == in.active_begin[r + 1];
    const float* x = in.row(r);
    for (uint32_t i = 0; i < in.width; ++i) {
      if (x[i] != 0.f) return false;
    }
    return true;
  }

  void ForwardRow(const float* x, float* z, float* y) const {
    std::copy(x, x + size_t{nodes_} * in_, z);
    for (uint32_t k = 1; k < hops_; ++k) {
      kernels::CsrTimesDense(p_, z + size_t{k - 1} * nodes_ * in_, in_, z + size_t{k} * nodes_ * in_);
    }
    if (RegisterKernels()) {
      for (uint32_t n = 0; n < nodes_; ++n) {
        NodeForward<kKernelHops, kKernelChannels, kKernelChunks>(z + size_t{n} * in_, size_t{nodes_} * in_,
                                                                 weight_.value.data(), out_, bias_.value.data(),
                                                                 y + size_t{n} * out_);
      }
      return;
    }
    for (uint32_t n = 0; n < nodes_; ++n) {
      float* yn = y + size_t{n} * out_;
      for (uint32_t o = 0; o < out_; ++o) yn[o] = 0.f;
      for (uint32_t k = 0; k < hops_; ++k) {
        const float* zn = z + (size_t{k} * nodes_ + n) * in_;
        for (uint32_t c = 0; c < in_; ++c) {
          const float v = zn[c];
          if (v == 0.f) continue;
          const float* w = weight_.value.data() + (size_t{k} * in_ + c) * out_;
          for (uint32_t o = 0; o < out_; ++o) yn[o] += v * w[o];
        }
      }
      for (uint32_t o = 0; o < out_; ++o) yn[o] += bias_.value[o];
    }
  }

  // TactileSGNet's and SGCN's shape (K = 3 over 2 channels, 64 outputs) has register kernels.
  static constexpr uint32_t kKernelHops = 4, kKernelChannels = 2, kKernelChunks = 4;
  bool RegisterKernels() const {
    return register_kernels_ && hops_ == kKernelHops && in_ == kKernelChannels && out_ == 16 * kKernelChunks;
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const size_t step_features = size_t{hops_} * nodes_ * in_;
    std::vector<float> hop_grad, carried, propagated;
    if (grad_in != nullptr && needs_input_gradient_) {
      hop_grad.resize(step_features);
      carried.resize(size_t{nodes_} * in_);
      propagated.resize(size_t{nodes_} * in_);
    }
    // Each piece owns a range of output channels, so its sums over rows and taxels are its own.
    if (RegisterKernels()) {
      const auto feature_rows = [&](size_t r) -> const float* {
        return empty_row_[r] ? nullptr : features_.data() + r * step_features;
      };
      For(kKernelChunks, [&](size_t first_chunk, size_t last_chunk) {
        for (size_t chunk = first_chunk; chunk < last_chunk; ++chunk) {
          WeightGradientChunk<kKernelHops, kKernelChannels>(in.rows(), nodes_, out_, static_cast<uint32_t>(chunk) * 16, grad_out,
                                               feature_rows, weight_.grad.data(),
                                               has_bias_ ? bias_.grad.data() : nullptr);
        }
      });
    } else {
      WeightGradientAnyShape(in, grad_out);
    }
    InputGradient(in, grad_out, grad_in, hop_grad, carried, propagated);
  }

  void WeightGradientAnyShape(const Activation& in, const float* grad_out) {
    const size_t step_features = size_t{hops_} * nodes_ * in_;
    For(out_, [&](size_t o_first, size_t o_last) {
      for (size_t r = 0; r < in.rows(); ++r) {
        const float* z = features_.data() + r * step_features;
        const float* g = grad_out + r * size_t{nodes_} * out_;
        for (uint32_t n = 0; n < nodes_; ++n) {
          const float* gn = g + size_t{n} * out_;
          if (has_bias_) {
            for (size_t o = o_first; o < o_last; ++o) bias_.grad[o] += gn[o];
          }
          if (empty_row_[r]) continue;  // every hop feature is 0
          for (uint32_t k = 0; k < hops_; ++k) {
            const float* zn = z + (size_t{k} * nodes_ + n) * in_;
            for (uint32_t c = 0; c < in_; ++c) {
              const float v = zn[c];
              if (v == 0.f) continue;
              float* gw = weight_.grad.data() + (size_t{k} * in_ + c) * out_;
              for (size_t o = o_first; o < o_last; ++o) gw[o] += v * gn[o];
            }
          }
        }
      }
    }, 16);
  }

  void InputGradient(const Activation& in, const float* grad_out, float* grad_in, std::vector<float>& hop_grad,
                     std::vector<float>& carried, std::vector<float>& propagated) const {
    if (!hop_grad.empty()) {
      const size_t plane = size_t{nodes_} * in_;
      for (size_t r = 0; r < in.rows(); ++r) {
        const float* g = grad_out + r * size_t{nodes_} * out_;
        for (uint32_t k = 0; k < hops_; ++k) {
          for (uint32_t n = 0; n < nodes_; ++n) {
            for (uint32_t c = 0; c < in_; ++c) {
              const float* w = weight_.value.data() + (size_t{k} * in_ + c) * out_;
              hop_grad[(size_t{k} * nodes_ + n) * in_ + c] = Dot(g + size_t{n} * out_, w, out_);
            }
          }
        }
        // dL/dZ_{k-1} gains P^T dL/dZ_k: walk the hops from the farthest back to the input.
        std::copy(hop_grad.end() - plane, hop_grad.end(), carried.begin());
        for (uint32_t k = hops_ - 1; k >= 1; --k) {
          kernels::CsrTimesDense(p_transposed_, carried.data(), in_, propagated.data());
          const float* own = hop_grad.data() + size_t{k - 1} * plane;
          for (size_t i = 0; i < plane; ++i) carried[i] = own[i] + propagated[i];
        }
        std::copy(carried.begin(), carried.end(), grad_in + r * plane);
      }
    }
    if (grad_in != nullptr && !needs_input_gradient_) {
      std::fill(grad_in, grad_in + in.rows() * size_t{nodes_} * in_, 0.f);
    }
  }

  std::vector<Parameter*> parameters() override {
    if (has_bias_) return {&weight_, &bias_};
    return {&weight_};
  }

  void WriteBack(ir::LayerKind& kind) const override {
    auto& conv = std::get<ir::TagConv>(kind);
    for (uint32_t k = 0; k < hops_; ++k) {
      ir::Tensor& t = conv.hop_weights[k];
      t.shape = {out_, in_};
      t.values.resize(size_t{out_} * in_);
      t.present = true;
      for (uint32_t c = 0; c < in_; ++c) {
        for (uint32_t o = 0; o < out_; ++o) t.values[size_t{o} * in_ + c] = weight_.value[(size_t{k} * in_ + c) * out_ + o];
      }
    }
    if (has_bias_) conv.bias.values = bias_.value;
  }

 private:
  bool register_kernels_;
  uint32_t nodes_, in_, out_, hops_;
  bool has_bias_;
  bool needs_input_gradient_;
  plan::CsrMatrix p_, p_transposed_;
  Parameter weight_, bias_;
  std::vector<float> features_;  // [rows][hop][node][in]: P^k X of the last forward
  std::vector<bool> empty_row_;  // by row of the last forward: the input row is all 0
  std::vector<float> bias_row_;  // [node][out]: the output of an all-0 input row
};

}  // namespace

std::unique_ptr<TrainLayer> MakeTagConv(const std::string& name, const ir::TagConv& conv,
                                        uint32_t nodes, bool needs_input_gradient, bool register_kernels) {
  return std::make_unique<TagConvLayer>(name, conv, nodes, needs_input_gradient, register_kernels);
}

}  // namespace taxel::train
