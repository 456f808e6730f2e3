// Validation and shape inference over the whole model graph. Every rule gives a Status naming
// the model file, the layer and the field, with what was expected and what was found.
#pragma once

#include <vector>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::ir {

// Limits that keep absurd files from allocating absurd memory.
inline constexpr uint32_t kMaxTaxels = 1u << 16;
inline constexpr uint32_t kMaxChannels = 1u << 14;
inline constexpr uint32_t kMaxTimeBins = 1u << 20;
inline constexpr uint32_t kMaxHops = 16;
inline constexpr uint32_t kMaxFeatures = 1u << 22;
inline constexpr double kMaxCoordinate = 1e15;
inline constexpr uint32_t kMaxInputs = 16;
inline constexpr uint32_t kMaxLayerInputs = 64;
inline constexpr size_t kMaxHyperedges = size_t{1} << 20;
inline constexpr uint64_t kMaxIncidence = uint64_t{1} << 24;  // (taxel, hyperedge) pairs

struct ModelAnalysis {
  std::vector<size_t> order;        // layer indices, each after every layer it reads
  std::vector<ValueShape> shapes;   // by layer index: what the layer emits
  std::vector<ValueShape> input_shapes;  // by model input
  ValueShape input_shape;           // input_shapes[0]
  size_t output = 0;                // the output layer's index
};

Expected<ModelAnalysis> ValidateModel(const Model& model);


}  // namespace taxel::ir
