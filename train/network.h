// A spiking model as a trainable network: the IR's layer DAG (branches, concat) as a LayerGraph of
// TrainLayers, run layer-major over a batch, with backpropagation through time. Built from an authored (uncompiled) IR model whose
// tensors are all present; trained values go back into a copy of that IR for export.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"
#include "train/layer_graph.h"
#include "train/layers.h"
#include "train/train_options.h"

namespace taxel::train {


// `options` with every fast path off (the bits stay the same): the reference the fast paths are
// tested and benchmarked against.
inline NetworkOptions WithoutFastPaths(NetworkOptions options) {
  options.fuse_linear_into_lif_backward = false;
  options.register_kernels = false;
  return options;
}

class Network {
 public:
  // Refuses, with the layer and reason, models it cannot train: layers without a backward pass,
  // an output that is not a spike-rate readout (or a vote over it), compiled-only fields.
  static Expected<std::unique_ptr<Network>> Build(const ir::Model& model, const NetworkOptions& options = {});

  // `samples`: [batch][taxels][channels][T] as EvTouch stores them. Returns [batch][outputs].
  const Activation& Forward(const float* samples, uint32_t batch, Mode mode);
  // After a kTrain Forward: adds dL/d(parameter) for `grad_output` = dL/d(output), [batch][outputs].
  void Backward(const float* grad_output);
  void ZeroGrad();

  std::vector<Parameter*> parameters();
  WorkerPool* pool() { return pool_.get(); }
  std::vector<Parameter*> buffers();
  uint32_t outputs() const { return outputs_; }
  const std::vector<int64_t>& sample_shape() const { return sample_shape_; }
  bool binary_input() const { return binary_input_; }  // the model takes 0/1 spikes

  // Copies every trained tensor and running statistic into `model`, which must be the model the
  // network was built from (or an architecture-identical one).
  Status WriteBack(ir::Model& model) const;

  // For tests and traces: the value a layer emitted in the last Forward, by IR layer name; null
  // for unknown names and for layers that emit their input unchanged (flatten).
  const Activation* output_of(const std::string& layer_name) const;
  // The value a layer received.
  const Activation* input_of(const std::string& layer_name) const;

 private:
  Network() = default;
  LayerGraph graph_;
  size_t output_value_ = 0;
  NetworkOptions options_;
  std::unique_ptr<WorkerPool> pool_;
  std::vector<int64_t> sample_shape_;
  bool binary_input_ = false;
  uint32_t outputs_ = 0;
};

}  // namespace taxel::train
