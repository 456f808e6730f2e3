// Helpers for the resumable training states (safetensors of named float vectors).
#pragma once

#include <string>
#include <vector>

#include "support/status.h"
#include "support/tensor_io.h"

namespace taxel::train {

inline FloatTensor VectorTensor(const std::vector<float>& values) {
  return FloatTensor{{static_cast<int64_t>(values.size())}, values};
}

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

}  // namespace taxel::train
