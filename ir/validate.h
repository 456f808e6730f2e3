// Validation and shape inference over the whole model graph. Every rule gives a Status naming
// the model file, the layer and the field, with what was expected and what was found.
#pragma once

#include <vector>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::ir {

// Limits that keep absurd files from allocating absurd memory.
// Plans index taxels, widths and operator rows with uint32; the compiler builds the graph
// operators with CXSparse, which counts with int. 2^30 taxels leaves room for their edges.
inline constexpr uint32_t kMaxTaxels = 1u << 30;
// Per-taxel values of one time step (taxels x channels) of any input or layer: what the plan
// checker allows for a step's width (plan/plan_check.cc, kMaxWidth).
inline constexpr uint64_t kMaxStepValues = uint64_t{1} << 24;
// Values over a whole sample (taxels x channels x time bins, or a weight matrix): a batch run
// or training keeps all of them, and a tensor holds at most this many (support/tensor_io.h).
inline constexpr uint64_t kMaxSampleValues = uint64_t{1} << 31;
// Nonzeros of a graph operator: directed edges plus a self loop per taxel, within CXSparse's int.
inline constexpr uint64_t kMaxGraphNonzeros = uint64_t{1} << 30;
inline constexpr uint32_t kMaxChannels = 1u << 14;
inline constexpr uint32_t kMaxTimeBins = 1u << 20;
inline constexpr uint32_t kMaxHops = 16;
inline constexpr uint32_t kMaxFeatures = 1u << 22;
inline constexpr double kMaxCoordinate = 1e15;
inline constexpr uint32_t kMaxInputs = 16;
inline constexpr uint32_t kMaxLayerInputs = 64;
inline constexpr size_t kMaxHyperedges = size_t{1} << 20;
inline constexpr uint64_t kMaxIncidence = uint64_t{1} << 24;  // (taxel, hyperedge) pairs
// Named graphs of a sensor besides its own; every graph is materialized, so their operators'
// nonzeros together stay within kMaxGraphNonzeros too.
inline constexpr size_t kMaxNamedGraphs = 16;

struct ModelAnalysis {
  std::vector<size_t> order;        // layer indices, each after every layer it reads
  std::vector<ValueShape> shapes;   // by layer index: what the layer emits
  std::vector<ValueShape> input_shapes;  // by model input
  ValueShape input_shape;           // input_shapes[0]
  size_t output = 0;                // the output layer's index
};

Expected<ModelAnalysis> ValidateModel(const Model& model);


}  // namespace taxel::ir
