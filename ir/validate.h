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

struct ModelAnalysis {
  std::vector<size_t> order;        // layer indices from the input to the output
  std::vector<ValueShape> shapes;   // by layer index: what the layer emits
  ValueShape input_shape;
};

Expected<ModelAnalysis> ValidateModel(const Model& model);


}  // namespace taxel::ir
