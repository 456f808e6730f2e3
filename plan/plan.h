// The compiled plan: what the executor runs. Values are numbered: the plan's inputs first, then
// one per step (the step's result), so step i defines value inputs.size() + i; every step names
// its operands by value number, each defined before it (a DAG in topological order). Every
// operator is precomputed; the plan knows nothing of the authoring format or the compiler.
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace taxel::plan {

// Version 1: first plan format (a chain). Version 2: several inputs, steps with operands,
// static models with planned buffers. Version 3: one sparse operator record. Version 4: spiking
// plans are DAGs too (fan-out, concat). Version 5: linear and fully connected weights in bf16 or
// int8. The executor refuses other versions, naming both.
inline constexpr uint32_t kPlanVersion = 5;

// A per-taxel input [taxels, channels] per time bin (spiking) or per frame (static, time_bins
// 0), or a feature vector [features] (taxels 0).
struct InputSpec {
  std::string name;
  uint32_t taxels = 0;
  uint32_t channels = 0;
  uint32_t time_bins = 0;
  bool binary = false;
  uint32_t features = 0;
  std::vector<std::string> fields;  // data-folder fields joined into it (the model's); empty: {name}
  uint32_t width() const { return taxels != 0 ? taxels * channels : features; }
};

struct TemporalMaxPoolOp {
  uint32_t window = 0;
  uint32_t stride = 0;
};

enum class ConvStrategy : uint32_t { kHopsOnInputs = 1, kHopsOnOutputs = 2, kEventColumns = 3 };
const char* ConvStrategyName(ConvStrategy strategy);

// The one sparse operator type of plans, the executor and the trainers: float CSR, rows x cols,
// each row's columns ascending (graph propagation P, hypergraph factors, G).
struct CsrMatrix {
  uint32_t rows = 0, cols = 0;
  std::vector<uint32_t> row_begin;  // rows + 1
  std::vector<uint32_t> column;
  std::vector<float> value;
  size_t nonzeros() const { return column.size(); }
};
// The transpose, each of its rows listing its columns ascending.
CsrMatrix Transposed(const CsrMatrix& m);

// TAGConv, optionally reading through a fused temporal max-pool of its input (compression).
struct GraphConvOp {
  uint32_t nodes = 0;
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  uint32_t hops = 0;  // K
  uint32_t pool_window = 1;  // 1/1: no fused pooling
  uint32_t pool_stride = 1;
  ConvStrategy strategy = ConvStrategy::kHopsOnInputs;
  CsrMatrix propagation;  // P, nodes x nodes (rows = targets), for the hop strategies
  std::vector<float> hop_weights;  // [K+1][in][out]
  // Binary input, hops on inputs: column j of P^k, [K+1][nodes j][padded_nodes() i] = P^k[i][j],
  // each column zero-padded to a multiple of 16 floats so that adding one is whole vectors.
  std::vector<float> hop_columns;
  uint32_t padded_nodes() const { return (nodes + 15) / 16 * 16; }
  std::vector<float> bias;         // [out] (zeros when the model has none)
  // kEventColumns: row (node*in + channel) of the folded operator, [nodes*in][nodes*out].
  std::vector<float> event_columns;
};

// y = x * scale[c] + shift[c] over the last axis (channels); inference-time batch norm.
struct ChannelAffineOp {
  uint32_t channels = 0;
  std::vector<float> scale;
  std::vector<float> shift;
};

enum class LifReset : uint32_t { kToZero = 1, kSubtract = 2 };
struct LifOp {
  float decay = 0.f;
  float threshold = 0.f;
  LifReset reset = LifReset::kToZero;
};

// How a linear or fully connected step stores its weight matrix. Below f32 the matrix is held in
// `LowPrecisionWeights` (same layout, narrower entries) and the float matrix is empty.
enum class WeightPrecision : uint32_t { kF32 = 0, kBf16 = 1, kInt8 = 2 };
const char* WeightPrecisionName(WeightPrecision precision);
inline constexpr uint32_t WeightBytes(WeightPrecision precision) {
  return precision == WeightPrecision::kF32 ? 4 : precision == WeightPrecision::kBf16 ? 2 : 1;
}
// bf16: each weight's upper 16 bits, rounded to nearest even. int8: symmetric per output
// (TFLite's per-channel scheme, zero point 0): w ~= int8 * scale[output], int8 in [-127, 127],
// scale[o] = max |w[.][o]| / 127, so sums over binary inputs are exact integer sums.
struct LowPrecisionWeights {
  std::vector<uint16_t> bf16;
  std::vector<int8_t> int8;
  std::vector<float> scale;  // int8: one per output
};

struct LinearOp {
  uint32_t in_features = 0;
  uint32_t out_features = 0;
  std::vector<float> weight_by_input;  // [in][out]: row j is what input j adds to every output
  std::vector<float> bias;             // [out] (zeros when the model has none)
  WeightPrecision precision = WeightPrecision::kF32;
  LowPrecisionWeights low;             // [in][out] when precision is not f32
};

struct SpikeRateOp {};
struct VotingOp {
  uint32_t num_classes = 0;
  uint32_t group_size = 0;
};

// ---- Static (one frame per sample) operators. Each applies its bias, then its epilogue.

enum class Activation : uint32_t { kNone = 0, kRelu = 1, kSigmoid = 2 };
// What a producer applies to its own result: activation, then a max over groups of
// `pool_ratio` consecutive features of the last axis.
struct Epilogue {
  Activation activation = Activation::kNone;
  uint32_t pool_ratio = 1;
};

enum class PropagationForm : uint32_t { kFactored = 1, kSparse = 2, kDense = 3 };
const char* PropagationFormName(PropagationForm form);

// Hypergraph or GCN convolution: out = G (X Theta^T) + bias, then the epilogue, on X [nodes,
// in_channels] per frame (static plans) or per time step (spiking plans, where the epilogue is
// none: the layers it fuses are static-only). theta_first: G (X Theta^T), else (G X) Theta^T.
struct StaticGraphConvOp {
  uint32_t nodes = 0;
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  PropagationForm form = PropagationForm::kSparse;
  bool theta_first = true;
  CsrMatrix left, right;       // kFactored: G = left * right
  CsrMatrix g;                 // kSparse
  std::vector<float> dense_g;  // kDense: [nodes][nodes]
  std::vector<float> weight;   // Theta [out][in] (nn.Linear layout)
  std::vector<float> bias;     // [out] (zeros when the model has none)
  Epilogue epilogue;
  uint32_t out_features() const { return out_channels / epilogue.pool_ratio; }
  // Entries the propagation reads per channel: the factors' nonzeros, G's, or n^2 dense.
  size_t operator_entries() const {
    switch (form) {
      case PropagationForm::kFactored: return left.column.size() + right.column.size();
      case PropagationForm::kSparse: return g.column.size();
      case PropagationForm::kDense: return dense_g.size();
    }
    return 0;
  }
};

// Static fully connected layer: out = W x + bias, then the epilogue.
struct FullyConnectedOp {
  uint32_t in_features = 0;
  uint32_t out_features = 0;
  std::vector<float> weight;  // [out][in] (nn.Linear layout)
  std::vector<float> bias;    // [out]
  Epilogue epilogue;
  WeightPrecision precision = WeightPrecision::kF32;
  LowPrecisionWeights low;    // [out][in] when precision is not f32
};

struct ActivationOp {
  Activation activation = Activation::kRelu;
};
// Max over groups of `ratio` consecutive values of the last axis, of length `channels`.
struct FeatureMaxPoolOp {
  uint32_t channels = 0;
  uint32_t ratio = 1;
};
// Joins its operands along the last axis; rows = the product of the leading axes.
struct ConcatOp {
  uint32_t rows = 1;
};

using Op = std::variant<TemporalMaxPoolOp, GraphConvOp, ChannelAffineOp, LifOp, LinearOp,
                        SpikeRateOp, VotingOp, StaticGraphConvOp, FullyConnectedOp, ActivationOp,
                        FeatureMaxPoolOp, ConcatOp>;
const char* OpName(const Op& op);
// Which plans run an op: spiking plans (time bins), static plans (frames), or both.
enum class OpFamily { kSpiking, kStatic, kBoth };
OpFamily FamilyOf(const Op& op);

struct Step {
  std::string name;        // the model layer(s) it came from
  Op op;
  uint32_t in_width = 0;   // values per time step in (sum over the operands)
  uint32_t out_width = 0;  // values per time step out (or in the final readout)
  bool binary_input = false;
  uint32_t time_steps_out = 0;  // 0 for readouts and static steps
  std::vector<uint32_t> operands;  // value numbers, each below this step's own
  uint32_t buffer = 0;     // static plans: the buffer its result lives in
};

struct Plan {
  uint32_t version = kPlanVersion;
  std::string model_name;
  std::string producer;
  bool is_static = false;
  std::vector<InputSpec> inputs;
  std::vector<Step> steps;
  uint32_t output = 0;  // value number of the result (spiking plans: the last step)
  // Static plans: per-sample floats of each buffer; steps' results share them (compile-time
  // memory planning), so the peak is the weights plus these.
  std::vector<uint32_t> buffer_floats;

  uint32_t num_values() const { return static_cast<uint32_t>(inputs.size() + steps.size()); }
  // The step that defines value v, or -1 for an input.
  int64_t StepOf(uint32_t value) const {
    return value < inputs.size() ? -1 : static_cast<int64_t>(value - inputs.size());
  }
  uint32_t ValueWidth(uint32_t value) const {
    return value < inputs.size() ? inputs[value].width() : steps[value - inputs.size()].out_width;
  }
  uint32_t num_outputs() const { return steps.empty() ? 0 : ValueWidth(output); }
};

}  // namespace taxel::plan
