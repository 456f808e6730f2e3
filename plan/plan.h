// The compiled plan: what the executor runs. A flat chain of steps with every operator
// precomputed; it knows nothing of the authoring format or the compiler.
#pragma once

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace taxel::plan {

// Version 1: first plan format. The executor refuses other versions, naming both.
inline constexpr uint32_t kPlanVersion = 1;

struct InputSpec {
  std::string name;
  uint32_t taxels = 0;
  uint32_t channels = 0;
  uint32_t time_bins = 0;
  bool binary = false;
  uint32_t width() const { return taxels * channels; }
};

struct TemporalMaxPoolOp {
  uint32_t window = 0;
  uint32_t stride = 0;
};

enum class ConvStrategy : uint32_t { kHopsOnInputs = 1, kHopsOnOutputs = 2, kEventColumns = 3 };
const char* ConvStrategyName(ConvStrategy strategy);

// TAGConv, optionally reading through a fused temporal max-pool of its input (compression).
struct GraphConvOp {
  uint32_t nodes = 0;
  uint32_t in_channels = 0;
  uint32_t out_channels = 0;
  uint32_t hops = 0;  // K
  uint32_t pool_window = 1;  // 1/1: no fused pooling
  uint32_t pool_stride = 1;
  ConvStrategy strategy = ConvStrategy::kHopsOnInputs;
  // P in CSR form (rows = targets), for the hop strategies.
  std::vector<uint32_t> row_begin;
  std::vector<uint32_t> column;
  std::vector<float> value;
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

struct LinearOp {
  uint32_t in_features = 0;
  uint32_t out_features = 0;
  std::vector<float> weight_by_input;  // [in][out]: row j is what input j adds to every output
  std::vector<float> bias;             // [out] (zeros when the model has none)
};

struct SpikeRateOp {};
struct VotingOp {
  uint32_t num_classes = 0;
  uint32_t group_size = 0;
};

using Op = std::variant<TemporalMaxPoolOp, GraphConvOp, ChannelAffineOp, LifOp, LinearOp,
                        SpikeRateOp, VotingOp>;
const char* OpName(const Op& op);

struct Step {
  std::string name;        // the model layer(s) it came from
  Op op;
  uint32_t in_width = 0;   // values per time step in
  uint32_t out_width = 0;  // values per time step out (or in the final readout)
  bool binary_input = false;
  uint32_t time_steps_out = 0;  // 0 for readouts
};

struct Plan {
  uint32_t version = kPlanVersion;
  std::string model_name;
  std::string producer;
  InputSpec input;
  std::vector<Step> steps;
  uint32_t num_outputs() const { return steps.empty() ? 0 : steps.back().out_width; }
};

}  // namespace taxel::plan
