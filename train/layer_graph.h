// The one trainable graph both network kinds run: values numbered (model inputs first, then one
// per node), nodes in execution order reading values by number, a forward over the nodes and a
// backward that sums the gradients of a value read by several nodes. Spiking values are rows of
// time steps, static ones rows of frames; a node does not care which. Network and StaticNetwork
// build it from their families' layers (flatten, which moves no data, aliases its operand).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"
#include "train/layers.h"

namespace taxel::train {

// "layer 'x' (kind): cannot be trained: why", the trainers' refusal of a layer.
Status CannotTrain(const ir::Layer& layer, const std::string& why);
// Refuses a layer holding compiler results (ir::CompilerResultIn): the trainers take authored
// models. Ok for an authored layer.
Status RefuseCompiled(const ir::Layer& layer);

class LayerGraph {
 public:
  enum class NodeKind { kLayer, kConcat };
  struct Node {
    NodeKind kind = NodeKind::kLayer;
    std::unique_ptr<TrainLayer> layer;  // kLayer
    size_t ir_index = 0;
    std::string name;
    std::vector<size_t> operands;  // value numbers, each defined before the node
    size_t value = 0;              // the value it writes (set by AddNode)
    // kConcat: rows joined per row of its values (the product of the leading axes of one time
    // step or frame: taxels, or 1 for feature vectors); each operand's row is split as evenly.
    uint32_t concat_rows = 1;
  };
  struct Options {
    // Pass each layer the entries of its output gradient the layer below uses (LIF's surrogate
    // support), and backpropagate a linear layer over a LIF layer as one pass (TrainLayer).
    bool skip_unused_input_gradients = false;
    bool fuse_linear_into_lif_backward = false;
  };

  LayerGraph() = default;
  explicit LayerGraph(Options options) : options_(options) {}

  // A model input; returns its value number.
  size_t AddInput(bool needs_gradient);
  // Whether value v needs dL/dv: it depends on a parameter.
  bool needs_gradient(size_t v) const { return needs_gradient_[v]; }
  bool any_needs_gradient(const std::vector<size_t>& values) const;
  // Appends a node (operands defined before it) and returns the value it writes; has_parameters:
  // its layer has parameters (so its value needs a gradient); its layer's loops run on `pool`.
  size_t AddNode(Node node, bool has_parameters, WorkerPool* pool);
  // Another name for value v (a flatten), for value_named; returns v.
  size_t AddAlias(const std::string& name, size_t v) {
    aliases_.push_back({name, v});
    return v;
  }
  // Sizes what Forward and Backward use; call once, after the last node.
  void Finish();

  // Runs every node on values set by the caller (input(i)).
  void Forward(Mode mode);
  // After a kTrain Forward: `grad` is dL/d(value `from`) (its whole size); adds dL/d(parameter)
  // for every node before `end` (nodes from `end` on are skipped: a sigmoid taken with its loss).
  void Backward(size_t from, const float* grad, size_t end);
  size_t node_count() const { return nodes_.size(); }

  Activation& value(size_t v) { return values_[v]; }
  const Activation& value(size_t v) const { return values_[v]; }
  const std::vector<float>& gradient(size_t v) const { return grads_[v]; }
  const std::vector<Node>& nodes() const { return nodes_; }
  std::vector<Parameter*> parameters();
  std::vector<Parameter*> buffers();
  // Copies every node's trained tensors into the IR layer it came from (ir_index), which must
  // have the node's name.
  Status WriteBack(ir::Model& model) const;

  // The node named `name` (an IR layer), or null.
  const Node* node_named(const std::string& name) const;
  // The value an IR layer emitted (a flatten: its operand's), or -1.
  int64_t value_named(const std::string& name) const;

 private:
  void RunNode(const Node& node, Mode mode);
  void BackwardNode(const Node& node);
  // Where a layer writes dL/d(operand v): the value's gradient when the node is its one reader,
  // else scratch that Receive adds in. Null when v needs no gradient.
  float* GradientTarget(size_t v, std::vector<float>& scratch);
  void Receive(size_t v, const float* grad);

  Options options_;
  std::vector<Node> nodes_;
  std::vector<int64_t> producer_;          // by value: the node writing it, -1 for an input
  std::vector<Activation> values_;
  std::vector<std::vector<float>> grads_;  // by value, where needed
  std::vector<bool> needs_gradient_;       // by value
  std::vector<uint32_t> consumers_;        // by value: operand slots reading it
  std::vector<bool> done_;                 // by node, during Backward: already backpropagated
  std::vector<float> scratch_, fused_scratch_;
  std::vector<const float*> concat_operands_;
  std::vector<uint32_t> concat_widths_;
  std::vector<std::pair<std::string, size_t>> aliases_;
};

}  // namespace taxel::train
