// What the plan and model fuzzers check on every plan the executor accepts: it runs in batch
// and stream with equal scores, a stream stays within the plan bound, a static plan runs.
#pragma once

#include <vector>

#include "executor/executor.h"
#include "fuzz/fuzz_target.h"

namespace taxel_fuzz {

constexpr uint64_t kMaxFuzzInput = uint64_t{1} << 16;  // values per sample the fuzzer runs

inline void RunSpiking(const taxel::executor::Executor& exec) {
  const taxel::plan::InputSpec& in = exec.plan().inputs[0];
  uint64_t widths = 0;
  for (const taxel::plan::Step& step : exec.plan().steps) widths += step.out_width;
  if (uint64_t{in.width()} * in.time_bins > kMaxFuzzInput || widths > (uint64_t{1} << 20)) return;
  std::vector<float> sample(size_t{in.width()} * in.time_bins, 0.f);
  for (size_t i = 0; i < sample.size(); i += 3) sample[i] = 1.f;
  auto result = exec.RunBatch(sample.data(), {1, in.taxels, in.channels, in.time_bins});
  TAXEL_FUZZ_CHECK(result.ok(), "a checked plan runs a well-formed sample");
  TAXEL_FUZZ_CHECK(result->scores.size() == exec.plan().num_outputs(), "one score per output");
  TAXEL_FUZZ_CHECK(result->predictions.size() == 1 && result->predictions[0] < exec.plan().num_outputs(),
                   "the prediction is a class");
  taxel::executor::Stream stream = exec.NewStream();
  TAXEL_FUZZ_CHECK(stream.state_bytes() <= (size_t{1} << 30) + 64 * sample.size(), "stream state within the plan bound");
  std::vector<float> bins(sample.size());
  taxel::executor::ToTimeMajor(sample.data(), in.width(), in.time_bins, bins.data());
  for (uint32_t t = 0; t < in.time_bins; ++t) {
    TAXEL_FUZZ_CHECK(stream.Push(bins.data() + size_t{t} * in.width(), in.width()).ok(), "a checked plan streams");
  }
  TAXEL_FUZZ_CHECK(stream.scores() == result->scores, "streaming equals batch");
}

inline void RunStatic(const taxel::executor::Executor& exec) {
  uint64_t total = 0;
  for (const taxel::plan::InputSpec& in : exec.plan().inputs) total += in.width();
  if (total > kMaxFuzzInput) return;
  std::vector<std::vector<float>> values;
  std::vector<taxel::executor::InputView> views;
  for (const taxel::plan::InputSpec& in : exec.plan().inputs) {
    values.emplace_back(in.width(), 0.5f);
    std::vector<int64_t> shape = {1};
    if (in.taxels != 0) shape.insert(shape.end(), {in.taxels, in.channels});
    else shape.push_back(in.features);
    views.push_back({values.back().data(), shape});
  }
  auto result = exec.RunStatic(views);
  TAXEL_FUZZ_CHECK(result.ok(), "a checked static plan runs well-formed inputs");
  TAXEL_FUZZ_CHECK(result->scores.size() == exec.plan().num_outputs(), "one score per output");
}

// Runs a plan the executor accepted on well-formed inputs, if they are small enough to fuzz
// quickly, and checks what every accepted plan must do.
inline void RunAcceptedPlan(const taxel::executor::Executor& exec) {
  if (exec.plan().is_static) RunStatic(exec);
  else RunSpiking(exec);
}

}  // namespace taxel_fuzz
