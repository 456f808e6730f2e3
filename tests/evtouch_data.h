// Real EvTouch samples for tests and benchmarks: the zips in ../shared/data are unzipped into the
// build folder once, then read as [B, taxels, channels, T] float32.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace taxel::testing {

struct EvTouchSplit {
  std::vector<float> data;     // [samples][taxels][channels][T]
  std::vector<int64_t> shape;  // [samples, taxels, channels, T]; empty when unavailable
  std::vector<int32_t> labels;
  std::string error;           // why it is unavailable
};

// `dataset` is "Ev-Objects" or "Ev-Containers"; `split` "train" or "test".
EvTouchSplit LoadEvTouchSplit(const std::string& dataset, const std::string& split);

}  // namespace taxel::testing
