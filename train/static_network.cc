#include "train/static_network.h"

#include <algorithm>
#include <map>

#include "compiler/pipeline.h"
#include "executor/static_kernels.h"
#include "ir/validate.h"
#include "support/overloaded.h"
#include "train/static_layers.h"

namespace taxel::train {

Expected<std::unique_ptr<StaticNetwork>> StaticNetwork::Build(const ir::Model& model,
                                                              const StaticNetworkOptions& options) {
  const std::string where = model.source_path.empty() ? "model" : model.source_path;
  if (!model.is_static()) return Status::Error(where + ": not a static model (execution: STATIC)");
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  // The propagation operators, from the same passes the compiler runs.
  ir::Model graph = model;
  compiler::PassLog log;
  TAXEL_RETURN_IF_ERROR(compiler::BuildLayerOperators(graph, log, ir::DefinitionTensors::kOwn));

  std::unique_ptr<StaticNetwork> net(new StaticNetwork());
  net->options_ = options;
  LayerGraph& g = net->graph_;
  if (options.threads > 1) net->pool_ = std::make_unique<WorkerPool>(options.threads);
  std::map<std::string, size_t> value_of;
  for (size_t i = 0; i < model.inputs.size(); ++i) {
    net->input_widths_.push_back(static_cast<uint32_t>(analysis->input_shapes[i].elements()));
    value_of[model.inputs[i].name] = g.AddInput(options.input_gradients);
  }
  bool any_parameters = false;
  for (size_t index : analysis->order) {
    const ir::Layer& layer = graph.layers[index];
    TAXEL_RETURN_IF_ERROR(RefuseCompiled(layer).WithContext(where));
    LayerGraph::Node node;
    node.ir_index = index;
    node.name = layer.name;
    for (const std::string& name : layer.inputs) node.operands.push_back(value_of.at(name));
    const bool operand_gradient = g.any_needs_gradient(node.operands);
    bool has_parameters = false;
    bool alias = false;
    // One case per layer kind: a training layer, a node kind of the graph's own, or (flatten) none.
    const bool trainable = std::visit(
        Overloaded{
            [&](const ir::HypergraphConv&) {
              node.layer = MakeGraphConv(layer.name, layer.kind, operand_gradient);
              has_parameters = true;
              return true;
            },
            [&](const ir::GcnConv&) {
              node.layer = MakeGraphConv(layer.name, layer.kind, operand_gradient);
              has_parameters = true;
              return true;
            },
            [&](const ir::TagConv& conv) {
              // The spiking models' TAGConv layer: a frame is one row, as a time step is.
              node.layer = MakeTagConv(layer.name, conv, graph.sensor.num_taxels, operand_gradient);
              has_parameters = true;
              return true;
            },
            [&](const ir::Linear& linear) {
              node.layer = MakeDenseLinear(layer.name, linear, operand_gradient);
              has_parameters = true;
              return true;
            },
            [&](const ir::Relu&) {
              node.layer = MakeRelu(layer.name);
              return true;
            },
            [&](const ir::Sigmoid&) {
              node.layer = MakeSigmoid(layer.name);
              return true;
            },
            [&](const ir::FeatureMaxPool& pool) {
              node.layer = MakeFeatureMaxPool(layer.name, pool.ratio);
              return true;
            },
            [&](const ir::Flatten&) {
              alias = true;  // rows are node-major already: flatten changes nothing
              return true;
            },
            [&](const ir::Concat&) {
              node.kind = LayerGraph::NodeKind::kConcat;
              // Each operand's rows (a taxel's channels, or one feature vector) end to end, row by row.
              const ir::ValueShape& shape = analysis->shapes[index];
              node.concat_rows = static_cast<uint32_t>(shape.elements() / shape.dims.back());
              return true;
            },
            // Spiking-model layers (and an empty kind) have no static training layer.
            [](const std::monostate&) { return false; },
            [](const ir::TemporalMaxPool&) { return false; },
            [](const ir::BatchNorm&) { return false; },
            [](const ir::Lif&) { return false; },
            [](const ir::SpikeRate&) { return false; },
            [](const ir::Voting&) { return false; },
            [](const ir::DefinedLayer&) { return false; },  // expanded by BuildLayerOperators
        },
        layer.kind);
    if (!trainable) return CannotTrain(layer, "it has no backward pass for static models").WithContext(where);
    // A defined op trains its own tensors through its definition's layer.
    if (const auto* defined = std::get_if<ir::DefinedLayer>(&model.layers[index].kind); defined && node.layer) {
      node.layer = MakeDefinedLayer(layer.name, defined->op(), std::move(node.layer));
    }
    any_parameters = any_parameters || has_parameters;
    value_of[layer.name] = alias ? g.AddAlias(layer.name, node.operands[0])
                                 : g.AddNode(std::move(node), has_parameters, net->pool_.get());
  }
  if (!any_parameters) return Status::Error(where + ": cannot be trained: no layer has parameters");
  g.Finish();
  const ir::Layer& output = graph.layers[analysis->output];
  net->output_value_ = value_of.at(output.name);
  net->output_is_sigmoid_ = std::holds_alternative<ir::Sigmoid>(output.kind);
  net->outputs_ = static_cast<uint32_t>(analysis->shapes[analysis->output].elements());
  return net;
}

const Activation& StaticNetwork::Forward(const std::vector<const float*>& inputs, uint32_t batch, Mode mode) {
  for (size_t i = 0; i < input_widths_.size(); ++i) {
    Activation& value = graph_.value(i);
    value.Resize(batch, 1, input_widths_[i]);
    std::copy_n(inputs[i], value.values.size(), value.values.begin());
  }
  graph_.Forward(mode);
  return graph_.value(output_value_);
}

const Activation* StaticNetwork::logits() const {
  if (!output_is_sigmoid_) return nullptr;
  return &graph_.value(graph_.nodes().back().operands[0]);
}

void StaticNetwork::Backward(const float* grad, bool grad_is_for_logits) {
  if (grad_is_for_logits) {
    // The output sigmoid is the last node; its input receives the gradient directly.
    graph_.Backward(graph_.nodes().back().operands[0], grad, graph_.node_count() - 1);
  } else {
    graph_.Backward(output_value_, grad, graph_.node_count());
  }
}

std::vector<Parameter*> StaticNetwork::parameters() { return graph_.parameters(); }

Status StaticNetwork::WriteBack(ir::Model& model) const { return graph_.WriteBack(model); }

const Activation* StaticNetwork::output_of(const std::string& layer_name) const {
  const int64_t v = graph_.value_named(layer_name);
  return v >= 0 ? &graph_.value(static_cast<size_t>(v)) : nullptr;
}

}  // namespace taxel::train
