#include "train/network.h"

#include <algorithm>

#include "compiler/passes.h"
#include "ir/validate.h"
#include "support/overloaded.h"

namespace taxel::train {
namespace {

Status Refuse(const ir::Layer& layer, const std::string& why) {
  return Status::Error("layer '" + layer.name + "' (" + ir::LayerKindName(layer.kind) +
                       "): cannot be trained: " + why);
}

}  // namespace

Expected<std::unique_ptr<Network>> Network::Build(const ir::Model& model, const NetworkOptions& options) {
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  // The propagation operators, from the same passes the compiler runs.
  ir::Model graph = model;
  compiler::PassLog log;
  TAXEL_RETURN_IF_ERROR(compiler::MaterializeGraph(graph, log));
  TAXEL_RETURN_IF_ERROR(compiler::NormalizeGraph(graph, log));

  std::unique_ptr<Network> net(new Network());
  net->options_ = options;
  if (options.threads > 1) net->pool_ = std::make_unique<WorkerPool>(options.threads);
  net->binary_input_ = model.inputs[0].binary;
  net->sample_shape_ = {model.inputs[0].taxels, model.inputs[0].channels, model.inputs[0].time_bins};
  const std::string where = model.source_path.empty() ? "model" : model.source_path;
  bool has_parameters_below = false;
  for (size_t position = 0; position < analysis->order.size(); ++position) {
    const size_t index = analysis->order[position];
    const ir::Layer& layer = graph.layers[index];
    bool has_parameters = false;
    const auto no_backward = [&] {
      return Refuse(layer, "it has no backward pass; the output must be a spike_rate readout").WithContext(where);
    };
    // One case per layer kind; a null layer (flatten) adds nothing.
    Expected<std::unique_ptr<TrainLayer>> built = std::visit(
        Overloaded{
            [&](const ir::TemporalMaxPool& pool) -> Expected<std::unique_ptr<TrainLayer>> {
              return MakeTemporalMaxPool(layer.name, pool);
            },
            [&](const ir::TagConv& conv) -> Expected<std::unique_ptr<TrainLayer>> {
              if (conv.fused_input_pool || conv.folded_batch_norm) {
                return Refuse(layer, "it was compiled (fused or folded); train the authored model").WithContext(where);
              }
              has_parameters = true;
              return MakeTagConv(layer.name, conv, graph.sensor.num_taxels, has_parameters_below,
                                 options.register_kernels);
            },
            [&](const ir::BatchNorm& bn) -> Expected<std::unique_ptr<TrainLayer>> {
              has_parameters = true;
              return MakeBatchNorm(layer.name, bn, options.batch_norm_momentum);
            },
            [&](const ir::Lif& lif) -> Expected<std::unique_ptr<TrainLayer>> {
              has_parameters = options.learn_lif_parameters;
              return MakeLif(layer.name, lif, options.spike, options.learn_lif_parameters);
            },
            [&](const ir::Linear& linear) -> Expected<std::unique_ptr<TrainLayer>> {
              has_parameters = true;
              return MakeLinear(layer.name, linear, has_parameters_below, options.register_kernels);
            },
            [&](const ir::Flatten&) -> Expected<std::unique_ptr<TrainLayer>> {
              return std::unique_ptr<TrainLayer>();  // rows are node-major already: flatten changes nothing
            },
            [&](const ir::SpikeRate&) -> Expected<std::unique_ptr<TrainLayer>> {
              const bool last = position + 1 == analysis->order.size();
              const bool voted_last = position + 2 == analysis->order.size() &&
                                      std::holds_alternative<ir::Voting>(graph.layers[analysis->order[position + 1]].kind);
              if (!last && !voted_last) {
                return Refuse(layer, "the spike-rate readout must be the output, or feed only a voting output (found "
                                     "another layer after it)")
                    .WithContext(where);
              }
              return MakeSpikeRate(layer.name);
            },
            [&](const ir::Voting& voting) -> Expected<std::unique_ptr<TrainLayer>> {
              if (position == 0 ||
                  !std::holds_alternative<ir::SpikeRate>(graph.layers[analysis->order[position - 1]].kind)) {
                return Refuse(layer, "a voting readout must take the spike-rate readout's rates").WithContext(where);
              }
              return MakeVoting(layer.name, voting);
            },
            // Static-model layers (and an empty kind) have no spiking training layer.
            [&](const std::monostate&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::HypergraphConv&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::GcnConv&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::Relu&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::Sigmoid&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::FeatureMaxPool&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
            [&](const ir::Concat&) -> Expected<std::unique_ptr<TrainLayer>> { return no_backward(); },
        },
        layer.kind);
    if (!built.ok()) return built.status();
    std::unique_ptr<TrainLayer> made = std::move(built).value();
    if (!made) continue;
    net->needs_gradient_.push_back(has_parameters_below);
    has_parameters_below = has_parameters_below || has_parameters;
    made->set_pool(net->pool_.get());
    net->layers_.push_back(std::move(made));
    net->ir_index_.push_back(index);
  }
  if (net->layers_.empty() || !(std::holds_alternative<ir::SpikeRate>(graph.layers[net->ir_index_.back()].kind) ||
                                 std::holds_alternative<ir::Voting>(graph.layers[net->ir_index_.back()].kind))) {
    return Status::Error(where + ": cannot be trained: the output must be a spike_rate readout, or a voting one over it "
                         "(the loss is MSE on rates)");
  }
  if (!has_parameters_below) return Status::Error(where + ": cannot be trained: no layer has parameters");
  net->needs_gradient_.push_back(true);
  net->values_.resize(net->layers_.size() + 1);
  net->grads_.resize(net->layers_.size() + 1);
  net->outputs_ = analysis->shapes[net->ir_index_.back()].dims.back();
  return net;
}

const Activation& Network::Forward(const float* samples, uint32_t batch, Mode mode) {
  const uint32_t taxels = static_cast<uint32_t>(sample_shape_[0]);
  const uint32_t channels = static_cast<uint32_t>(sample_shape_[1]);
  const uint32_t steps = static_cast<uint32_t>(sample_shape_[2]);
  Activation& input = values_[0];
  input.Resize(batch, steps, taxels * channels);
  for (uint32_t b = 0; b < batch; ++b) {
    const float* sample = samples + size_t{b} * taxels * channels * steps;
    for (uint32_t f = 0; f < taxels * channels; ++f) {
      for (uint32_t t = 0; t < steps; ++t) input.row(size_t{b} * steps + t)[f] = sample[size_t{f} * steps + t];
    }
  }
  if (binary_input_) input.ListActive();
  for (size_t i = 0; i < layers_.size(); ++i) layers_[i]->Forward(values_[i], values_[i + 1], mode);
  return values_.back();
}

void Network::Backward(const float* grad_output) {
  grads_.back().assign(grad_output, grad_output + values_.back().values.size());
  for (size_t i = layers_.size(); i-- > 0;) {
    const RowBits* needed = nullptr;
    if (options_.skip_unused_input_gradients && i > 0) needed = layers_[i - 1]->output_gradient_needed();
    LinearInputGradient kernel;
    if (options_.fuse_linear_into_lif_backward && needs_gradient_[i] && needed != nullptr &&
        layers_[i - 1]->takes_input_gradient_kernel() &&
        layers_[i]->InputGradientKernel(grads_[i + 1].data(), kernel)) {
      // The layer below computes grads_[i] itself as it goes (see TrainLayer): it is never filled.
      layers_[i]->Backward(values_[i], values_[i + 1], grads_[i + 1].data(), nullptr, needed);
      --i;
      grads_[i].resize(values_[i].values.size());
      layers_[i]->BackwardThroughKernel(values_[i], values_[i + 1], kernel, grads_[i].data());
    } else {
      float* grad_in = nullptr;
      if (needs_gradient_[i]) {
        grads_[i].resize(values_[i].values.size());
        grad_in = grads_[i].data();
      }
      layers_[i]->Backward(values_[i], values_[i + 1], grads_[i + 1].data(), grad_in, needed);
    }
    if (!needs_gradient_[i]) break;  // nothing below has parameters
  }
}

void Network::ZeroGrad() {
  for (Parameter* p : parameters()) std::fill(p->grad.begin(), p->grad.end(), 0.f);
}

std::vector<Parameter*> Network::parameters() {
  std::vector<Parameter*> all;
  for (auto& layer : layers_) {
    for (Parameter* p : layer->parameters()) all.push_back(p);
  }
  return all;
}

std::vector<Parameter*> Network::buffers() {
  std::vector<Parameter*> all;
  for (auto& layer : layers_) {
    for (Parameter* p : layer->buffers()) all.push_back(p);
  }
  return all;
}

Status Network::WriteBack(ir::Model& model) const {
  for (size_t i = 0; i < layers_.size(); ++i) {
    const size_t index = ir_index_[i];
    if (index >= model.layers.size() || model.layers[index].name != layers_[i]->name()) {
      return Status::Error("model does not match the trained network at layer '" + layers_[i]->name() + "'");
    }
    layers_[i]->WriteBack(model.layers[index].kind);
  }
  return Status::Ok();
}

const Activation* Network::output_of(const std::string& layer_name) const {
  for (size_t i = 0; i < layers_.size(); ++i) {
    if (layers_[i]->name() == layer_name) return &values_[i + 1];
  }
  return nullptr;
}

const Activation* Network::input_of(const std::string& layer_name) const {
  for (size_t i = 0; i < layers_.size(); ++i) {
    if (layers_[i]->name() == layer_name) return &values_[i];
  }
  return nullptr;
}

}  // namespace taxel::train
