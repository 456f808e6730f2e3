// The streaming API (one time bin at a time) and RunBatch's input checks and threading.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

#include "tests/test_models.h"

namespace taxel {
namespace {

using executor::Executor;
using executor::Stream;

// The SGCN-like test network on binary input: pooling (fused into the conv unless `fuse` is
// off), tdBN, three LIF layers. T = 23 is not a whole number of pooling strides.
Executor Network(bool fuse = true, bool binary = true) {
  testing::SmallNetwork net;
  net.pool = true;
  net.batch_norm = true;
  net.time_bins = 23;
  net.binary = binary;
  compiler::CompileOptions options;
  options.fuse_pool_into_conv = fuse;
  return testing::MakeExecutor(net.Build(), options);
}

// Time bin t of sample b of a [batch, taxels, channels, T] input.
std::vector<float> Bin(const plan::InputSpec& in, const std::vector<float>& input, size_t b, uint32_t t) {
  std::vector<float> bin(in.width());
  for (uint32_t i = 0; i < in.width(); ++i) bin[i] = input[(b * in.width() + i) * in.time_bins + t];
  return bin;
}

void Feed(Stream& stream, const plan::InputSpec& in, const std::vector<float>& input, size_t b,
          uint32_t from = 0, uint32_t to = UINT32_MAX) {
  for (uint32_t t = from; t < std::min(to, in.time_bins); ++t) {
    const std::vector<float> bin = Bin(in, input, b, t);
    const Status status = stream.Push(bin.data(), bin.size());
    ASSERT_TRUE(status.ok()) << status.message();
  }
}

// Every step's output and membrane, then the scores: two streams in the same state.
void ExpectSameState(Stream& a, Stream& b, size_t steps) {
  for (size_t s = 0; s < steps; ++s) {
    EXPECT_EQ(a.step_output(s), b.step_output(s)) << "step " << s;
    EXPECT_EQ(a.step_membrane(s), b.step_membrane(s)) << "step " << s;
  }
  EXPECT_EQ(a.bins_seen(), b.bins_seen());
  EXPECT_EQ(a.scores(), b.scores());
  EXPECT_EQ(a.predicted_class(), b.predicted_class());
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// ---------------------------------------------------------------------------------------------
// Push refuses bad bins without changing the stream.

TEST(StreamPush, WrongSizeIsRefusedWithoutChangingState) {
  const Executor exec = Network();
  const plan::InputSpec& in = exec.plan().inputs[0];
  const std::vector<float> input = testing::RandomInput(in, 1, 3);
  Stream stream = exec.NewStream(), clean = exec.NewStream();
  Feed(stream, in, input, 0, 0, 9);
  Feed(clean, in, input, 0, 0, 9);

  const std::vector<float> bin = Bin(in, input, 0, 9);
  const Status status = stream.Push(bin.data(), bin.size() - 1);
  ASSERT_FALSE(status.ok());
  EXPECT_TRUE(Contains(status.message(), "expected one time bin of 10 taxels x 2 channels = 20 values, found 19"))
      << status.message();
  EXPECT_EQ(stream.bins_seen(), 9u);
  EXPECT_FALSE(stream.Push(bin.data(), 0).ok());

  Feed(stream, in, input, 0, 9);
  Feed(clean, in, input, 0, 9);
  ExpectSameState(stream, clean, exec.plan().steps.size());
}

TEST(StreamPush, NonBinaryValueOnABinaryModelIsRefusedWithoutChangingState) {
  const Executor exec = Network();
  const plan::InputSpec& in = exec.plan().inputs[0];
  const std::vector<float> input = testing::RandomInput(in, 1, 4);
  Stream stream = exec.NewStream(), clean = exec.NewStream();
  Feed(stream, in, input, 0, 0, 2);
  Feed(clean, in, input, 0, 0, 2);

  std::vector<float> bad = Bin(in, input, 0, 2);
  bad[7] = 0.5f;  // taxel 3, channel 1
  const Status status = stream.Push(bad.data(), bad.size());
  ASSERT_FALSE(status.ok());
  EXPECT_TRUE(Contains(status.message(), "binary spikes, found 0.5")) << status.message();
  EXPECT_TRUE(Contains(status.message(), "taxel 3, channel 1 of bin 2")) << status.message();
  EXPECT_EQ(stream.bins_seen(), 2u);

  Feed(stream, in, input, 0, 2);
  Feed(clean, in, input, 0, 2);
  ExpectSameState(stream, clean, exec.plan().steps.size());
}

TEST(StreamPush, RealValuedModelTakesAnyValue) {
  const Executor exec = Network(true, false);
  Stream stream = exec.NewStream();
  const std::vector<float> bin(exec.plan().inputs[0].width(), 0.37f);
  EXPECT_TRUE(stream.Push(bin.data(), bin.size()).ok());
}

// ---------------------------------------------------------------------------------------------
// Reset and agreement with RunBatch.

TEST(Stream, ResetGivesTheSameResultsAsAFreshStream) {
  for (bool fuse : {true, false}) {  // fused pooling, and a separate pooling step
    SCOPED_TRACE(fuse ? "fused pool" : "pool step");
    const Executor exec = Network(fuse);
    const plan::InputSpec& in = exec.plan().inputs[0];
    const std::vector<float> input = testing::RandomInput(in, 2, 5);
    Stream used = exec.NewStream();
    Feed(used, in, input, 0, 0, 17);  // stop mid-window
    used.Reset();
    EXPECT_EQ(used.bins_seen(), 0u);
    EXPECT_EQ(used.scores(), std::vector<float>(exec.plan().num_outputs(), 0.f));

    Stream fresh = exec.NewStream();
    for (uint32_t t = 0; t < in.time_bins; ++t) {
      Feed(used, in, input, 1, t, t + 1);
      Feed(fresh, in, input, 1, t, t + 1);
      ASSERT_EQ(used.steps_run_last_push(), fresh.steps_run_last_push()) << "bin " << t;
    }
    ExpectSameState(used, fresh, exec.plan().steps.size());
  }
}

TEST(Stream, SameScoresAsRunBatch) {
  const Executor exec = Network();
  const plan::InputSpec& in = exec.plan().inputs[0];
  const uint32_t batch = 3;
  const std::vector<float> input = testing::RandomInput(in, batch, 6);
  const executor::BatchResult result = testing::RunTraced(exec, input, batch);
  Stream stream = exec.NewStream();
  for (uint32_t b = 0; b < batch; ++b) {
    stream.Reset();
    Feed(stream, in, input, b);
    const std::vector<float> want(result.scores.begin() + b * result.num_outputs,
                                  result.scores.begin() + (b + 1) * result.num_outputs);
    EXPECT_EQ(stream.scores(), want) << "sample " << b;
    EXPECT_EQ(stream.predicted_class(), result.predictions[b]) << "sample " << b;
  }
  EXPECT_GT(*std::max_element(result.scores.begin(), result.scores.end()), 0.f) << "no output spikes at all";
}

// ---------------------------------------------------------------------------------------------
// RunBatch.

TEST(RunBatch, ThreadCountDoesNotChangeResults) {
  const Executor exec = Network();
  const uint32_t batch = 7;
  const std::vector<float> input = testing::RandomInput(exec.plan().inputs[0], batch, 8);
  const executor::BatchResult one = testing::RunTraced(exec, input, batch, 1);
  for (int threads : {2, 3, 8}) {
    const executor::BatchResult many = testing::RunTraced(exec, input, batch, threads);
    EXPECT_EQ(one.scores, many.scores) << threads << " threads";
    EXPECT_EQ(one.predictions, many.predictions) << threads << " threads";
    for (size_t s = 0; s < one.trace.size(); ++s) {
      EXPECT_EQ(one.trace[s].spike_counts, many.trace[s].spike_counts) << "step " << s << ", " << threads << " threads";
      EXPECT_EQ(one.trace[s].first_output, many.trace[s].first_output) << "step " << s << ", " << threads << " threads";
    }
  }
}

TEST(RunBatch, RejectsAWrongShape) {
  const Executor exec = Network();
  const std::vector<float> input = testing::RandomInput(exec.plan().inputs[0], 2, 9);
  for (const std::vector<int64_t>& shape : std::vector<std::vector<int64_t>>{
           {2, 10, 2, 22}, {2, 9, 2, 23}, {2, 10, 1, 23}, {0, 10, 2, 22}, {10, 2}, {1, 2, 10, 2, 23}}) {
    auto result = exec.RunBatch(input.data(), shape);
    ASSERT_FALSE(result.ok()) << ::testing::PrintToString(shape);
    EXPECT_TRUE(Contains(result.status().message(),
                         "expected shape [batch, 10, 2, 23] (batch, taxels, channels, time bins), found"))
        << result.status().message();
  }
  EXPECT_TRUE(Contains(exec.RunBatch(input.data(), {2, 10, 2, 22}).status().message(), "found [2, 10, 2, 22]"));
  // An empty batch of the right sample shape says so.
  EXPECT_EQ(exec.RunBatch(input.data(), {0, 10, 2, 23}).status().message(),
            "input: expected at least one sample, found shape [0, 10, 2, 23]");
  // One sample may be given without the batch axis.
  auto single = exec.RunBatch(input.data(), {10, 2, 23});
  ASSERT_TRUE(single.ok()) << single.status().message();
  EXPECT_EQ(single->batch, 1u);
}

TEST(RunBatch, RejectsNonBinaryValues) {
  const Executor exec = Network();
  const plan::InputSpec& in = exec.plan().inputs[0];
  std::vector<float> input = testing::RandomInput(in, 2, 10);
  input[((1 * 10 + 3) * 2 + 1) * 23 + 4] = 0.5f;  // sample 1, taxel 3, channel 1, time bin 4
  auto result = exec.RunBatch(input.data(), testing::BatchShape(in, 2));
  ASSERT_FALSE(result.ok());
  EXPECT_TRUE(Contains(result.status().message(), "binary spikes, found 0.5")) << result.status().message();
  EXPECT_TRUE(Contains(result.status().message(), "sample 1, taxel 3")) << result.status().message();
  EXPECT_TRUE(Contains(result.status().message(), "time bin 4")) << result.status().message();
}

TEST(RunBatch, RejectsAnAbsurdThreadCount) {
  const Executor exec = Network();
  const std::vector<float> input = testing::RandomInput(exec.plan().inputs[0], 1, 11);
  executor::BatchOptions options;
  options.threads = 0;
  auto result = exec.RunBatch(input.data(), testing::BatchShape(exec.plan().inputs[0], 1), options);
  ASSERT_FALSE(result.ok());
  EXPECT_TRUE(Contains(result.status().message(), "threads: expected 1..256, found 0")) << result.status().message();
}

// ---------------------------------------------------------------------------------------------
// predicted_class on ties.

// Input -> flatten -> FC with zero weights and the given biases -> LIF (decay 0.2, threshold
// 0.5) -> rate, over T = 4 steps: each output neuron sees a constant current, its bias.
Executor ConstantCurrents(const std::vector<float>& bias) {
  testing::ModelBuilder b(2, 1, 4, true);
  ir::Model model = b.Flatten("flatten").Linear("fc", static_cast<uint32_t>(bias.size())).Lif("spike").SpikeRate().Build();
  auto& fc = std::get<ir::Linear>(model.layers[1].kind);
  std::fill(fc.weight.values.begin(), fc.weight.values.end(), 0.f);
  fc.bias.values = bias;
  return testing::MakeExecutor(model);
}

TEST(PredictedClass, LowestIndexOnTies) {
  // I = 0.3: v -> 0.3, 0.36, 0.372, 0.3744: never spikes, rate 0.
  // I = 0.7: above threshold every step: rate 1 (twice: a tie between 1 and 2).
  // I = 0.45: v = 0.45, 0.54 (spike), 0.45, 0.54 (spike): rate 0.5.
  const Executor exec = ConstantCurrents({0.3f, 0.7f, 0.7f, 0.45f});
  const std::vector<float> input(2 * 1 * 4, 0.f);
  auto result = exec.RunBatch(input.data(), {1, 2, 1, 4});
  ASSERT_TRUE(result.ok()) << result.status().message();
  EXPECT_EQ(result->scores, (std::vector<float>{0.f, 1.f, 1.f, 0.5f}));
  EXPECT_EQ(result->predictions, std::vector<uint32_t>{1});

  Stream stream = exec.NewStream();
  const float bin[2] = {0.f, 0.f};
  for (int t = 0; t < 4; ++t) ASSERT_TRUE(stream.Push(bin, 2).ok());
  EXPECT_EQ(stream.predicted_class(), 1u);
}

TEST(PredictedClass, AllZeroScoresPickClassZero) {
  const Executor exec = ConstantCurrents({0.1f, 0.1f, 0.1f});
  Stream stream = exec.NewStream();
  EXPECT_EQ(stream.predicted_class(), 0u) << "before any bin";
  const float bin[2] = {1.f, 0.f};
  for (int t = 0; t < 4; ++t) ASSERT_TRUE(stream.Push(bin, 2).ok());
  EXPECT_EQ(stream.scores(), (std::vector<float>{0.f, 0.f, 0.f}));
  EXPECT_EQ(stream.predicted_class(), 0u);
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// A population readout: 3 classes of 2 output neurons each; a class scores the mean rate of its
// group, computed here from the traced spike counts (an independent path to the same number).
TEST(VotingReadout, ClassScoreIsTheMeanRateOfItsGroup) {
  testing::ModelBuilder b(10, 2, 20, /*binary=*/true, /*seed=*/11);
  b.Conv("conv1", 2, 8).Lif("spike1").Flatten("flatten").Linear("fc1", 6).Lif("spike2");
  b.SpikeRate("rate").Voting("vote", 3, 2);
  const executor::Executor exec = testing::MakeExecutor(b.Build());
  std::mt19937 rng(5);
  const std::vector<float> input = testing::RandomBinary(4 * 10 * 2 * 20, rng, 0.3);
  executor::BatchOptions options;
  options.trace = true;
  auto result = exec.RunBatch(input.data(), {4, 10, 2, 20}, options);
  ASSERT_TRUE(result.ok()) << result.status().message();
  ASSERT_EQ(result->num_outputs, 3u);
  size_t lif = 0;
  for (size_t i = 0; i < exec.plan().steps.size(); ++i) {
    if (std::holds_alternative<plan::LifOp>(exec.plan().steps[i].op)) lif = i;  // the last LIF
  }
  const executor::StepTrace& spikes = result->trace[lif];
  float total = 0;
  for (uint32_t s = 0; s < 4; ++s) {
    for (uint32_t c = 0; c < 3; ++c) {
      const float r0 = spikes.spike_counts[s * 6 + 2 * c] / 20.f, r1 = spikes.spike_counts[s * 6 + 2 * c + 1] / 20.f;
      EXPECT_FLOAT_EQ(result->scores[s * 3 + c], (r0 + r1) / 2) << "sample " << s << " class " << c;
      total += result->scores[s * 3 + c];
    }
  }
  EXPECT_GT(total, 0.f) << "the network never spikes: the test would prove nothing";
}

}  // namespace
}  // namespace taxel
