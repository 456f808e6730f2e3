// EvTouch-style sample sets: a directory of sample_<i>_label_<c>.npy files, or one .npy file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "support/status.h"

namespace taxel::data {

struct SampleSet {
  std::vector<std::string> files;   // one per sample (the .npy path; "<file>[b]" for batches)
  std::vector<int32_t> labels;      // -1 where unknown
  std::vector<int64_t> sample_shape;  // [taxels, channels, T]
  std::vector<float> data;          // [samples][taxels][channels][T]
  size_t size() const { return labels.size(); }
  // [count, taxels, channels, T]: the shape of `count` consecutive samples.
  std::vector<int64_t> batch_shape(size_t count) const {
    std::vector<int64_t> shape = {static_cast<int64_t>(count)};
    shape.insert(shape.end(), sample_shape.begin(), sample_shape.end());
    return shape;
  }
};

// A directory: every sample_<i>_label_<c>.npy in it, ordered by i; all must share one shape.
// A .npy file: [taxels, channels, T] (one sample) or [batch, taxels, channels, T].
// `check_shape`, when given, judges a single file's shape first (the executor's own check, so
// that the CLI and the Python module refuse a bad array with the same message).
using ShapeCheck = std::function<Status(const std::vector<int64_t>& shape)>;
Expected<SampleSet> LoadSamples(const std::string& path, const ShapeCheck& check_shape = {});

}  // namespace taxel::data
