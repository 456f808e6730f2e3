// Real EvTouch data through the whole path with the golden (random) weights: every test
// sample runs, and batch, streaming, 1 thread and 2 threads agree exactly. The accuracy of
// random weights means nothing and is not asserted.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <sstream>

#include "compiler/pipeline.h"
#include "ir/model_import.h"
#include "tests/evtouch_data.h"
#include "tests/golden_case.h"

namespace taxel {
namespace {

// The golden model file with its input length set to the data set's T (the weights do not
// depend on T, so the 36-class golden weights also run over Ev-Containers).
executor::Executor CompileFor(const testing::GoldenCase& c, int64_t time_bins) {
  const std::string path = testing::ModelPath(c.model_file);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  const std::string edited = std::regex_replace(text.str(), std::regex("time_bins: 250"),
                                                "time_bins: " + std::to_string(time_bins));
  auto model = ir::ImportModelText(edited, path, {testing::GoldenDir(c.name) + "/weights.safetensors"});
  EXPECT_TRUE(model.ok()) << model.status().message();
  auto compiled = compiler::CompileModel(std::move(model).value(), {});
  EXPECT_TRUE(compiled.ok()) << compiled.status().message();
  auto exec = executor::Executor::Create(std::move(compiled->plan));
  EXPECT_TRUE(exec.ok()) << exec.status().message();
  return std::move(exec).value();
}

class RealData : public ::testing::TestWithParam<std::tuple<std::string, testing::GoldenCase>> {};

TEST_P(RealData, BatchStreamingAndThreadsAgreeOnEverySample) {
  const auto& [dataset, c] = GetParam();
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(c.name) + "/weights.safetensors");
  const testing::EvTouchSplit samples = testing::LoadEvTouchSplit(dataset, "test");
  if (samples.shape.empty()) GTEST_SKIP() << samples.error;
  ASSERT_GT(samples.shape[0], 0);
  const executor::Executor exec = CompileFor(c, samples.shape[3]);

  executor::BatchOptions one, two;
  two.threads = 2;
  auto a = exec.RunBatch(samples.data.data(), samples.shape, one);
  auto b = exec.RunBatch(samples.data.data(), samples.shape, two);
  ASSERT_TRUE(a.ok()) << a.status().message();
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_EQ(a->batch, static_cast<uint32_t>(samples.shape[0]));
  EXPECT_EQ(a->scores, b->scores);
  EXPECT_EQ(a->predictions, b->predictions);

  executor::Stream stream = exec.NewStream();
  const uint32_t width = exec.plan().inputs[0].width(), t_bins = exec.plan().inputs[0].time_bins;
  std::vector<float> bin(width);
  size_t mismatches = 0;
  for (int64_t s = 0; s < samples.shape[0]; ++s) {
    stream.Reset();
    const float* x = samples.data.data() + s * width * t_bins;
    for (uint32_t t = 0; t < t_bins; ++t) {
      for (uint32_t i = 0; i < width; ++i) bin[i] = x[size_t{i} * t_bins + t];
      ASSERT_TRUE(stream.Push(bin.data(), bin.size()).ok());
    }
    const std::vector<float> want(a->scores.begin() + s * a->num_outputs, a->scores.begin() + (s + 1) * a->num_outputs);
    mismatches += stream.scores() != want || stream.predicted_class() != a->predictions[s];
  }
  EXPECT_EQ(mismatches, 0u) << "samples whose streaming result differs from batch";
  // Random weights still spike: a plan that silently produced nothing would pass the above.
  float total = 0;
  for (float v : a->scores) total += v;
  EXPECT_GT(total, 0.f);
}

INSTANTIATE_TEST_SUITE_P(
    EvTouch, RealData,
    ::testing::Combine(::testing::Values("Ev-Objects", "Ev-Containers"),
                       ::testing::Values(testing::kSgnetObjects, testing::kSgcnObjects)),
    [](const auto& info) {
      std::string name = std::get<0>(info.param) + "_" + std::get<1>(info.param).model_file;
      return std::regex_replace(name.substr(0, name.find('.')), std::regex("[^A-Za-z0-9]"), "_");
    });

// The shipped models with the weights `taxel train` wrote: compiled as they are, over the test
// split, the executor reaches the test accuracy the trainer recorded in the model's description
// (within one sample: the compiler folds tdBN, which may move a membrane across the threshold).
struct ShippedModel {
  const char* file;
  const char* dataset;
};
void PrintTo(const ShippedModel& m, std::ostream* os) { *os << m.file; }

class ShippedTrainedModels : public ::testing::TestWithParam<ShippedModel> {};

TEST_P(ShippedTrainedModels, ReachTheAccuracyTheirTrainingRecorded) {
  const ShippedModel& m = GetParam();
  const testing::EvTouchSplit samples = testing::LoadEvTouchSplit(m.dataset, "test");
  if (samples.shape.empty()) GTEST_SKIP() << samples.error;
  auto compiled = compiler::CompileModelFile(testing::ModelPath(m.file), {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  std::smatch recorded;
  ASSERT_TRUE(std::regex_search(compiled->optimized.description, recorded, std::regex("test accuracy ([0-9.]+)%")))
      << "description: " << compiled->optimized.description;
  const double want = std::stod(recorded[1].str()) / 100;
  auto exec = executor::Executor::Create(std::move(compiled->plan));
  ASSERT_TRUE(exec.ok()) << exec.status().message();
  executor::BatchOptions options;
  options.threads = 2;
  auto result = exec->RunBatch(samples.data.data(), samples.shape, options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  size_t correct = 0;
  for (size_t i = 0; i < samples.labels.size(); ++i) correct += static_cast<int32_t>(result->predictions[i]) == samples.labels[i];
  const double accuracy = static_cast<double>(correct) / static_cast<double>(samples.labels.size());
  EXPECT_NEAR(accuracy, want, 1.0 / static_cast<double>(samples.labels.size()) + 1e-9) << m.file;
}

INSTANTIATE_TEST_SUITE_P(
    Models, ShippedTrainedModels,
    ::testing::Values(ShippedModel{"tactile_sgnet_objects.pbtxt", "Ev-Objects"},
                      ShippedModel{"tactile_sgnet_containers.pbtxt", "Ev-Containers"},
                      ShippedModel{"sgcn_objects.pbtxt", "Ev-Objects"},
                      ShippedModel{"sgcn_containers.pbtxt", "Ev-Containers"},
                      ShippedModel{"sgcn_nobn_objects.pbtxt", "Ev-Objects"},
                      ShippedModel{"sgcn_nobn_containers.pbtxt", "Ev-Containers"},
                      ShippedModel{"sgcn_subtract_objects.pbtxt", "Ev-Objects"},
                      ShippedModel{"sgcn_plif_containers.pbtxt", "Ev-Containers"},
                      ShippedModel{"two_branch_objects.pbtxt", "Ev-Objects"},
                      ShippedModel{"two_branch_containers.pbtxt", "Ev-Containers"}),
    [](const auto& info) { return std::regex_replace(std::string(info.param.file), std::regex("\\.pbtxt$"), ""); });

}  // namespace
}  // namespace taxel
