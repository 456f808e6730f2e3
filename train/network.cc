#include "train/network.h"

#include <algorithm>
#include <map>

#include "compiler/pipeline.h"
#include "ir/graph_edit.h"
#include "ir/validate.h"
#include "support/overloaded.h"
#include "train/static_layers.h"

namespace taxel::train {
namespace {


}  // namespace

Expected<std::unique_ptr<Network>> Network::Build(const ir::Model& model, const NetworkOptions& options) {
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  // The propagation operators, from the same passes the compiler runs.
  ir::Model graph = model;
  compiler::PassLog log;
  TAXEL_RETURN_IF_ERROR(compiler::BuildLayerOperators(graph, log, ir::DefinitionTensors::kOwn));

  std::unique_ptr<Network> net(new Network());
  net->options_ = options;
  net->graph_ = LayerGraph({options.skip_unused_input_gradients, options.fuse_linear_into_lif_backward});
  LayerGraph& g = net->graph_;
  if (options.threads > 1) net->pool_ = std::make_unique<WorkerPool>(options.threads);
  net->binary_input_ = model.inputs[0].binary;
  net->sample_shape_ = {model.inputs[0].taxels, model.inputs[0].channels, model.inputs[0].time_bins};
  const std::string where = model.source_path.empty() ? "model" : model.source_path;
  g.AddInput(false);
  std::map<std::string, size_t> value_of{{model.inputs[0].name, 0}};
  const ir::Layer& output = graph.layers[analysis->output];
  bool any_parameters = false;
  for (const size_t index : analysis->order) {
    const ir::Layer& layer = graph.layers[index];
    LayerGraph::Node node;
    node.ir_index = index;
    node.name = layer.name;
    for (const std::string& in : layer.inputs) node.operands.push_back(value_of.at(in));
    const bool operand_gradient = g.any_needs_gradient(node.operands);
    bool has_parameters = false;
    TAXEL_RETURN_IF_ERROR(RefuseCompiled(layer).WithContext(where));
    // Hypergraph and GCN convs: the static models' layer, over rows of time steps.
    const auto graph_conv = [&] {
      has_parameters = true;
      node.layer = MakeGraphConv(layer.name, layer.kind, operand_gradient);
      return Status::Ok();
    };
    const auto no_backward = [&] {
      return CannotTrain(layer, "it has no backward pass; the output must be a spike_rate readout").WithContext(where);
    };
    // One case per layer kind: a training layer, a node kind of the graph's own, or (flatten) none.
    Status built = std::visit(
        Overloaded{
            [&](const ir::TemporalMaxPool& pool) -> Status {
              node.layer = MakeTemporalMaxPool(layer.name, pool);
              return Status::Ok();
            },
            [&](const ir::TagConv& conv) -> Status {
              has_parameters = true;
              node.layer = MakeTagConv(layer.name, conv, graph.sensor.num_taxels, operand_gradient,
                                       options.register_kernels);
              return Status::Ok();
            },
            [&](const ir::BatchNorm& bn) -> Status {
              has_parameters = true;
              node.layer = MakeBatchNorm(layer.name, bn, options.batch_norm_momentum);
              return Status::Ok();
            },
            [&](const ir::Lif& lif) -> Status {
              has_parameters = options.learn_lif_parameters;
              node.layer = MakeLif(layer.name, lif, options.spike, options.learn_lif_parameters);
              return Status::Ok();
            },
            [&](const ir::Linear& linear) -> Status {
              has_parameters = true;
              node.layer = MakeLinear(layer.name, linear, operand_gradient, options.register_kernels);
              return Status::Ok();
            },
            [&](const ir::Flatten&) -> Status {
              return Status::Ok();  // rows are node-major already: flatten changes nothing
            },
            [&](const ir::Concat&) -> Status {
              node.kind = LayerGraph::NodeKind::kConcat;
              const ir::ValueShape& shape = analysis->shapes[index];
              node.concat_rows = static_cast<uint32_t>(shape.elements() / shape.dims.back());
              return Status::Ok();
            },
            [&](const ir::SpikeRate&) -> Status {
              const bool voted = std::holds_alternative<ir::Voting>(output.kind) && output.inputs[0] == layer.name;
              if (index != analysis->output && !voted) {
                return CannotTrain(layer, "the spike-rate readout must be the output, or feed only a voting output (found "
                                     "another layer after it)")
                    .WithContext(where);
              }
              node.layer = MakeSpikeRate(layer.name);
              return Status::Ok();
            },
            [&](const ir::Voting& voting) -> Status {
              const ir::Layer* rates = ir::FindLayer(graph, layer.inputs[0]);
              if (rates == nullptr || !std::holds_alternative<ir::SpikeRate>(rates->kind)) {
                return CannotTrain(layer, "a voting readout must take the spike-rate readout's rates").WithContext(where);
              }
              node.layer = MakeVoting(layer.name, voting);
              return Status::Ok();
            },
            // Static-model layers (and an empty kind) have no spiking training layer.
            [&](const std::monostate&) { return no_backward(); },
            [&](const ir::HypergraphConv&) { return graph_conv(); },
            [&](const ir::GcnConv&) { return graph_conv(); },
            [&](const ir::Relu&) { return no_backward(); },
            [&](const ir::Sigmoid&) { return no_backward(); },
            [&](const ir::FeatureMaxPool&) { return no_backward(); },
            [&](const ir::DefinedLayer&) {  // expanded by BuildLayerOperators
              return CannotTrain(layer, "internal: a defined op was not expanded").WithContext(where);
            },
        },
        layer.kind);
    TAXEL_RETURN_IF_ERROR(built);
    // A defined op trains its own tensors through its definition's layer.
    if (const auto* defined = std::get_if<ir::DefinedLayer>(&model.layers[index].kind); defined && node.layer) {
      node.layer = MakeDefinedLayer(layer.name, defined->op(), std::move(node.layer));
    }
    any_parameters = any_parameters || has_parameters;
    value_of[layer.name] = std::holds_alternative<ir::Flatten>(layer.kind)
                               ? g.AddAlias(layer.name, node.operands[0])
                               : g.AddNode(std::move(node), has_parameters, net->pool_.get());
  }
  if (!(std::holds_alternative<ir::SpikeRate>(output.kind) || std::holds_alternative<ir::Voting>(output.kind))) {
    return Status::Error(where + ": cannot be trained: the output must be a spike_rate readout, or a voting one over it "
                         "(the loss is MSE on rates)");
  }
  if (!any_parameters) return Status::Error(where + ": cannot be trained: no layer has parameters");
  g.Finish();
  net->output_value_ = value_of.at(output.name);
  net->outputs_ = analysis->shapes[analysis->output].dims.back();
  return net;
}

const Activation& Network::Forward(const float* samples, uint32_t batch, Mode mode) {
  const uint32_t taxels = static_cast<uint32_t>(sample_shape_[0]);
  const uint32_t channels = static_cast<uint32_t>(sample_shape_[1]);
  const uint32_t steps = static_cast<uint32_t>(sample_shape_[2]);
  Activation& input = graph_.value(0);
  input.Resize(batch, steps, taxels * channels);
  for (uint32_t b = 0; b < batch; ++b) {
    const float* sample = samples + size_t{b} * taxels * channels * steps;
    for (uint32_t f = 0; f < taxels * channels; ++f) {
      for (uint32_t t = 0; t < steps; ++t) input.row(size_t{b} * steps + t)[f] = sample[size_t{f} * steps + t];
    }
  }
  if (binary_input_) input.ListActive();
  graph_.Forward(mode);
  return graph_.value(output_value_);
}

void Network::Backward(const float* grad_output) {
  graph_.Backward(output_value_, grad_output, graph_.node_count());
}

void Network::ZeroGrad() {
  for (Parameter* p : parameters()) std::fill(p->grad.begin(), p->grad.end(), 0.f);
}

std::vector<Parameter*> Network::parameters() { return graph_.parameters(); }

std::vector<Parameter*> Network::buffers() { return graph_.buffers(); }

Status Network::WriteBack(ir::Model& model) const { return graph_.WriteBack(model); }

const Activation* Network::output_of(const std::string& layer_name) const {
  const LayerGraph::Node* node = graph_.node_named(layer_name);
  return node ? &graph_.value(node->value) : nullptr;
}

const Activation* Network::input_of(const std::string& layer_name) const {
  const LayerGraph::Node* node = graph_.node_named(layer_name);
  return node ? &graph_.value(node->operands[0]) : nullptr;
}

}  // namespace taxel::train
