#include "train/static_network.h"

#include <algorithm>

#include "compiler/passes.h"
#include "executor/static_kernels.h"
#include "ir/validate.h"
#include "support/overloaded.h"
#include "train/static_layers.h"

namespace taxel::train {
namespace {

Status Refuse(const ir::Layer& layer, const std::string& why) {
  return Status::Error("layer '" + layer.name + "' (" + ir::LayerKindName(layer.kind) +
                       "): cannot be trained: " + why);
}

bool HasFusedEpilogue(const ir::LayerKind& kind) {
  const ir::Epilogue* epilogue = ir::EpilogueOf(kind);
  return epilogue != nullptr && !epilogue->fused_layers.empty();
}

}  // namespace

Expected<std::unique_ptr<StaticNetwork>> StaticNetwork::Build(const ir::Model& model,
                                                              const StaticNetworkOptions& options) {
  const std::string where = model.source_path.empty() ? "model" : model.source_path;
  if (!model.is_static()) return Status::Error(where + ": not a static model (execution: STATIC)");
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  // The propagation operators, from the same passes the compiler runs.
  ir::Model graph = model;
  compiler::PassLog log;
  TAXEL_RETURN_IF_ERROR(compiler::MaterializeHypergraphs(graph, log));
  TAXEL_RETURN_IF_ERROR(compiler::BuildGraphOperators(graph, log));

  std::unique_ptr<StaticNetwork> net(new StaticNetwork());
  net->options_ = options;
  if (options.threads > 1) net->pool_ = std::make_unique<WorkerPool>(options.threads);
  const size_t inputs = model.inputs.size();
  std::vector<size_t> value_of_layer(model.layers.size(), 0);
  for (const ir::ValueShape& shape : analysis->input_shapes) {
    net->input_widths_.push_back(static_cast<uint32_t>(shape.elements()));
    net->needs_gradient_.push_back(options.input_gradients);
  }
  auto value_named = [&](const std::string& name) -> size_t {
    for (size_t i = 0; i < inputs; ++i) {
      if (model.inputs[i].name == name) return i;
    }
    for (size_t l = 0; l < model.layers.size(); ++l) {
      if (model.layers[l].name == name) return value_of_layer[l];
    }
    return 0;  // validation guarantees every name resolves
  };
  bool any_parameters = false;
  for (size_t index : analysis->order) {
    const ir::Layer& layer = graph.layers[index];
    if (HasFusedEpilogue(layer.kind)) {
      return Refuse(layer, "it was compiled (an epilogue is fused into it); train the authored model").WithContext(where);
    }
    Node node;
    node.ir_index = index;
    node.name = layer.name;
    for (const std::string& name : layer.inputs) node.operands.push_back(value_named(name));
    bool operand_gradient = false;
    for (size_t v : node.operands) operand_gradient = operand_gradient || net->needs_gradient_[v];
    bool has_parameters = false;
    // One case per layer kind: a training layer, or a node kind of the network's own.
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
              node.kind = NodeKind::kCopy;  // rows are node-major already: flatten changes nothing
              return true;
            },
            [&](const ir::Concat&) {
              node.kind = NodeKind::kConcat;
              // Each operand's rows (a taxel's channels, or one feature vector) end to end, row by row.
              const ir::ValueShape& shape = analysis->shapes[index];
              node.concat_rows = static_cast<uint32_t>(shape.elements() / shape.dims.back());
              for (size_t v : node.operands) {
                const ir::ValueShape& in = v < inputs ? analysis->input_shapes[v]
                                                      : analysis->shapes[net->nodes_[v - inputs].ir_index];
                node.concat_widths.push_back(static_cast<uint32_t>(in.elements()));
              }
              net->concat_operands_.resize(std::max(net->concat_operands_.size(), node.operands.size()));
              return true;
            },
            // Spiking-model layers (and an empty kind) have no static training layer.
            [](const std::monostate&) { return false; },
            [](const ir::TemporalMaxPool&) { return false; },
            [](const ir::TagConv&) { return false; },
            [](const ir::BatchNorm&) { return false; },
            [](const ir::Lif&) { return false; },
            [](const ir::SpikeRate&) { return false; },
            [](const ir::Voting&) { return false; },
        },
        layer.kind);
    if (!trainable) return Refuse(layer, "it has no backward pass for static models").WithContext(where);
    if (node.layer) node.layer->set_pool(net->pool_.get());
    any_parameters = any_parameters || has_parameters;
    node.value = inputs + net->nodes_.size();
    value_of_layer[index] = node.value;
    net->needs_gradient_.push_back(has_parameters || operand_gradient);
    net->nodes_.push_back(std::move(node));
  }
  if (!any_parameters) return Status::Error(where + ": cannot be trained: no layer has parameters");
  net->values_.resize(inputs + net->nodes_.size());
  net->consumers_.assign(net->values_.size(), 0);
  for (const Node& node : net->nodes_) {
    for (size_t v : node.operands) ++net->consumers_[v];
  }
  net->grads_.resize(net->values_.size());
  net->output_value_ = value_of_layer[analysis->output];
  net->output_is_sigmoid_ = std::holds_alternative<ir::Sigmoid>(graph.layers[analysis->output].kind);
  net->outputs_ = static_cast<uint32_t>(analysis->shapes[analysis->output].elements());
  return net;
}

void StaticNetwork::RunNode(const Node& node, Mode mode) {
  Activation& out = values_[node.value];
  switch (node.kind) {
    case NodeKind::kLayer: node.layer->Forward(values_[node.operands[0]], out, mode); break;
    case NodeKind::kCopy: {
      const Activation& in = values_[node.operands[0]];
      out.Resize(in.batch, 1, in.width);
      std::copy(in.values.begin(), in.values.end(), out.values.begin());
      break;
    }
    case NodeKind::kConcat: {
      uint32_t width = 0;
      for (size_t k = 0; k < node.operands.size(); ++k) {
        concat_operands_[k] = values_[node.operands[k]].values.data();
        width += node.concat_widths[k];
      }
      const uint32_t batch = values_[node.operands[0]].batch;
      out.Resize(batch, 1, width);
      kernels::Concat(concat_operands_.data(), node.concat_widths.data(), node.operands.size(), node.concat_rows, batch,
                      out.values.data());
      break;
    }
  }
}

const Activation& StaticNetwork::Forward(const std::vector<const float*>& inputs, uint32_t batch, Mode mode) {
  for (size_t i = 0; i < input_widths_.size(); ++i) {
    Activation& value = values_[i];
    value.Resize(batch, 1, input_widths_[i]);
    std::copy_n(inputs[i], value.values.size(), value.values.begin());
  }
  for (const Node& node : nodes_) RunNode(node, mode);
  return values_[output_value_];
}

const Activation* StaticNetwork::logits() const {
  if (!output_is_sigmoid_) return nullptr;
  return &values_[nodes_.back().operands[0]];
}

void StaticNetwork::BackwardNode(const Node& node) {
  const std::vector<float>& grad_out = grads_[node.value];
  // A value read by one node takes its gradient as written; one read by several sums them.
  auto receive = [&](size_t v, const float* from) {
    std::vector<float>& g = grads_[v];
    if (consumers_[v] == 1) {
      std::copy_n(from, g.size(), g.begin());
    } else {
      for (size_t i = 0; i < g.size(); ++i) g[i] += from[i];
    }
  };
  switch (node.kind) {
    case NodeKind::kLayer: {
      const size_t v = node.operands[0];
      float* grad_in = nullptr;
      if (needs_gradient_[v]) {
        if (consumers_[v] == 1) {
          grad_in = grads_[v].data();
        } else {
          scratch_.resize(values_[v].values.size());
          grad_in = scratch_.data();
        }
      }
      node.layer->Backward(values_[v], values_[node.value], grad_out.data(), grad_in, nullptr);
      if (grad_in != nullptr && consumers_[v] != 1) receive(v, grad_in);
      break;
    }
    case NodeKind::kCopy:
      if (needs_gradient_[node.operands[0]]) receive(node.operands[0], grad_out.data());
      break;
    case NodeKind::kConcat: {
      // The forward's layout backwards: row r of operand k sits at offset (within row r of the
      // output) of the operands before it.
      const uint32_t batch = values_[node.value].batch, width = values_[node.value].width;
      const uint32_t rows = node.concat_rows, out_row = width / rows;
      uint32_t offset = 0;
      for (size_t v : node.operands) {
        const uint32_t w = values_[v].width, len = w / rows;
        if (needs_gradient_[v]) {
          for (uint32_t b = 0; b < batch; ++b) {
            for (uint32_t r = 0; r < rows; ++r) {
              const float* from = grad_out.data() + size_t{b} * width + size_t{r} * out_row + offset;
              float* to = grads_[v].data() + size_t{b} * w + size_t{r} * len;
              if (consumers_[v] == 1) {
                std::copy_n(from, len, to);
              } else {
                for (uint32_t i = 0; i < len; ++i) to[i] += from[i];
              }
            }
          }
        }
        offset += len;
      }
      break;
    }
  }
}

void StaticNetwork::Backward(const float* grad, bool grad_is_for_logits) {
  for (size_t v = 0; v < values_.size(); ++v) {
    if (!needs_gradient_[v]) continue;
    // Sums start from zero; a single reader's gradient is written whole.
    if (consumers_[v] > 1) {
      grads_[v].assign(values_[v].values.size(), 0.f);
    } else {
      grads_[v].resize(values_[v].values.size());
    }
  }
  size_t last = nodes_.size();
  if (grad_is_for_logits) {
    // The output sigmoid is the last node; its input receives the gradient directly.
    const size_t logits_value = nodes_.back().operands[0];
    std::copy_n(grad, grads_[logits_value].size(), grads_[logits_value].begin());
    --last;
  } else {
    std::copy_n(grad, grads_[output_value_].size(), grads_[output_value_].begin());
  }
  for (size_t n = last; n-- > 0;) {
    if (needs_gradient_[nodes_[n].value]) BackwardNode(nodes_[n]);
  }
}

std::vector<Parameter*> StaticNetwork::parameters() {
  std::vector<Parameter*> all;
  for (Node& node : nodes_) {
    if (!node.layer) continue;
    for (Parameter* p : node.layer->parameters()) all.push_back(p);
  }
  return all;
}

Status StaticNetwork::WriteBack(ir::Model& model) const {
  for (const Node& node : nodes_) {
    if (node.ir_index >= model.layers.size() || model.layers[node.ir_index].name != node.name) {
      return Status::Error("model does not match the trained network at layer '" + node.name + "'");
    }
    if (node.layer) node.layer->WriteBack(model.layers[node.ir_index].kind);
  }
  return Status::Ok();
}

const Activation* StaticNetwork::output_of(const std::string& layer_name) const {
  for (const Node& node : nodes_) {
    if (node.name == layer_name) return &values_[node.value];
  }
  return nullptr;
}

}  // namespace taxel::train
