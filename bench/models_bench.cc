// Whole models on real EvTouch test samples with the golden weights: TactileSGNet (T=250) and
// SGCN (T'=123) per sample at batch 1, one streaming step, and the whole test split.
#include <benchmark/benchmark.h>

#include "bench/bench_inputs.h"

namespace taxel::bench {
namespace {

using testing::GoldenCase;

compiler::CompileOptions WithOrder(std::optional<ir::ConvOrder> order) {
  compiler::CompileOptions o;
  o.force_conv_order = order;
  return o;
}

void RunSamples(benchmark::State& state, const std::optional<executor::Executor>& exec) {
  const testing::EvTouchSplit& split = ObjectsTestSplit();
  TAXEL_BENCH_NEEDS(exec && !split.shape.empty(), "model, golden case or EvTouch data missing");
  const std::vector<int64_t> shape = {1, split.shape[1], split.shape[2], split.shape[3]};
  const size_t per_sample = static_cast<size_t>(split.shape[1] * split.shape[2] * split.shape[3]);
  const size_t samples = static_cast<size_t>(split.shape[0]);
  size_t s = 0;
  for (auto _ : state) {
    auto result = exec->RunBatch(split.data.data() + (s++ % samples) * per_sample, shape);
    benchmark::DoNotOptimize(result);
  }
  state.SetItemsProcessed(state.iterations());  // items = samples
}

void BM_Sample(benchmark::State& state, const GoldenCase& c, std::optional<ir::ConvOrder> order) {
  RunSamples(state, MakeExecutor(c, WithOrder(order)));
}
BENCHMARK_CAPTURE(BM_Sample, tactile_sgnet_auto, testing::kSgnetObjects, std::nullopt)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Sample, tactile_sgnet_hops_on_inputs, testing::kSgnetObjects, ir::ConvOrder::kHopsOnInputs)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Sample, tactile_sgnet_event_columns, testing::kSgnetObjects, ir::ConvOrder::kEventColumns)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Sample, tactile_sgnet_hops_on_outputs, testing::kSgnetObjects, ir::ConvOrder::kHopsOnOutputs)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Sample, sgcn_auto, testing::kSgcnObjects, std::nullopt)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Sample, sgcn_event_columns, testing::kSgcnObjects, ir::ConvOrder::kEventColumns)->Unit(benchmark::kMicrosecond);

// The shipped trained models, with their own weights and spike rates (the golden weights are
// random, with denser hidden layers).
void BM_TrainedSample(benchmark::State& state, const char* model_file) {
  RunSamples(state, MakeTrainedExecutor(model_file));
}
BENCHMARK_CAPTURE(BM_TrainedSample, tactile_sgnet, "tactile_sgnet_objects.pbtxt")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSample, sgcn, "sgcn_objects.pbtxt")->Unit(benchmark::kMicrosecond);
// Two branches (a pool both convs read, a join): the stream's DAG path.
BENCHMARK_CAPTURE(BM_TrainedSample, two_branch, "two_branch_objects.pbtxt")->Unit(benchmark::kMicrosecond);

// The same trained models with their large weight matrices in bf16 or int8 (fc1: 2496 x 128).
void BM_TrainedSamplePrecision(benchmark::State& state, const char* model_file, const char* precision) {
  RunSamples(state, MakeTrainedExecutor(model_file, precision));
}
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, tactile_sgnet_f32, "tactile_sgnet_objects.pbtxt", "f32")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, tactile_sgnet_bf16, "tactile_sgnet_objects.pbtxt", "bf16")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, tactile_sgnet_int8, "tactile_sgnet_objects.pbtxt", "int8")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, sgcn_f32, "sgcn_objects.pbtxt", "f32")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, sgcn_bf16, "sgcn_objects.pbtxt", "bf16")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_TrainedSamplePrecision, sgcn_int8, "sgcn_objects.pbtxt", "int8")->Unit(benchmark::kMicrosecond);

void BM_StreamStep(benchmark::State& state, const GoldenCase& c) {
  const auto exec = MakeExecutor(c);
  const testing::EvTouchSplit& split = ObjectsTestSplit();
  TAXEL_BENCH_NEEDS(exec && !split.shape.empty(), "golden case or EvTouch data missing");
  const std::vector<float> bins = TimeMajor(split, 0);
  const uint32_t width = exec->plan().inputs[0].width();
  const size_t t_bins = bins.size() / width;
  executor::Stream stream = exec->NewStream();
  size_t t = 0;
  for (auto _ : state) {
    if (t == t_bins) {
      state.PauseTiming();
      stream.Reset();
      t = 0;
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(stream.Push(bins.data() + t++ * width, width));
  }
  state.SetItemsProcessed(state.iterations());  // items = time bins
}
BENCHMARK_CAPTURE(BM_StreamStep, tactile_sgnet, testing::kSgnetObjects);
BENCHMARK_CAPTURE(BM_StreamStep, sgcn, testing::kSgcnObjects);

void BM_TestSplit(benchmark::State& state, const GoldenCase& c) {
  const auto exec = MakeExecutor(c);
  const testing::EvTouchSplit& split = ObjectsTestSplit();
  TAXEL_BENCH_NEEDS(exec && !split.shape.empty(), "golden case or EvTouch data missing");
  executor::BatchOptions options;
  options.threads = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(exec->RunBatch(split.data.data(), split.shape, options));
  state.SetItemsProcessed(state.iterations() * split.shape[0]);
}
BENCHMARK_CAPTURE(BM_TestSplit, tactile_sgnet, testing::kSgnetObjects)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TestSplit, sgcn, testing::kSgcnObjects)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace taxel::bench
