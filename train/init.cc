#include "train/init.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "ir/defined_op.h"
#include "support/overloaded.h"

namespace taxel::train {
namespace {

class Uniform {
 public:
  explicit Uniform(uint64_t seed) : engine_(seed) {}
  // The top 53 bits of the engine as a double in [0, 1): fixed across standard libraries, unlike
  // std::uniform_real_distribution.
  float Next(double bound) {
    const double u = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    return static_cast<float>((2.0 * u - 1.0) * bound);
  }

 private:
  std::mt19937_64 engine_;
};

void Fill(ir::Tensor& tensor, std::vector<int64_t> shape, Uniform& draw, double bound) {
  tensor.shape = std::move(shape);
  size_t count = 1;
  for (int64_t d : tensor.shape) count *= static_cast<size_t>(d);
  tensor.values.resize(count);
  for (float& v : tensor.values) v = draw.Next(bound);
  tensor.present = true;
  if (tensor.origin.empty()) tensor.origin = "initialized";
}

void Zeros(ir::Tensor& tensor, std::vector<int64_t> shape) {
  size_t count = 1;
  for (int64_t d : shape) count *= static_cast<size_t>(d);
  tensor.shape = std::move(shape);
  tensor.values.assign(count, 0.f);
  tensor.present = true;
  if (tensor.origin.empty()) tensor.origin = "initialized";
}

void Constant(ir::Tensor& tensor, uint32_t size, float value) {
  tensor.shape = {size};
  tensor.values.assign(size, value);
  tensor.present = true;
  if (tensor.origin.empty()) tensor.origin = "initialized";
}

}  // namespace

Status CheckInitializable(const ir::Model& model, const std::string& where) {
  uint64_t total = 0;
  auto add = [&](uint64_t a, uint64_t b) {
    const uint64_t product = (a > UINT32_MAX || b > UINT32_MAX) ? UINT64_MAX : a * b;
    total = total + product < total ? UINT64_MAX : total + product;
  };
  for (const ir::Layer& layer : model.layers) {
    if (const auto* c = std::get_if<ir::TagConv>(&layer.kind)) add(uint64_t{c->k} + 1, uint64_t{c->in_channels} * c->out_channels);
    if (const auto* l = std::get_if<ir::Linear>(&layer.kind)) add(l->in_features + 1ull, l->out_features);
    if (const auto* h = std::get_if<ir::HypergraphConv>(&layer.kind)) add(h->in_channels + 1ull, h->out_channels);
    if (const auto* g = std::get_if<ir::GcnConv>(&layer.kind)) add(g->in_channels + 1ull, g->out_channels);
    if (const auto* b = std::get_if<ir::BatchNorm>(&layer.kind)) add(4, b->channels);
    if (const auto* d = std::get_if<ir::DefinedLayer>(&layer.kind)) {
      if (const std::optional<ir::FieldProblem> problem = d->op().CheckFields()) {
        return Status::Error(where + ": layer '" + layer.name + "' (" + d->op().kind() + "), field '" + problem->field +
                             "': expected " + problem->expected + ", found " + problem->found);
      }
      for (const ir::TensorSpec& spec : d->op().tensor_specs()) {
        uint64_t elements = 1;
        for (int64_t dim : spec.shape) {
          const uint64_t d64 = dim < 0 ? UINT64_MAX : static_cast<uint64_t>(dim);
          elements = (d64 != 0 && elements > UINT64_MAX / d64) ? UINT64_MAX : elements * d64;
        }
        add(spec.count, std::min<uint64_t>(elements, UINT32_MAX + 1ull));
      }
    }
  }
  if (total > kMaxValuesToDraw) {
    return Status::Error(where + ": expected at most " + std::to_string(kMaxValuesToDraw) +
                         " weights to draw, found layers declaring " +
                         (total == UINT64_MAX ? std::string("more than 2^64") : std::to_string(total)));
  }
  return Status::Ok();
}

void InitializeParameters(ir::Model& model, uint64_t seed) {
  Uniform draw(seed);
  for (ir::Layer& layer : model.layers) {
    std::visit(
        Overloaded{
            [&](ir::TagConv& conv) {
              const double bound = 1.0 / std::sqrt(static_cast<double>(conv.in_channels) * (conv.k + 1));
              conv.hop_weights.resize(conv.k + 1);
              for (ir::Tensor& w : conv.hop_weights) Fill(w, {conv.out_channels, conv.in_channels}, draw, bound);
              // An authored conv without a bias keeps none; one whose bias lives in a weights file
              // not read (architecture only) gets one.
              if (conv.bias.present || !conv.bias.origin.empty()) Fill(conv.bias, {conv.out_channels}, draw, bound);
            },
            [&](ir::Linear& linear) {
              const double bound = 1.0 / std::sqrt(static_cast<double>(linear.in_features));
              Fill(linear.weight, {linear.out_features, linear.in_features}, draw, bound);
              if (linear.bias.present || !linear.bias.origin.empty()) {
                Fill(linear.bias, {linear.out_features}, draw, bound);
              }
            },
            [&](ir::HypergraphConv& hconv) {
              // As the HGCN reference's nn.Linear: U(+-1/sqrt(in)) for Theta and bias.
              const double bound = 1.0 / std::sqrt(static_cast<double>(hconv.in_channels));
              Fill(hconv.weight, {hconv.out_channels, hconv.in_channels}, draw, bound);
              if (hconv.bias.present || !hconv.bias.origin.empty()) Fill(hconv.bias, {hconv.out_channels}, draw, bound);
            },
            [&](ir::GcnConv& gcn) {
              // As torch_geometric's GCNConv: Glorot-uniform Theta, zero bias.
              const double bound = std::sqrt(6.0 / (static_cast<double>(gcn.in_channels) + gcn.out_channels));
              Fill(gcn.weight, {gcn.out_channels, gcn.in_channels}, draw, bound);
              if (gcn.bias.present || !gcn.bias.origin.empty()) Constant(gcn.bias, gcn.out_channels, 0.f);
            },
            [&](ir::BatchNorm& bn) {
              Constant(bn.gamma, bn.channels, 1.f);
              Constant(bn.beta, bn.channels, 0.f);
              Constant(bn.running_mean, bn.channels, 0.f);
              Constant(bn.running_var, bn.channels, 1.f);
            },
            [&](ir::DefinedLayer& defined) {
              ir::DefinedOp& op = defined.op();
              for (const ir::TensorSpec& spec : op.tensor_specs()) {
                std::vector<ir::Tensor>& tensors = op.tensors_of(spec.field);
                // As for the built-in layers: an optional tensor the author left out stays out.
                const bool authored = !tensors.empty() && (tensors[0].present || !tensors[0].origin.empty());
                if (!spec.required && !authored) continue;
                if (op.CheckFields()) continue;  // validation refuses it; CheckInitializable says why
                tensors.resize(spec.count);
                double fan = 0.0;
                for (int64_t d : spec.shape) fan += static_cast<double>(d);
                for (ir::Tensor& t : tensors) {
                  if (spec.init == ir::TensorInit::kGlorotUniform && spec.shape.size() == 2) {
                    Fill(t, spec.shape, draw, std::sqrt(6.0 / fan));
                  } else {
                    Zeros(t, spec.shape);  // draws nothing, as GCN's zero bias
                  }
                }
              }
            },
            // No tensors to draw (a LIF layer's decay and threshold are authored values).
            [](std::monostate&) {},
            [](ir::TemporalMaxPool&) {},
            [](ir::Lif&) {},
            [](ir::Flatten&) {},
            [](ir::SpikeRate&) {},
            [](ir::Voting&) {},
            [](ir::Relu&) {},
            [](ir::Sigmoid&) {},
            [](ir::FeatureMaxPool&) {},
            [](ir::Concat&) {},
        },
        layer.kind);
  }
}

}  // namespace taxel::train
