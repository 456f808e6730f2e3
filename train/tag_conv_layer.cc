// TAGConv for training: out = bias + sum_k (P^k X) W_k per step, with the hop features P^k X kept
// for the weight gradient. Weights are held as [hop][in][out] so that each input value scales one
// contiguous row of outputs.
#include <cassert>

#include "train/layers.h"
#include "train/vector_math.h"

namespace taxel::train {
namespace {

struct SparseRows {
  std::vector<uint32_t> begin, column;
  std::vector<float> value;
};

SparseRows FromOperator(const ir::PropagationOperator& p) {
  SparseRows rows;
  rows.begin = p.row_begin;
  rows.column = p.column;
  rows.value.assign(p.value.begin(), p.value.end());
  return rows;
}

SparseRows Transpose(const SparseRows& a, uint32_t n) {
  SparseRows t;
  t.begin.assign(n + 1, 0);
  for (uint32_t c : a.column) ++t.begin[c + 1];
  for (uint32_t i = 0; i < n; ++i) t.begin[i + 1] += t.begin[i];
  t.column.resize(a.column.size());
  t.value.resize(a.value.size());
  std::vector<uint32_t> fill(t.begin.begin(), t.begin.end() - 1);
  for (uint32_t r = 0; r < n; ++r) {
    for (uint32_t e = a.begin[r]; e < a.begin[r + 1]; ++e) {
      const uint32_t at = fill[a.column[e]]++;
      t.column[at] = r;
      t.value[at] = a.value[e];
    }
  }
  return t;
}

// y[n][c] = sum over row n of P: value * x[column][c].
void Propagate(const SparseRows& p, uint32_t nodes, uint32_t channels, const float* x, float* y) {
  for (uint32_t n = 0; n < nodes; ++n) {
    float* out = y + size_t{n} * channels;
    for (uint32_t c = 0; c < channels; ++c) out[c] = 0.f;
    for (uint32_t e = p.begin[n]; e < p.begin[n + 1]; ++e) {
      const float w = p.value[e];
      const float* in = x + size_t{p.column[e]} * channels;
      for (uint32_t c = 0; c < channels; ++c) out[c] += w * in[c];
    }
  }
}

class TagConvLayer final : public TrainLayer {
 public:
  TagConvLayer(const std::string& name, const ir::TagConv& conv, uint32_t nodes, bool needs_input_gradient)
      : TrainLayer(name),
        nodes_(nodes),
        in_(conv.in_channels),
        out_(conv.out_channels),
        hops_(conv.k + 1),
        has_bias_(conv.bias.present),
        needs_input_gradient_(needs_input_gradient) {
    assert(conv.propagation.has_value());
    p_ = FromOperator(*conv.propagation);
    p_transposed_ = Transpose(p_, nodes_);
    weight_.name = name + ".hop_weights";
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
    For(in.rows(), [&](size_t first, size_t last) {
      for (size_t r = first; r < last; ++r) ForwardRow(in.row(r), features_.data() + r * step_features, out.row(r));
    }, 8);
  }

  void ForwardRow(const float* x, float* z, float* y) const {
    std::copy(x, x + size_t{nodes_} * in_, z);
    for (uint32_t k = 1; k < hops_; ++k) {
      Propagate(p_, nodes_, in_, z + size_t{k - 1} * nodes_ * in_, z + size_t{k} * nodes_ * in_);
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
    For(out_, [&](size_t o_first, size_t o_last) {
      for (size_t r = 0; r < in.rows(); ++r) {
        const float* z = features_.data() + r * step_features;
        const float* g = grad_out + r * size_t{nodes_} * out_;
        for (uint32_t n = 0; n < nodes_; ++n) {
          const float* gn = g + size_t{n} * out_;
          if (has_bias_) {
            for (size_t o = o_first; o < o_last; ++o) bias_.grad[o] += gn[o];
          }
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
          Propagate(p_transposed_, nodes_, in_, carried.data(), propagated.data());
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
  uint32_t nodes_, in_, out_, hops_;
  bool has_bias_;
  bool needs_input_gradient_;
  SparseRows p_, p_transposed_;
  Parameter weight_, bias_;
  std::vector<float> features_;  // [rows][hop][node][in]: P^k X of the last forward
};

}  // namespace

std::unique_ptr<TrainLayer> MakeTagConv(const std::string& name, const ir::TagConv& conv,
                                        uint32_t nodes, bool needs_input_gradient) {
  return std::make_unique<TagConvLayer>(name, conv, nodes, needs_input_gradient);
}

}  // namespace taxel::train
