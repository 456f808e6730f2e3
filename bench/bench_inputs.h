// What the benchmarks run on: the golden cases' weights through models/ files, and real
// EvTouch test samples (unzipped from ../shared/data into the build folder).
#pragma once

#include <benchmark/benchmark.h>

#include <memory>
#include <optional>
#include <string>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "tests/evtouch_data.h"
#include "tests/golden_case.h"
#include "tests/test_paths.h"

namespace taxel::bench {

inline const testing::EvTouchSplit& ObjectsTestSplit() {
  static const testing::EvTouchSplit split = testing::LoadEvTouchSplit("Ev-Objects", "test");
  return split;
}

// Compiles a golden case's model (nullopt if the reference material is missing).
inline std::optional<compiler::CompileResult> Compile(const testing::GoldenCase& c,
                                                      const compiler::CompileOptions& options = {}) {
  auto compiled = testing::CompileGolden(c, options);
  if (!compiled.ok()) return std::nullopt;
  return std::move(compiled).value();
}

inline std::optional<executor::Executor> MakeExecutor(const testing::GoldenCase& c,
                                                      const compiler::CompileOptions& options = {}) {
  auto compiled = Compile(c, options);
  if (!compiled) return std::nullopt;
  auto exec = executor::Executor::Create(std::move(compiled->plan), c.name);
  if (!exec.ok()) return std::nullopt;
  return std::move(exec).value();
}

// A shipped trained model of models/ (with its own weights), compiled with default options and
// `precision` (as `taxel compile --precision` takes it).
inline std::optional<executor::Executor> MakeTrainedExecutor(const std::string& model_file,
                                                             const std::string& precision = "f32") {
  compiler::CompileOptions options;
  auto choice = compiler::ParsePrecisionChoice(precision);
  if (!choice.ok()) return std::nullopt;
  options.precision = *choice;
  auto compiled = compiler::CompileModelFile(testing::ModelPath(model_file), options);
  if (!compiled.ok()) return std::nullopt;
  auto exec = executor::Executor::Create(std::move(compiled->plan), model_file);
  if (!exec.ok()) return std::nullopt;
  return std::move(exec).value();
}

// One sample's bins, time-major [T][taxels*channels].
inline std::vector<float> TimeMajor(const testing::EvTouchSplit& split, size_t sample) {
  const uint32_t width = static_cast<uint32_t>(split.shape[1] * split.shape[2]);
  const uint32_t t_bins = static_cast<uint32_t>(split.shape[3]);
  std::vector<float> bins(size_t{width} * t_bins);
  executor::ToTimeMajor(split.data.data() + sample * width * t_bins, width, t_bins, bins.data());
  return bins;
}

#define TAXEL_BENCH_NEEDS(cond, why) \
  if (!(cond)) {                     \
    state.SkipWithError(why);        \
    return;                          \
  }

}  // namespace taxel::bench
