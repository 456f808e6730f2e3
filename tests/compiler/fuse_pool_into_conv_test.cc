// fuse_pool_into_conv: a temporal max-pool feeding a TAGConv is read through by the conv; the
// pooled tensor is never stored and the results do not change.
#include <gtest/gtest.h>

#include "compiler/passes.h"
#include "ir/validate.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

using testing::FindLayer;
using testing::LayerNamed;

ir::Model PoolConvModel(bool binary, uint32_t time_bins = 23, uint32_t window = 5, uint32_t stride = 2,
                        uint32_t seed = 7) {
  testing::SmallNetwork net;
  net.binary = binary;
  net.pool = true;
  net.time_bins = time_bins;
  net.pool_window = window;
  net.pool_stride = stride;
  net.seed = seed;
  return net.Build();
}

uint32_t PooledSteps(uint32_t t, uint32_t window, uint32_t stride) { return (t - window) / stride + 1; }

TEST(FusePoolIntoConvPass, IrBeforeAndAfter) {
  ir::Model model = PoolConvModel(true);
  EXPECT_EQ(LayerNamed(model, "conv1")->inputs[0], "compress");
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FusePoolIntoConv(model, log).ok());
  EXPECT_EQ(FindLayer<ir::TemporalMaxPool>(model), nullptr) << "the pool layer is still there";
  const ir::TagConv* conv = FindLayer<ir::TagConv>(model);
  ASSERT_TRUE(conv && conv->fused_input_pool);
  EXPECT_EQ(conv->fused_input_pool->window, 5u);
  EXPECT_EQ(conv->fused_input_pool->stride, 2u);
  EXPECT_EQ(LayerNamed(model, "conv1")->inputs[0], model.inputs[0].name) << "the conv reads the input";
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  ASSERT_EQ(log.size(), 1u);
  EXPECT_EQ(log[0], "fuse_pool_into_conv: compress (window 5, stride 2) fused into conv1");
}

TEST(FusePoolIntoConvPass, OnlyThePoolRightBeforeTheConvIsFused) {
  // events -> pool_a -> pool_b -> conv: pool_b is fused; pool_a then feeds a conv that already
  // reads through a pool, and stays.
  testing::ModelBuilder b(10, 2, 30, true);
  b.Pool("pool_a", 3, 1).Pool("pool_b", 5, 2).Conv("conv1", 2, 4).Lif("spike1");
  ir::Model model = b.Flatten("flatten").SpikeRate().Build();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FusePoolIntoConv(model, log).ok());
  ASSERT_NE(LayerNamed(model, "pool_a"), nullptr);
  EXPECT_EQ(LayerNamed(model, "pool_b"), nullptr);
  EXPECT_EQ(LayerNamed(model, "conv1")->inputs[0], "pool_a");
  EXPECT_EQ(FindLayer<ir::TagConv>(model)->fused_input_pool->window, 5u);
  EXPECT_TRUE(ir::ValidateModel(model).ok());
}

TEST(FusePoolIntoConvPass, LeavesAPoolThatAnotherLayerAlsoReads) {
  // Fusing would drop the pooled tensor that the second reader needs.
  ir::Model model = PoolConvModel(true);
  const ir::Layer* pool = nullptr;
  for (const ir::Layer& l : model.layers) {
    if (std::holds_alternative<ir::TemporalMaxPool>(l.kind)) pool = &l;
  }
  ASSERT_NE(pool, nullptr);
  model.layers.push_back(ir::Layer{"side", {pool->name}, ir::Lif{0.5f, 1.f, ir::LifReset::kToZero}});
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FusePoolIntoConv(model, log).ok());
  EXPECT_NE(FindLayer<ir::TemporalMaxPool>(model), nullptr) << "the pool was fused although another layer reads it";
  EXPECT_FALSE(FindLayer<ir::TagConv>(model)->fused_input_pool.has_value());
  EXPECT_TRUE(log.empty());
}

TEST(FusePoolIntoConv, PooledTimeSteps) {
  for (auto [t, w, s] : {std::tuple{23u, 5u, 2u}, {24u, 5u, 2u}, {20u, 4u, 4u}, {9u, 9u, 3u}, {10u, 1u, 3u}}) {
    SCOPED_TRACE("T=" + std::to_string(t) + " w=" + std::to_string(w) + " s=" + std::to_string(s));
    const uint32_t expected = PooledSteps(t, w, s);
    for (bool fuse : {false, true}) {
      compiler::CompileOptions options;
      options.fuse_pool_into_conv = fuse;
      const compiler::CompileResult compiled = testing::Compile(PoolConvModel(true, t, w, s), options);
      const auto& steps = compiled.plan.steps;
      const size_t conv = testing::FirstStep<plan::GraphConvOp>(compiled.plan);
      EXPECT_EQ(steps[conv].time_steps_out, expected) << (fuse ? "fused" : "unfused");
      EXPECT_EQ(steps.size(), fuse ? 7u : 8u);
    }
  }
}

// How many times the conv step runs while a stream is fed T bins: once per pooled step.
TEST(FusePoolIntoConv, ConvRunsOncePerPooledStep) {
  for (bool fuse : {false, true}) {
    compiler::CompileOptions options;
    options.fuse_pool_into_conv = fuse;
    const executor::Executor exec = testing::MakeExecutor(PoolConvModel(true, 23, 5, 2), options);
    const size_t conv = testing::FirstStep<plan::GraphConvOp>(exec.plan());
    executor::Stream stream = exec.NewStream();
    std::vector<float> bin(exec.plan().inputs[0].width(), 1.f);
    std::vector<uint32_t> ran_at;
    for (uint32_t t = 0; t < 23; ++t) {
      ASSERT_TRUE(stream.Push(bin.data(), bin.size()).ok());
      if (stream.steps_run_last_push() > conv) ran_at.push_back(t);
    }
    // Windows end at bins 4, 6, ..., 22: 10 pooled steps.
    EXPECT_EQ(ran_at, (std::vector<uint32_t>{4, 6, 8, 10, 12, 14, 16, 18, 20, 22})) << (fuse ? "fused" : "unfused");
  }
}

struct Runs {
  executor::BatchResult fused, unfused;
  plan::Plan fused_plan, unfused_plan;
};

Runs RunBothWays(const ir::Model& model, ir::ConvOrder order, uint32_t batch, uint32_t seed) {
  compiler::CompileOptions fused_options, unfused_options;
  fused_options.force_conv_order = unfused_options.force_conv_order = order;
  unfused_options.fuse_pool_into_conv = false;
  const executor::Executor fused = testing::MakeExecutor(model, fused_options);
  const executor::Executor unfused = testing::MakeExecutor(model, unfused_options);
  const std::vector<float> input = testing::RandomInput(fused.plan().inputs[0], batch, seed);
  return {testing::RunTraced(fused, input, batch), testing::RunTraced(unfused, input, batch), fused.plan(),
          unfused.plan()};
}

// Spike counts of every LIF step and the scores, exactly.
void ExpectIdenticalSpikes(const Runs& r) {
  const std::vector<size_t> a = testing::LifSteps(r.fused_plan), b = testing::LifSteps(r.unfused_plan);
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  for (size_t l = 0; l < a.size(); ++l) {
    EXPECT_GT(testing::TotalSpikes(r.fused.trace[a[l]]), 0u) << "LIF " << l << " never spikes";
    EXPECT_EQ(r.fused.trace[a[l]].spike_counts, r.unfused.trace[b[l]].spike_counts) << "LIF " << l;
  }
  EXPECT_EQ(r.fused.scores, r.unfused.scores);
  EXPECT_EQ(r.fused.predictions, r.unfused.predictions);
}

// Each evaluation order forced on both sides, so that the conv sums in the same order (left to
// itself the cost model may choose differently for the fused conv, whose pooled input it
// expects to be denser).
TEST(FusePoolIntoConv, IdenticalOnBinarySpikes) {
  const ir::Model model = PoolConvModel(true);
  for (auto order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs, ir::ConvOrder::kEventColumns}) {
    SCOPED_TRACE(ir::ConvOrderName(order));
    ExpectIdenticalSpikes(RunBothWays(model, order, 5, 21));
  }
}

TEST(FusePoolIntoConv, WithinToleranceOnRealValues) {
  const ir::Model model = PoolConvModel(false);
  for (auto order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs}) {
    SCOPED_TRACE(ir::ConvOrderName(order));
    const Runs r = RunBothWays(model, order, 5, 22);
    const size_t conv_a = testing::FirstStep<plan::GraphConvOp>(r.fused_plan);
    const size_t conv_b = testing::FirstStep<plan::GraphConvOp>(r.unfused_plan);
    EXPECT_LE(testing::MaxAbsDiff(r.fused.trace[conv_a].first_output, r.unfused.trace[conv_b].first_output), 1e-5);
    const std::vector<size_t> lif_a = testing::LifSteps(r.fused_plan), lif_b = testing::LifSteps(r.unfused_plan);
    ASSERT_EQ(lif_a.size(), lif_b.size());
    EXPECT_GT(testing::TotalSpikes(r.fused.trace[lif_a[0]]), 0u);
    for (size_t l = 0; l < lif_a.size(); ++l) {
      EXPECT_EQ(r.fused.trace[lif_a[l]].spike_counts, r.unfused.trace[lif_b[l]].spike_counts) << "LIF " << l;
    }
    EXPECT_LE(testing::MaxAbsDiff(r.fused.scores, r.unfused.scores), 1e-5);
  }
}

}  // namespace
}  // namespace taxel
