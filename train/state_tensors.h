// Helpers for the resumable training states (safetensors of named float vectors).
#pragma once

#include <list>
#include <map>
#include <string>
#include <vector>

#include "support/status.h"
#include "support/tensor_io.h"
#include "train/adam.h"

namespace taxel::train {

// The tensors of a state file: views of the trainer's own vectors (written without a copy, so
// saving a large model's state costs no second copy of it), and the small tensors made for it.
class StateTensors {
 public:
  void View(const std::string& name, const std::vector<float>& values) {
    views_[name] = FloatTensorView{{static_cast<int64_t>(values.size())}, values.data(), values.size()};
  }
  void Own(const std::string& name, FloatTensor tensor) {
    owned_.push_back(std::move(tensor));
    views_[name] = ViewOf(owned_.back());
  }
  Status Write(const std::string& path) const { return WriteSafetensors(path, views_, {}); }

 private:
  std::map<std::string, FloatTensorView> views_;
  std::list<FloatTensor> owned_;  // a list: the views keep pointing at them
};

// Reads `key` into `into`, which must already have the size the model needs.
inline Status RestoreVector(const SafetensorsFile& file, const std::string& key, std::vector<float>& into) {
  auto tensor = file.Get(key);
  if (!tensor.ok()) return tensor.status();
  if (tensor->data.size() != into.size()) {
    return Status::Error(file.path() + ": '" + key + "' holds " + std::to_string(tensor->data.size()) +
                         " values, the model needs " + std::to_string(into.size()) +
                         " (the state is from another model)");
  }
  into = std::move(tensor->data);
  return Status::Ok();
}

// A count stored as float: finite, a whole number, in [0, limit]; anything else is a damaged file.
inline Expected<uint32_t> CountFromFloat(const SafetensorsFile& file, const std::string& what, float value,
                                         uint32_t limit) {
  if (!(value >= 0.f) || value > static_cast<float>(limit) || value != static_cast<float>(static_cast<uint32_t>(value))) {
    return Status::Error(file.path() + ": " + what + " is " + std::to_string(value) + ", expected a whole number in 0.." +
                         std::to_string(limit));
  }
  return static_cast<uint32_t>(value);
}

// What both trainers save: every parameter and its Adam moments ("param/<name>", "adam.m/...",
// "adam.v/...", and "adam.v_max/..." when the optimizer keeps it) and the epoch and step counts
// ("progress"; counts stay below 2^24, so float holds them exactly).
inline void AddOptimizerState(const std::vector<Parameter*>& parameters, const Adam& optimizer, uint32_t epochs,
                              StateTensors& tensors) {
  for (size_t k = 0; k < parameters.size(); ++k) {
    const std::string& name = parameters[k]->name;
    const Adam::Moments& moments = optimizer.moments()[k];
    tensors.View("param/" + name, parameters[k]->value);
    tensors.View("adam.m/" + name, moments.m);
    tensors.View("adam.v/" + name, moments.v);
    if (!moments.v_max.empty()) tensors.View("adam.v_max/" + name, moments.v_max);
  }
  tensors.Own("progress", FloatTensor{{2}, {static_cast<float>(epochs), static_cast<float>(optimizer.steps())}});
}

// Restores what AddOptimizerState saved, into the parameters and the optimizer; returns the epoch
// count. A count that is not a whole number in range is a damaged file.
inline Expected<uint32_t> RestoreOptimizerState(const SafetensorsFile& file, const std::vector<Parameter*>& parameters,
                                                Adam& optimizer) {
  for (size_t k = 0; k < parameters.size(); ++k) {
    const std::string& name = parameters[k]->name;
    Adam::Moments& moments = optimizer.moments()[k];
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "param/" + name, parameters[k]->value));
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "adam.m/" + name, moments.m));
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "adam.v/" + name, moments.v));
    if (!moments.v_max.empty()) TAXEL_RETURN_IF_ERROR(RestoreVector(file, "adam.v_max/" + name, moments.v_max));
  }
  std::vector<float> progress(2);
  TAXEL_RETURN_IF_ERROR(RestoreVector(file, "progress", progress));
  // At most what `taxel train --epochs` allows: the history read next has a row per epoch.
  auto epochs = CountFromFloat(file, "the epoch count (progress[0])", progress[0], 100000);
  if (!epochs.ok()) return epochs.status();
  auto steps = CountFromFloat(file, "the optimizer step count (progress[1])", progress[1], 1u << 24);
  if (!steps.ok()) return steps.status();
  optimizer.set_steps(*steps);
  return *epochs;
}

}  // namespace taxel::train
