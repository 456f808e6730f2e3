// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Graph convolution (hypergraph or GCN) for training. Theta is applied first, then the operator:
// per sample Z = X Theta^T [nodes x out], Y = G Z + b. The backward pass is then
// dZ = G^T dY, dTheta += dZ^T X over the batch, dX = dZ Theta. G's factored form L R (nodes x
// hyperedges x nodes) keeps every product at the incidence's size.
#include <algorithm>

#include "compiler/lower_to_plan.h"
#include "executor/csr_kernels.h"
#include "train/dense_math.h"
#include "train/static_layers.h"

namespace taxel::train {
namespace {

struct ConvFields {
  uint32_t in = 0, out = 0;
  const ir::Tensor* weight = nullptr;
  const ir::Tensor* bias = nullptr;
  const ir::GraphOperator* op = nullptr;
};

ConvFields FieldsOf(const ir::LayerKind& kind) {
  ConvFields f;
  if (const auto* h = std::get_if<ir::HypergraphConv>(&kind)) {
    f = {h->in_channels, h->out_channels, &h->weight, &h->bias, h->op ? &*h->op : nullptr};
  } else if (const auto* g = std::get_if<ir::GcnConv>(&kind)) {
    f = {g->in_channels, g->out_channels, &g->weight, &g->bias, g->op ? &*g->op : nullptr};
  }
  return f;
}

class GraphConvLayer final : public TrainLayer {
 public:
  GraphConvLayer(const std::string& name, const ConvFields& f, bool needs_input_gradient)
      : TrainLayer(name), in_(f.in), out_(f.out), nodes_(f.op->nodes), has_bias_(f.bias->present),
        needs_input_gradient_(needs_input_gradient) {
    if (f.op->factorable) {
      factored_ = true;
      left_ = compiler::LowerCsr(f.op->left);
      right_ = compiler::LowerCsr(f.op->right);
      left_t_ = plan::Transposed(left_);
      right_t_ = plan::Transposed(right_);
    } else {
      g_ = compiler::LowerCsr(f.op->g);
      g_t_ = plan::Transposed(g_);
    }
    weight_.name = name + ".weight";
    weight_.value = f.weight->values;
    weight_.grad.assign(weight_.value.size(), 0.f);
    bias_.name = name + ".bias";
    bias_.value = has_bias_ ? f.bias->values : std::vector<float>(out_, 0.f);
    bias_.grad.assign(out_, 0.f);
  }

  // A row is one frame or one time step: [nodes][channels] either way.
  void Forward(const Activation& in, Activation& out, Mode) override {
    const uint32_t batch = static_cast<uint32_t>(in.rows());
    out.Resize(in.batch, in.steps, nodes_ * out_);
    z_.resize(size_t{batch} * nodes_ * out_);
    if (factored_) hidden_.resize(size_t{batch} * right_.rows * out_);
    For(batch, [&](size_t first, size_t last) {
      for (size_t s = first; s < last; ++s) {
        float* z = z_.data() + s * nodes_ * out_;
        MatrixMap(z, nodes_, out_).noalias() =
            ConstMatrixMap(in.row(s), nodes_, in_) * ConstMatrixMap(weight_.value.data(), out_, in_).transpose();
        float* y = out.row(s);
        Propagate(factored_ ? &left_ : &g_, factored_ ? &right_ : nullptr, z, s, y);
        for (uint32_t i = 0; i < nodes_; ++i) {
          float* yi = y + size_t{i} * out_;
          for (uint32_t c = 0; c < out_; ++c) yi[c] += bias_.value[c];
        }
      }
    });
  }

  void Backward(const Activation& in, const Activation&, const float* grad_out, float* grad_in,
                const RowBits*) override {
    const uint32_t batch = static_cast<uint32_t>(in.rows());
    const size_t per_sample = size_t{nodes_} * out_;
    if (has_bias_) {
      for (size_t r = 0; r < size_t{batch} * nodes_; ++r) {
        const float* g = grad_out + r * out_;
        for (uint32_t c = 0; c < out_; ++c) bias_.grad[c] += g[c];
      }
    }
    // dZ reuses Z's storage: Z is not needed any more.
    For(batch, [&](size_t first, size_t last) {
      for (size_t s = first; s < last; ++s) {
        Propagate(factored_ ? &right_t_ : &g_t_, factored_ ? &left_t_ : nullptr, grad_out + s * per_sample, s,
                  z_.data() + s * per_sample);
      }
    });
    AccumulateAtB(pool_, z_.data(), in.values.data(), weight_.grad.data(), batch * nodes_, out_, in_);
    if (grad_in == nullptr) return;
    if (!needs_input_gradient_) {
      std::fill(grad_in, grad_in + size_t{batch} * nodes_ * in_, 0.f);
      return;
    }
    For(batch, [&](size_t first, size_t last) {
      for (size_t s = first; s < last; ++s) {
        MatrixMap(grad_in + s * nodes_ * in_, nodes_, in_).noalias() =
            ConstMatrixMap(z_.data() + s * per_sample, nodes_, out_) *
            ConstMatrixMap(weight_.value.data(), out_, in_);
      }
    });
  }

  std::vector<Parameter*> parameters() override {
    if (has_bias_) return {&weight_, &bias_};
    return {&weight_};
  }

  void WriteBack(ir::LayerKind& kind) const override {
    ir::Tensor* weight = nullptr;
    ir::Tensor* bias = nullptr;
    if (auto* h = std::get_if<ir::HypergraphConv>(&kind)) weight = &h->weight, bias = &h->bias;
    if (auto* g = std::get_if<ir::GcnConv>(&kind)) weight = &g->weight, bias = &g->bias;
    weight->shape = {out_, in_};
    weight->values = weight_.value;
    weight->present = true;
    if (has_bias_) bias->values = bias_.value;
  }

 private:
  // y = first * x, or first * (second * x) through sample s's hidden scratch.
  void Propagate(const plan::CsrMatrix* first, const plan::CsrMatrix* second, const float* x, size_t s, float* y) {
    if (second == nullptr) {
      kernels::CsrTimesDense(*first, x, out_, y);
      return;
    }
    float* hidden = hidden_.data() + s * size_t{second->rows} * out_;
    kernels::CsrTimesDense(*second, x, out_, hidden);
    kernels::CsrTimesDense(*first, hidden, out_, y);
  }

  uint32_t in_, out_, nodes_;
  bool has_bias_, needs_input_gradient_;
  bool factored_ = false;
  plan::CsrMatrix g_, g_t_, left_, right_, left_t_, right_t_;
  Parameter weight_, bias_;
  std::vector<float> z_, hidden_;
};

}  // namespace

std::unique_ptr<TrainLayer> MakeGraphConv(const std::string& name, const ir::LayerKind& conv,
                                          bool needs_input_gradient) {
  return std::make_unique<GraphConvLayer>(name, FieldsOf(conv), needs_input_gradient);
}

}  // namespace taxel::train
