#include "train/layer_graph.h"

#include <algorithm>

#include "executor/static_kernels.h"

namespace taxel::train {

Status CannotTrain(const ir::Layer& layer, const std::string& why) {
  return Status::Error("layer '" + layer.name + "' (" + ir::LayerKindName(layer.kind) + "): cannot be trained: " + why);
}

Status RefuseCompiled(const ir::Layer& layer) {
  const char* result = ir::CompilerResultIn(layer.kind);
  if (result == nullptr) return Status::Ok();
  return CannotTrain(layer, std::string("it was compiled (") + result + "); train the authored model");
}

size_t LayerGraph::AddInput(bool needs_gradient) {
  needs_gradient_.push_back(needs_gradient);
  producer_.push_back(-1);
  return needs_gradient_.size() - 1;
}

bool LayerGraph::any_needs_gradient(const std::vector<size_t>& values) const {
  for (size_t v : values) {
    if (needs_gradient_[v]) return true;
  }
  return false;
}

size_t LayerGraph::AddNode(Node node, bool has_parameters, WorkerPool* pool) {
  if (node.layer) node.layer->set_pool(pool);
  node.value = needs_gradient_.size();
  needs_gradient_.push_back(has_parameters || any_needs_gradient(node.operands));
  producer_.push_back(static_cast<int64_t>(nodes_.size()));
  nodes_.push_back(std::move(node));
  return nodes_.back().value;
}

void LayerGraph::Finish() {
  values_.resize(needs_gradient_.size());
  grads_.resize(values_.size());
  consumers_.assign(values_.size(), 0);
  size_t most_operands = 0;
  for (const Node& node : nodes_) {
    for (size_t v : node.operands) ++consumers_[v];
    most_operands = std::max(most_operands, node.operands.size());
  }
  concat_operands_.resize(most_operands);
  concat_widths_.resize(most_operands);
  done_.assign(nodes_.size(), false);
}

void LayerGraph::RunNode(const Node& node, Mode mode) {
  Activation& out = values_[node.value];
  switch (node.kind) {
    case NodeKind::kLayer: node.layer->Forward(values_[node.operands[0]], out, mode); break;
    case NodeKind::kConcat: {
      // Operands share batch and time steps (validation): rows of them are joined row by row.
      const Activation& first = values_[node.operands[0]];
      uint32_t width = 0;
      bool binary = true;
      for (size_t k = 0; k < node.operands.size(); ++k) {
        const Activation& in = values_[node.operands[k]];
        concat_operands_[k] = in.values.data();
        concat_widths_[k] = in.width;
        width += in.width;
        binary = binary && in.binary;
      }
      out.Resize(first.batch, first.steps, width);
      kernels::Concat(concat_operands_.data(), concat_widths_.data(), node.operands.size(), node.concat_rows,
                      static_cast<uint32_t>(first.rows()), out.values.data());
      if (binary) out.ListActive();  // spikes joined are spikes, for event-driven readers
      break;
    }
  }
}

void LayerGraph::Forward(Mode mode) {
  for (const Node& node : nodes_) RunNode(node, mode);
}

float* LayerGraph::GradientTarget(size_t v, std::vector<float>& scratch) {
  if (!needs_gradient_[v]) return nullptr;
  if (consumers_[v] == 1) return grads_[v].data();
  scratch.resize(values_[v].values.size());
  return scratch.data();
}

void LayerGraph::Receive(size_t v, const float* grad) {
  std::vector<float>& g = grads_[v];
  for (size_t i = 0; i < g.size(); ++i) g[i] += grad[i];
}

void LayerGraph::BackwardNode(const Node& node) {
  const std::vector<float>& grad_out = grads_[node.value];
  switch (node.kind) {
    case NodeKind::kLayer: {
      const size_t v = node.operands[0];
      const int64_t below = producer_[v];
      const Node* producer = below >= 0 ? &nodes_[static_cast<size_t>(below)] : nullptr;
      const bool producer_is_layer = producer != nullptr && producer->kind == NodeKind::kLayer;
      const RowBits* needed = options_.skip_unused_input_gradients && producer_is_layer
                                  ? producer->layer->output_gradient_needed()
                                  : nullptr;
      LinearInputGradient kernel;
      if (options_.fuse_linear_into_lif_backward && needs_gradient_[v] && consumers_[v] == 1 && needed != nullptr &&
          producer->layer->takes_input_gradient_kernel() && node.layer->InputGradientKernel(grad_out.data(), kernel)) {
        // The layer below computes dL/d(its input) itself through this layer's kernel (see
        // TrainLayer): the gradient of v is never filled, and that layer is done here.
        node.layer->Backward(values_[v], values_[node.value], grad_out.data(), nullptr, needed);
        const size_t u = producer->operands[0];
        float* grad_in = consumers_[u] == 1 ? (grads_[u].resize(values_[u].values.size()), grads_[u].data())
                                            : (fused_scratch_.resize(values_[u].values.size()), fused_scratch_.data());
        producer->layer->BackwardThroughKernel(values_[u], values_[v], kernel, grad_in);
        if (consumers_[u] != 1 && needs_gradient_[u]) Receive(u, grad_in);
        done_[static_cast<size_t>(below)] = true;
        break;
      }
      float* grad_in = GradientTarget(v, scratch_);
      node.layer->Backward(values_[v], values_[node.value], grad_out.data(), grad_in, needed);
      if (grad_in != nullptr && consumers_[v] != 1) Receive(v, grad_in);
      break;
    }
    case NodeKind::kConcat: {
      // The forward's layout backwards: row r of operand k sits at the offset (within row r of
      // the output) of the operands before it.
      const Activation& out = values_[node.value];
      const uint32_t rows = node.concat_rows, out_row = out.width / rows;
      uint32_t offset = 0;
      for (size_t v : node.operands) {
        const uint32_t w = values_[v].width, len = w / rows;
        if (needs_gradient_[v]) {
          for (size_t b = 0; b < out.rows(); ++b) {
            for (uint32_t r = 0; r < rows; ++r) {
              const float* from = grad_out.data() + b * out.width + size_t{r} * out_row + offset;
              float* to = grads_[v].data() + b * w + size_t{r} * len;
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

void LayerGraph::Backward(size_t from, const float* grad, size_t end) {
  for (size_t v = 0; v < values_.size(); ++v) {
    if (!needs_gradient_[v]) continue;
    // Sums start from zero; a single reader's gradient is written whole.
    if (consumers_[v] > 1) {
      grads_[v].assign(values_[v].values.size(), 0.f);
    } else {
      grads_[v].resize(values_[v].values.size());
    }
  }
  std::copy_n(grad, grads_[from].size(), grads_[from].begin());
  std::fill(done_.begin(), done_.end(), false);
  for (size_t n = end; n-- > 0;) {
    if (!done_[n] && needs_gradient_[nodes_[n].value]) BackwardNode(nodes_[n]);
  }
}

std::vector<Parameter*> LayerGraph::parameters() {
  std::vector<Parameter*> all;
  for (Node& node : nodes_) {
    if (node.layer) for (Parameter* p : node.layer->parameters()) all.push_back(p);
  }
  return all;
}

std::vector<Parameter*> LayerGraph::buffers() {
  std::vector<Parameter*> all;
  for (Node& node : nodes_) {
    if (node.layer) for (Parameter* p : node.layer->buffers()) all.push_back(p);
  }
  return all;
}

Status LayerGraph::WriteBack(ir::Model& model) const {
  for (const Node& node : nodes_) {
    if (node.ir_index >= model.layers.size() || model.layers[node.ir_index].name != node.name) {
      return Status::Error("model does not match the trained network at layer '" + node.name + "'");
    }
    if (node.layer) node.layer->WriteBack(model.layers[node.ir_index].kind);
  }
  return Status::Ok();
}

const LayerGraph::Node* LayerGraph::node_named(const std::string& name) const {
  for (const Node& node : nodes_) {
    if (node.name == name) return &node;
  }
  return nullptr;
}

int64_t LayerGraph::value_named(const std::string& name) const {
  if (const Node* node = node_named(name)) return static_cast<int64_t>(node->value);
  for (const auto& [alias, v] : aliases_) {
    if (alias == name) return static_cast<int64_t>(v);
  }
  return -1;
}

}  // namespace taxel::train
