// A static model as a trainable network: the IR's layer DAG (named inputs, concat, flatten) of
// TrainLayers run over a batch of frames, with backpropagation. Built from an authored
// (uncompiled) static IR model whose tensors are all present; trained values go back into a copy
// of that IR for export.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"
#include "train/layer_graph.h"
#include "train/layers.h"

namespace taxel::train {

struct StaticNetworkOptions {
  // Threads for one step; products are cut into fixed tiles, so any count gives the same bits.
  unsigned threads = 1;
  // Also compute dL/d(input) for every model input (gradient checks against a reference).
  bool input_gradients = false;
};

class StaticNetwork {
 public:
  // Refuses, with the layer and reason, spiking models and compiled (fused) IR.
  static Expected<std::unique_ptr<StaticNetwork>> Build(const ir::Model& model,
                                                        const StaticNetworkOptions& options = {});

  // inputs[i]: [batch][input_width(i)] for model input i, in the model's order (a per-taxel
  // input node-major, [taxels][channels]). Returns the output, [batch][outputs()].
  const Activation& Forward(const std::vector<const float*>& inputs, uint32_t batch, Mode mode);
  // After a kTrain Forward: adds dL/d(parameter) into the parameters' grads. `grad` is
  // dL/d(output); or, when `grad_is_for_logits` (the output must be a sigmoid), dL/d(its input),
  // which is how a sigmoid with cross-entropy is differentiated without cancellation.
  void Backward(const float* grad, bool grad_is_for_logits = false);

  // The output sigmoid's input of the last Forward; null when the output is not a sigmoid.
  const Activation* logits() const;
  bool output_is_sigmoid() const { return output_is_sigmoid_; }

  std::vector<Parameter*> parameters();
  WorkerPool* pool() { return pool_.get(); }
  uint32_t outputs() const { return outputs_; }
  size_t input_count() const { return input_widths_.size(); }
  uint32_t input_width(size_t i) const { return input_widths_[i]; }
  // After Backward with options.input_gradients: dL/d(input i), [batch][input_width(i)].
  const std::vector<float>& input_gradient(size_t i) const { return graph_.gradient(i); }

  // Copies every trained tensor into `model`, which must be the model the network was built
  // from (or an architecture-identical one).
  Status WriteBack(ir::Model& model) const;

  // The value a layer emitted in the last Forward, by IR layer name; null for unknown names.
  const Activation* output_of(const std::string& layer_name) const;

 private:
  StaticNetwork() = default;
  LayerGraph graph_;
  std::vector<uint32_t> input_widths_;
  StaticNetworkOptions options_;
  std::unique_ptr<WorkerPool> pool_;
  size_t output_value_ = 0;
  bool output_is_sigmoid_ = false;
  uint32_t outputs_ = 0;
};

}  // namespace taxel::train
