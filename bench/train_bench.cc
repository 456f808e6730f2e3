// One training step (forward in training mode, BPTT, AMSGrad update) at batch 1 on real
// Ev-Objects training samples, from fresh weights (seed 0), for each shipped architecture; and
// the training-mode forward alone, to see the backward's share. Arg: threads per step. Compare with PyTorch:
// python3 bench/pytorch_training_reference.py --samples 40 (same machine, same run).
#include <benchmark/benchmark.h>

#include <random>

#include "ir/model_import.h"
#include "tests/evtouch_data.h"
#include "tests/test_paths.h"
#include "train/network.h"
#include "train/init.h"
#include "train/linear_input_gradient.h"
#include "train/trainer.h"

namespace taxel::bench {
namespace {

const testing::EvTouchSplit& ObjectsTrainSplit() {
  static const testing::EvTouchSplit split = testing::LoadEvTouchSplit("Ev-Objects", "train");
  return split;
}

std::unique_ptr<train::Trainer> FreshTrainer(const std::string& model_file, unsigned threads, bool fast_paths) {
  ir::ImportOptions options;
  options.architecture_only = true;
  auto model = ir::ImportModelFile(testing::ModelPath(model_file), options);
  if (!model.ok()) return nullptr;
  train::InitializeParameters(*model, 0);
  train::TrainOptions train_options;
  train_options.network.threads = threads;
  if (!fast_paths) train_options.network = train::WithoutFastPaths(train_options.network);
  auto trainer = train::Trainer::Create(*model, train_options);
  return trainer.ok() ? std::move(trainer).value() : nullptr;
}

// The training split and a fresh trainer, or a skip saying what is missing.
std::unique_ptr<train::Trainer> Prepare(benchmark::State& state, const std::string& model_file,
                                        bool fast_paths = true) {
  const testing::EvTouchSplit& split = ObjectsTrainSplit();
  if (split.shape.empty()) {
    state.SkipWithError(split.error.c_str());
    return nullptr;
  }
  auto trainer = FreshTrainer(model_file, static_cast<unsigned>(state.range(0)), fast_paths);
  if (!trainer) state.SkipWithError("model did not load");
  return trainer;
}

void TrainSteps(benchmark::State& state, const std::string& model_file, bool fast_paths) {
  auto trainer = Prepare(state, model_file, fast_paths);
  if (!trainer) return;
  const testing::EvTouchSplit& split = ObjectsTrainSplit();
  const train::LabeledSamples samples{split.data.data(), split.labels.data(), split.labels.size(),
                                      {split.shape[1], split.shape[2], split.shape[3]}};
  const std::vector<uint32_t> order = train::EpochOrder(samples.count, 0, 1, false);
  size_t next = 0, correct = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(trainer->TrainStep(samples, order, next, 1, correct));
    next = (next + 1) % samples.count;
  }
  state.counters["samples_per_second"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                            benchmark::Counter::kIsRate);
  // An epoch of Ev-Objects is 576 of these steps.
  state.counters["epoch_seconds"] = benchmark::Counter(static_cast<double>(state.iterations()) / 576.0,
                                                       benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_TrainStep(benchmark::State& state, const std::string& model_file) { TrainSteps(state, model_file, true); }
// The same steps with the fast paths off (train::WithoutFastPaths: the same bits, the plain
// layer-by-layer computation), as the same-run baseline for the fast paths' gain.
void BM_TrainStepPlain(benchmark::State& state, const std::string& model_file) { TrainSteps(state, model_file, false); }
// Arg: threads per step.
BENCHMARK_CAPTURE(BM_TrainStepPlain, tactile_sgnet, std::string("tactile_sgnet_objects.pbtxt"))
    ->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStepPlain, sgcn_tdbn, std::string("sgcn_objects.pbtxt"))
    ->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStep, tactile_sgnet, std::string("tactile_sgnet_objects.pbtxt"))
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStep, sgcn_tdbn, std::string("sgcn_objects.pbtxt"))
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStep, two_branch, std::string("two_branch_objects.pbtxt"))
    ->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TrainingForward(benchmark::State& state, const std::string& model_file) {
  auto trainer = Prepare(state, model_file);
  if (!trainer) return;
  const testing::EvTouchSplit& split = ObjectsTrainSplit();
  const size_t per_sample = static_cast<size_t>(split.shape[1] * split.shape[2] * split.shape[3]);
  size_t next = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        trainer->network().Forward(split.data.data() + next * per_sample, 1, train::Mode::kTrain).values.data());
    next = (next + 1) % static_cast<size_t>(split.shape[0]);
  }
}
BENCHMARK_CAPTURE(BM_TrainingForward, tactile_sgnet, std::string("tactile_sgnet_objects.pbtxt"))->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_TrainingForward, sgcn_tdbn, std::string("sgcn_objects.pbtxt"))->Arg(1)->Unit(benchmark::kMillisecond);

// The input-gradient kernel alone at fc1's shape (2496 inputs, 128 outputs, 250 steps, the
// needed entries at `density` percent), block by block as the fused LIF backward calls it: what
// the dots cost without the memory traffic around them. Arg: density in percent.
void BM_LinearInputGradientKernel(benchmark::State& state) {
  const uint32_t inputs = 2496, outputs = 128, rows = 250, blocks = (inputs + 31) / 32;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> uniform(-1.f, 1.f);
  std::vector<float> weight(size_t{inputs} * outputs), grad(size_t{rows} * outputs);
  for (float& x : weight) x = uniform(rng);
  for (float& x : grad) x = uniform(rng);
  std::vector<uint32_t> needed(size_t{rows} * blocks);
  std::bernoulli_distribution pick(static_cast<double>(state.range(0)) / 100.0);
  size_t dots = 0;
  for (uint32_t& word : needed) {
    for (uint32_t i = 0; i < 32; ++i) word |= static_cast<uint32_t>(pick(rng)) << i;
    dots += static_cast<size_t>(__builtin_popcount(word));
  }
  const train::LinearInputGradient kernel{weight.data(), grad.data(), inputs, outputs};
  float out[32];
  for (auto _ : state) {
    for (uint32_t block = 0; block < blocks; ++block) {
      for (uint32_t t = rows; t-- > 0;) kernel.Block(t, block, needed[size_t{t} * blocks + block], out);
      benchmark::DoNotOptimize(out);
    }
  }
  state.counters["dots"] = static_cast<double>(dots);
  state.counters["ns_per_dot"] = benchmark::Counter(static_cast<double>(dots) * static_cast<double>(state.iterations()),
                                                    benchmark::Counter::kIsRate | benchmark::Counter::kInvert) ;
}
BENCHMARK(BM_LinearInputGradientKernel)->Arg(40)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace taxel::bench
