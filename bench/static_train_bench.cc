// One training step of the static models (forward, backward, Adam) on seeded random frames of
// the hand's shape (x [384, 6] and 16 joint angles, 5 targets), from fresh weights (seed 0).
// Args: batch size, threads. An epoch of N frames is N / batch of these steps; compare with
// PyTorch in the same run: python3 bench/pytorch_hgcn_training.py --synthetic 10000 ...
#include <benchmark/benchmark.h>

#include <random>

#include "ir/model_import.h"
#include "tests/test_paths.h"
#include "train/init.h"
#include "train/static_trainer.h"

namespace taxel::bench {
namespace {

struct RandomFrames {
  std::vector<float> x, joints, targets;
  size_t count = 0;
  train::LabeledFrames View() const { return {{x.data(), joints.data()}, targets.data(), count}; }
};

RandomFrames MakeFrames(size_t count, uint32_t channels) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> value(-1.f, 1.f);
  RandomFrames f;
  f.count = count;
  f.x.resize(count * 384 * channels);
  f.joints.resize(count * 16);
  for (float& v : f.x) v = value(rng);
  for (float& v : f.joints) v = value(rng);
  for (size_t i = 0; i < count * 5; ++i) f.targets.push_back(static_cast<float>(rng() % 2));
  return f;
}

void BM_StaticTrainStep(benchmark::State& state, const std::string& model_file) {
  ir::ImportOptions import;
  import.architecture_only = true;
  auto model = ir::ImportModelFile(testing::ModelPath(model_file), import);
  if (!model.ok()) {
    state.SkipWithError(model.status().message().c_str());
    return;
  }
  train::InitializeParameters(*model, 0);
  train::StaticTrainOptions options;
  options.batch_size = static_cast<uint32_t>(state.range(0));
  options.threads = static_cast<unsigned>(state.range(1));
  auto trainer = train::StaticTrainer::Create(*model, options);
  if (!trainer.ok()) {
    state.SkipWithError(trainer.status().message().c_str());
    return;
  }
  const uint32_t channels = model->inputs[0].channels;
  const RandomFrames frames = MakeFrames(size_t{options.batch_size} * 8, channels);
  const std::vector<uint32_t> order = train::EpochOrder(frames.count, 0, 1, true);
  train::MultiLabelTally tally(5);
  size_t next = 0;
  for (auto _ : state) {
    (*trainer)->TrainStep(frames.View(), order, next, options.batch_size, tally);
    next = (next + options.batch_size) % frames.count;
  }
  const double frames_done = static_cast<double>(state.iterations()) * options.batch_size;
  state.counters["frames_per_second"] = benchmark::Counter(frames_done, benchmark::Counter::kIsRate);
  // Seconds for an epoch of 10,000 frames at this rate.
  state.counters["epoch10k_seconds"] =
      benchmark::Counter(frames_done / 10000.0, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

BENCHMARK_CAPTURE(BM_StaticTrainStep, hgcn_A_tacpos, "hgcn_A_tacpos.pbtxt")
    ->ArgsProduct({{1, 32}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_StaticTrainStep, gcn_tacpos, "gcn_tacpos.pbtxt")
    ->ArgsProduct({{1, 32}, {1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_StaticTrainStep, fnn_tacpos, "fnn_tacpos.pbtxt")
    ->Args({32, 1})->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace
}  // namespace taxel::bench
