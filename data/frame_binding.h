// A split of a frames folder arranged as a static model's inputs: each input gathered from the
// data fields it names (joined along the last axis, per taxel), and the labels as targets.
#pragma once

#include <string>
#include <vector>

#include "data/frame_dataset.h"
#include "ir/model.h"
#include "plan/plan.h"
#include "support/status.h"

namespace taxel::data {

// What binding needs of a model or plan input.
struct InputBinding {
  std::string name;
  uint32_t taxels = 0, channels = 0, features = 0;  // per taxel, or a feature vector
  std::vector<std::string> fields;                  // empty: {name}
};
std::vector<InputBinding> BindingsOf(const std::vector<ir::Input>& inputs);
std::vector<InputBinding> BindingsOf(const std::vector<plan::InputSpec>& inputs);

struct BoundFrames {
  std::vector<std::vector<float>> inputs;  // per input: [count][width]
  std::vector<float> targets;              // [count][outputs]
  size_t count = 0;
};

// Refused, naming the split, input and field: a field the split lacks (the message lists those
// it has); a field whose per-frame shape is not [taxels, c] (per-taxel input) or [f] (feature
// input); channel or feature counts that do not add up to the input's; a label count other than
// the model's output count.
Expected<BoundFrames> BindFrames(const FrameSplit& split, const std::vector<InputBinding>& inputs,
                                 uint32_t outputs);

}  // namespace taxel::data
