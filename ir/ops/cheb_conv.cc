// ChebConv, as torch_geometric.nn.ChebConv computes it with normalization "sym" and lambda_max 2:
//   out = sum_{k<K} T_k(L) X Theta_k^T + bias,  L = 2 (I - D^-1/2 A D^-1/2) / 2 - I = -P,
// with T_0 = 1, T_1 = x, T_k = 2 x T_{k-1} - T_{k-2}, and P TAGConv's symmetric operator (a
// taxel without edges has a zero row in both). T_k(-P) is a polynomial in P, so the op is a
// TAGConv with K-1 hops whose hop weight j is sum_k (-1)^k t_kj Theta_k, t_kj the coefficient
// of x^j in T_k: the compiler, executor and trainers run it as that TAGConv.
#include <algorithm>

#include "ir/defined_op.h"

namespace taxel::ir {
namespace {

// Beyond 6 terms the monomial form's cancellation (sum_j |t_kj| grows as (1 + sqrt 2)^k) costs
// more float precision than the 1e-5 the PyG comparison holds.
constexpr uint32_t kMaxTerms = 6;

class ChebConv final : public DefinedOp {
 public:
  const char* kind() const override { return "cheb_conv"; }
  std::unique_ptr<DefinedOp> Clone() const override { return std::make_unique<ChebConv>(*this); }

  void ReadFields(FieldReader& in) override {
    k_ = in.Uint32("k");
    in_channels_ = in.Uint32("in_channels");
    out_channels_ = in.Uint32("out_channels");
    graph_ = in.String("graph");
  }
  void WriteFields(FieldWriter& out) const override {
    out.SetUint32("k", k_);
    out.SetUint32("in_channels", in_channels_);
    out.SetUint32("out_channels", out_channels_);
    out.SetString("graph", graph_);
  }

  std::vector<TensorSpec> tensor_specs() const override {
    const std::vector<int64_t> theta = {out_channels_, in_channels_};
    return {
        {"lins", true, k_, theta, true, TensorInit::kGlorotUniform, "lins.{}.weight"},
        {"bias", false, 1, {out_channels_}, false, TensorInit::kZeros, "bias"},
    };
  }

  std::optional<FieldProblem> CheckFields() const override {
    if (k_ == 0 || k_ > kMaxTerms) {
      return FieldProblem{"k", "1.." + std::to_string(kMaxTerms) + " Chebyshev terms", std::to_string(k_)};
    }
    return std::nullopt;  // channels and the graph: as its TAGConv checks them
  }

  LayerKind Define(DefinitionTensors tensors) const override {
    TagConv conv;
    conv.k = k_ == 0 ? 0 : k_ - 1;
    conv.in_channels = in_channels_;
    conv.out_channels = out_channels_;
    conv.symmetric_normalization = true;
    conv.normalization_specified = true;
    conv.add_self_loops = false;
    conv.drop_self_loops = true;  // PyG's ChebConv: remove_self_loops before the Laplacian
    conv.graph = graph_;
    if (tensors == DefinitionTensors::kNone) return conv;
    conv.hop_weights = tensors_of("lins");
    const std::vector<Tensor>& bias = tensors_of("bias");
    if (!bias.empty()) conv.bias = bias[0];
    if (tensors == DefinitionTensors::kMixed && MixableTensors(conv.hop_weights)) {
      const std::vector<std::vector<double>> c = HopCoefficients();
      const size_t block = conv.hop_weights[0].values.size();
      std::vector<float> own(block * k_), mixed(block * k_);
      for (uint32_t k = 0; k < k_; ++k) std::copy_n(conv.hop_weights[k].values.begin(), block, own.begin() + k * block);
      MixTensorBlocks(c, own.data(), block, mixed.data());
      for (uint32_t j = 0; j < k_; ++j) {
        std::copy_n(mixed.begin() + j * block, block, conv.hop_weights[j].values.begin());
        conv.hop_weights[j].origin = "mixed from " + conv.hop_weights[j].origin;
      }
    }
    return conv;
  }

  std::vector<TensorMix> mixes() const override { return {{"lins", "hop_weights", HopCoefficients()}}; }

  void Undefine(const LayerKind& unmixed) override {
    const TagConv& conv = std::get<TagConv>(unmixed);
    tensors_of("lins") = conv.hop_weights;
    tensors_of("bias") = conv.bias.present ? std::vector<Tensor>{conv.bias} : std::vector<Tensor>{};
  }

 private:
  // Validation has checked them; anything else is left as it is, for validation to reject.
  bool MixableTensors(const std::vector<Tensor>& lins) const {
    if (k_ == 0 || k_ > kMaxTerms || lins.size() != k_) return false;
    for (const Tensor& t : lins) {
      if (!t.present || t.values.size() != lins[0].values.size()) return false;
    }
    return true;
  }

  // [hop j][term k] = (-1)^k t_kj.
  std::vector<std::vector<double>> HopCoefficients() const {
    std::vector<std::vector<double>> t(k_, std::vector<double>(k_, 0.0));  // t[k][j]
    for (uint32_t k = 0; k < k_; ++k) {
      if (k == 0) t[0][0] = 1.0;
      if (k == 1) t[1][1] = 1.0;
      if (k < 2) continue;
      for (uint32_t j = 0; j < k_; ++j) t[k][j] = (j > 0 ? 2.0 * t[k - 1][j - 1] : 0.0) - t[k - 2][j];
    }
    std::vector<std::vector<double>> hop(k_, std::vector<double>(k_, 0.0));
    for (uint32_t j = 0; j < k_; ++j) {
      for (uint32_t k = 0; k < k_; ++k) hop[j][k] = (k % 2 ? -1.0 : 1.0) * t[k][j];
    }
    return hop;
  }

  uint32_t k_ = 0, in_channels_ = 0, out_channels_ = 0;
  std::string graph_;
};

}  // namespace

std::unique_ptr<DefinedOp> NewChebConv() { return std::make_unique<ChebConv>(); }

}  // namespace taxel::ir
