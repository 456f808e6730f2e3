// One training step (forward in training mode, BPTT, AMSGrad update) at batch 1 on real
// Ev-Objects training samples, from fresh weights (seed 0), for each shipped architecture; and
// the training-mode forward alone, to see the backward's share. Arg: threads per step. Compare with PyTorch:
// python3 bench/pytorch_training_reference.py --samples 40 (same machine, same run).
#include <benchmark/benchmark.h>

#include "ir/model_import.h"
#include "tests/evtouch_data.h"
#include "tests/test_paths.h"
#include "train/init.h"
#include "train/trainer.h"

namespace taxel::bench {
namespace {

const testing::EvTouchSplit& ObjectsTrainSplit() {
  static const testing::EvTouchSplit split = testing::LoadEvTouchSplit("Ev-Objects", "train");
  return split;
}

std::unique_ptr<train::Trainer> FreshTrainer(const std::string& model_file, unsigned threads) {
  ir::ImportOptions options;
  options.architecture_only = true;
  auto model = ir::ImportModelFile(testing::ModelPath(model_file), options);
  if (!model.ok()) return nullptr;
  train::InitializeParameters(*model, 0);
  train::TrainOptions train_options;
  train_options.network.threads = threads;
  auto trainer = train::Trainer::Create(*model, train_options);
  return trainer.ok() ? std::move(trainer).value() : nullptr;
}

// The training split and a fresh trainer, or a skip saying what is missing.
std::unique_ptr<train::Trainer> Prepare(benchmark::State& state, const std::string& model_file) {
  const testing::EvTouchSplit& split = ObjectsTrainSplit();
  if (split.shape.empty()) {
    state.SkipWithError(split.error.c_str());
    return nullptr;
  }
  auto trainer = FreshTrainer(model_file, static_cast<unsigned>(state.range(0)));
  if (!trainer) state.SkipWithError("model did not load");
  return trainer;
}

void BM_TrainStep(benchmark::State& state, const std::string& model_file) {
  auto trainer = Prepare(state, model_file);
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
// Arg: threads per step.
BENCHMARK_CAPTURE(BM_TrainStep, tactile_sgnet, std::string("tactile_sgnet_objects.pbtxt"))
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStep, sgcn_tdbn, std::string("sgcn_objects.pbtxt"))
    ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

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

}  // namespace
}  // namespace taxel::bench
