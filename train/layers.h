// The trainable layers: each runs a whole batch layer-major (all time steps of a layer before the
// next layer, which is exact because no spiking layer feeds back into an earlier one) and keeps
// what its backward pass needs. Values are rows of `width` floats; row b * steps + t is sample b
// at time step t, so a node-major [taxels, channels] step is one row, as Flatten expects.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ir/defined_op.h"
#include "ir/model.h"
#include "train/linear_input_gradient.h"
#include "train/worker_pool.h"
#include "train/train_options.h"

namespace taxel::train {

struct Activation {
  uint32_t batch = 0;
  uint32_t steps = 0;  // 1 once time is reduced
  uint32_t width = 0;
  std::vector<float> values;  // [batch * steps][width]
  // For binary values: the indices of the 1s of row r are active[active_begin[r] ..
  // active_begin[r + 1]) (event-driven linear and conv); active may be longer.
  bool binary = false;
  std::vector<uint32_t> active;
  std::vector<uint32_t> active_begin;  // rows + 1

  size_t rows() const { return size_t{batch} * steps; }
  // Values are left as they were: every layer writes all of its output.
  void Resize(uint32_t b, uint32_t s, uint32_t w) {
    batch = b, steps = s, width = w;
    values.resize(rows() * width);
    binary = false;
  }
  const float* row(size_t r) const { return values.data() + r * width; }
  float* row(size_t r) { return values.data() + r * width; }
  void ListActive();  // fills active/active_begin from values (which must be 0/1)
};

// Per row, the entries whose gradient a layer uses, as bits: entry i of row r is bit i % 32 of
// words[r * words_per_row + i / 32].
struct RowBits {
  uint32_t words_per_row = 0;
  std::vector<uint32_t> words;
};

// A trained tensor in the layout its kernels want; `ToIr`/`FromIr` convert from the model's.
struct Parameter {
  std::string name;  // "<layer>.<field>", as in exported weights
  std::vector<float> value;
  std::vector<float> grad;
  bool decays = false;  // a weight that TrainOptions::weight_decay shrinks (not a bias or tdBN's)
};

enum class Mode { kTrain, kEval };

// How LIF layers turn membranes into spikes. kSmooth replaces the step by a sigmoid of slope 1/width
// with its exact derivative, so that finite differences can check the backward pass.

class TrainLayer {
 public:
  virtual ~TrainLayer() = default;
  const std::string& name() const { return name_; }

  // Sets `out`'s shape and values from `in`. In kTrain mode it keeps what Backward needs and
  // (batch norm) uses and updates batch statistics.
  virtual void Forward(const Activation& in, Activation& out, Mode mode) = 0;

  // From dL/d(out) adds into every parameter's grad; writes dL/d(in) into grad_in unless it is
  // null. When grad_in_needed is given, only its entries of grad_in are used (the layer may write
  // 0 elsewhere).
  virtual void Backward(const Activation& in, const Activation& out, const float* grad_out,
                        float* grad_in, const RowBits* grad_in_needed) = 0;

  virtual std::vector<Parameter*> parameters() { return {}; }
  // State that is not trained but changes in training (running statistics; grad stays empty).
  virtual std::vector<Parameter*> buffers() { return {}; }

  // Entries of this layer's output whose gradient it uses (LIF: where the surrogate is nonzero),
  // passed as grad_in_needed to the layer below it; null when it uses all of them.
  virtual const RowBits* output_gradient_needed() const { return nullptr; }

  // A linear layer over a LIF layer backpropagates as one pass (Network::Backward): the linear
  // layer's Backward is called with grad_in null (parameters only), then the LIF layer computes
  // dL/d(its output) itself, block by block, through the linear layer's kernel. This keeps the
  // [rows][width] output gradient of the widest layer out of memory; the bits are the same.
  //
  // The linear layer's input-gradient kernel for `grad_out`; false when the layer passes no
  // gradient to its input.
  virtual bool InputGradientKernel(const float* /*grad_out*/, LinearInputGradient& /*kernel*/) const { return false; }
  // Whether BackwardThroughKernel can stand in for Backward with `needed` as grad_in_needed.
  virtual bool takes_input_gradient_kernel() const { return false; }
  // Backward with dL/d(out) = kernel's input gradient where this layer's output_gradient_needed()
  // is set and 0 elsewhere.
  virtual void BackwardThroughKernel(const Activation& /*in*/, const Activation& /*out*/,
                                     const LinearInputGradient& /*kernel*/, float* /*grad_in*/) {}

  // Writes trained values (and running statistics) back into the IR layer they came from.
  virtual void WriteBack(ir::LayerKind& kind) const = 0;

  // Threads for the layer's loops (null: the caller's thread only).
  void set_pool(WorkerPool* pool) { pool_ = pool; }

 protected:
  explicit TrainLayer(std::string name) : name_(std::move(name)) {}
  // fn(begin, end) over pieces of [0, n), in parallel when there is a pool.
  template <class Fn>
  void For(size_t n, Fn&& fn, size_t grain = 1) const {
    ParallelFor(pool_, n, std::forward<Fn>(fn), grain);
  }
  WorkerPool* pool_ = nullptr;

 private:
  std::string name_;
};

// Factories, one per file. Each copies the IR layer's tensors, which must be present; the
// TAGConv's propagation operator must have been computed (compiler::NormalizeGraph).
std::unique_ptr<TrainLayer> MakeTemporalMaxPool(const std::string& name, const ir::TemporalMaxPool& pool);
// register_kernels: the per-node products of TactileSGNet's shape with register accumulators
// (tag_conv_kernels.h; the same bits as the plain loops, which `false` keeps).
std::unique_ptr<TrainLayer> MakeTagConv(const std::string& name, const ir::TagConv& conv,
                                        uint32_t nodes, bool needs_input_gradient, bool register_kernels = true);
std::unique_ptr<TrainLayer> MakeBatchNorm(const std::string& name, const ir::BatchNorm& bn,
                                          float momentum);
// learn_parameters: the layer's decay and threshold are trained too (PLIF-style, one of each
// per layer), as parameters "<name>.decay" and "<name>.threshold" written back into the IR.
std::unique_ptr<TrainLayer> MakeLif(const std::string& name, const ir::Lif& lif, const SpikeFunction& spike,
                                    bool learn_parameters = false);
// register_kernels: the binary forward and weight gradient at widths 128 and 256 with the sums
// or the output gradient in registers (the same bits as the plain loops, which `false` keeps).
std::unique_ptr<TrainLayer> MakeLinear(const std::string& name, const ir::Linear& linear,
                                       bool needs_input_gradient, bool register_kernels = true);
std::unique_ptr<TrainLayer> MakeSpikeRate(const std::string& name);
// The mean rate of each class's population of group_size neurons (neurons c*group_size ..
// (c+1)*group_size - 1), summed in double as the executor's vote is.
std::unique_ptr<TrainLayer> MakeVoting(const std::string& name, const ir::Voting& voting);
// A defined op (ir/defined_op.h) trained through `definition`, its definition's layer built
// from the unmixed definition (ir::DefinitionTensors::kOwn).
std::unique_ptr<TrainLayer> MakeDefinedLayer(const std::string& name, const ir::DefinedOp& op,
                                             std::unique_ptr<TrainLayer> definition);

}  // namespace taxel::train
