// choose_conv_order: each TAGConv's evaluation order from an operation-count cost model; every
// order computes the same function.
#include <gtest/gtest.h>

#include <cmath>

#include "compiler/passes.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

using testing::FindLayer;

// N = 4 nodes, nnz(P) = 6, K = 2, in = 2, out = 3.
ir::TagConv HandConv() {
  ir::TagConv conv;
  conv.k = 2;
  conv.in_channels = 2;
  conv.out_channels = 3;
  ir::SparseMatrix p;
  p.rows = p.cols = 4;
  p.row_begin = {0, 1, 3, 5, 6};
  p.column = {1, 0, 2, 1, 3, 2};
  p.value.assign(6, 0.5);
  conv.propagation = p;
  // P^2 of the path 0-1-2-3 with weights 0.5, as normalize_graph keeps it for the dense tables.
  ir::SparseMatrix p2;
  p2.rows = p2.cols = 4;
  p2.row_begin = {0, 2, 4, 6, 8};
  p2.column = {0, 2, 1, 3, 0, 2, 1, 3};
  p2.value = {0.25, 0.25, 0.5, 0.25, 0.25, 0.5, 0.25, 0.25};
  conv.propagation_powers = {p2};
  return conv;
}

TEST(EstimateConvCosts, HandComputed) {
  const compiler::ConvCosts c = compiler::EstimateConvCosts(HandConv(), 4, true, {});
  // Binary input, event-driven propagation: density*N*in*(K+1)*N + N*(K+1)*in*out
  //   = 0.08*4*2*3*4 + 4*3*2*3 = 7.68 + 72 (the P^k columns, 192 bytes, stay in L1)
  EXPECT_NEAR(c.hops_on_inputs, 79.68, 1e-9);
  // Real-valued input: K*nnz*in + N*(K+1)*in*out = 2*6*2 + 72
  EXPECT_DOUBLE_EQ(compiler::EstimateConvCosts(HandConv(), 4, false, {}).hops_on_inputs, 96);
  // N*(K+1)*in*out + K*nnz*out = 72 + 2*6*3 = 72 + 36
  EXPECT_DOUBLE_EQ(c.hops_on_outputs, 108);
  // density * N*in*N*out + N*out = 0.08 * 96 + 12
  EXPECT_NEAR(c.event_columns, 19.68, 1e-9);
}

// Without the P^k columns (their powers not kept, or n^2 tables past the budget) a binary input
// is propagated through the sparse P like a real one, and costs what a real one costs.
TEST(EstimateConvCosts, BinaryInputWithoutHopColumnsCostsTheSparsePropagation) {
  ir::TagConv conv = HandConv();
  EXPECT_TRUE(compiler::HopColumnsFit(conv, 4));
  conv.propagation_powers.clear();
  EXPECT_FALSE(compiler::HopColumnsFit(conv, 4));
  EXPECT_DOUBLE_EQ(compiler::EstimateConvCosts(conv, 4, true, {}).hops_on_inputs, 2 * 6 * 2 + 72);
  // (K+1) n^2 doubles: 3 * 8 * n^2 bytes against 256 MiB gives n <= 3344.
  EXPECT_TRUE(compiler::HopColumnsFit(HandConv(), 3344));
  EXPECT_FALSE(compiler::HopColumnsFit(HandConv(), 3345));
}

TEST(EstimateConvCosts, TablesLargerThanL1CountTheirReads) {
  compiler::ConvCostModel model;
  model.l1_bytes = 383;  // the event columns (384 bytes) no longer fit, the P^k columns (192) do
  const compiler::ConvCosts c = compiler::EstimateConvCosts(HandConv(), 4, true, model);
  EXPECT_NEAR(c.event_columns, 2 * 0.08 * 96 + 12, 1e-9);
  EXPECT_NEAR(c.hops_on_inputs, 79.68, 1e-9);
  model.l1_bytes = 191;
  EXPECT_NEAR(compiler::EstimateConvCosts(HandConv(), 4, true, model).hops_on_inputs, 2 * 7.68 + 72, 1e-9);
}

TEST(EstimateConvCosts, WithoutAnOperatorNnzIsN) {
  ir::TagConv conv = HandConv();
  conv.propagation.reset();
  EXPECT_DOUBLE_EQ(compiler::EstimateConvCosts(conv, 4, false, {}).hops_on_inputs, 2 * 4 * 2 + 72);
}

TEST(EstimateConvCosts, EventColumnsOnlyForBinaryInputsUnderTheMemoryCap) {
  EXPECT_LT(compiler::EstimateConvCosts(HandConv(), 4, false, {}).event_columns, 0) << "real-valued input";
  // The columns take N*in*N*out floats = 96 * 4 = 384 bytes.
  compiler::ConvCostModel model;
  model.max_event_column_bytes = 384;
  EXPECT_GE(compiler::EstimateConvCosts(HandConv(), 4, true, model).event_columns, 0);
  model.max_event_column_bytes = 383;
  EXPECT_LT(compiler::EstimateConvCosts(HandConv(), 4, true, model).event_columns, 0);
}

TEST(EstimateConvCosts, DensityAndFusedPooling) {
  compiler::ConvCostModel model;
  model.expected_input_density = 0.5;
  EXPECT_NEAR(compiler::EstimateConvCosts(HandConv(), 4, true, model).event_columns, 0.5 * 96 + 12, 1e-9);
  // Pooled over a window of 5 bins, an input is active when any of its 5 bins is.
  ir::TagConv pooled = HandConv();
  pooled.fused_input_pool = ir::TemporalMaxPool{5, 2};
  const double density = 1 - std::pow(1 - 0.5, 5);
  EXPECT_NEAR(compiler::EstimateConvCosts(pooled, 4, true, model).event_columns, density * 96 + 12, 1e-9);
}

// The small network: N = 10, ring with chords (28 directed edges), K = 3, in = 2, out = 8:
//   hops-on-inputs  = 3*28*2 + 10*4*2*8 = 168 + 640 = 808 (real-valued input)
//                   = density * 10*2*4*10 + 640 = 800 density + 640 (binary: 704 at 0.08)
//   hops-on-outputs = 640 + 3*28*8 = 640 + 672 = 1312
//   event-columns   = density * 10*2*10*8 + 10*8 = 1600 density + 80 (208 at density 0.08)
ir::ConvOrder ChosenOrder(const ir::Model& model, double density, compiler::PassLog* log = nullptr) {
  compiler::CompileOptions options;
  options.cost_model.expected_input_density = density;
  compiler::CompileResult compiled = testing::Compile(model, options);
  if (log) *log = compiled.log;
  return FindLayer<ir::TagConv>(compiled.optimized)->order;
}

ir::Model Network(bool binary, uint32_t channels = 2, uint32_t conv_out = 8, uint32_t seed = 7) {
  testing::SmallNetwork net;
  net.binary = binary;
  net.channels = channels;
  net.conv_out = conv_out;
  net.seed = seed;
  return net.Build();
}

TEST(ChooseConvOrderPass, ChoiceFlipsWithExpectedDensity) {
  const ir::Model model = Network(true);
  EXPECT_EQ(ChosenOrder(model, 0.08), ir::ConvOrder::kEventColumns);
  EXPECT_EQ(ChosenOrder(model, 0.6), ir::ConvOrder::kEventColumns);   // 1040 < 1120
  EXPECT_EQ(ChosenOrder(model, 0.8), ir::ConvOrder::kHopsOnInputs);   // 1360 > 1280
  // Every bin active: propagating the events costs more than propagating 8 output channels.
  EXPECT_EQ(ChosenOrder(model, 1.0), ir::ConvOrder::kHopsOnOutputs);  // 1440 > 1312
}

TEST(ChooseConvOrderPass, RealValuedInputNeverUsesEventColumns) {
  EXPECT_EQ(ChosenOrder(Network(false), 0.0), ir::ConvOrder::kHopsOnInputs);
  // More input than output channels: hops on outputs is cheaper.
  // in = 8, out = 2: inputs 3*28*8 + 10*4*8*2 = 1312, outputs 640 + 3*28*2 = 808.
  EXPECT_EQ(ChosenOrder(Network(false, 8, 2), 0.0), ir::ConvOrder::kHopsOnOutputs);
}

TEST(ChooseConvOrderPass, LogsTheThreeCosts) {
  compiler::PassLog log;
  ChosenOrder(Network(true), 0.08, &log);
  EXPECT_NE(std::find(log.begin(), log.end(),
                      "choose_conv_order: conv1: hops-on-inputs 704, hops-on-outputs 1312, "
                      "event-columns 208 ops/step -> event-columns"),
            log.end())
      << ::testing::PrintToString(log);
  ChosenOrder(Network(false), 0.08, &log);
  EXPECT_NE(std::find(log.begin(), log.end(),
                      "choose_conv_order: conv1: hops-on-inputs 808, hops-on-outputs 1312, "
                      "event-columns n/a ops/step -> hops-on-inputs"),
            log.end())
      << ::testing::PrintToString(log);
}

struct OrderRun {
  ir::ConvOrder order;
  plan::Plan plan;
  executor::BatchResult result;
};

std::vector<OrderRun> RunEachOrder(const ir::Model& model, const std::vector<ir::ConvOrder>& orders,
                                   uint32_t batch, uint32_t seed) {
  std::vector<OrderRun> runs;
  for (ir::ConvOrder order : orders) {
    compiler::CompileOptions options;
    options.force_conv_order = order;
    const executor::Executor exec = testing::MakeExecutor(model, options);
    const std::vector<float> input = testing::RandomInput(exec.plan().inputs[0], batch, seed);
    runs.push_back({order, exec.plan(), testing::RunTraced(exec, input, batch)});
  }
  return runs;
}

void ExpectConvOutputsNear(const OrderRun& a, const OrderRun& b) {
  const size_t conv = testing::FirstStep<plan::GraphConvOp>(a.plan);
  EXPECT_LE(testing::MaxAbsDiff(a.result.trace[conv].first_output, b.result.trace[conv].first_output), 1e-5)
      << ir::ConvOrderName(a.order) << " vs " << ir::ConvOrderName(b.order);
}

TEST(ChooseConvOrder, ForcedOrdersAgreeOnRealValues) {
  const ir::Model model = Network(false);
  const std::vector<OrderRun> runs =
      RunEachOrder(model, {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs}, 4, 31);
  ExpectConvOutputsNear(runs[0], runs[1]);
  EXPECT_LE(testing::MaxAbsDiff(runs[0].result.scores, runs[1].result.scores), 1e-5);
}

// Event columns add one precomputed column per nonzero input, so they are only right for 0/1
// inputs; forcing them on a real-valued conv input must be refused rather than give wrong
// results.
TEST(ChooseConvOrder, ForcingEventColumnsOnRealValuesIsRefused) {
  compiler::CompileOptions options;
  options.force_conv_order = ir::ConvOrder::kEventColumns;
  auto compiled = compiler::CompileModel(Network(false), options);
  ASSERT_FALSE(compiled.ok()) << "event columns on real-valued input compiled";
  EXPECT_NE(compiled.status().message().find("conv1"), std::string::npos) << compiled.status().message();
  EXPECT_NE(compiled.status().message().find("binary"), std::string::npos) << compiled.status().message();
}

TEST(ChooseConvOrder, ForcedOrdersAgreeExactlyInSpikesOnBinaryInput) {
  for (uint32_t seed : {7u, 8u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const std::vector<OrderRun> runs = RunEachOrder(
        Network(true, 2, 8, seed),
        {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs, ir::ConvOrder::kEventColumns}, 5, seed + 40);
    const std::vector<size_t> lifs = testing::LifSteps(runs[0].plan);
    for (size_t r = 1; r < runs.size(); ++r) {
      SCOPED_TRACE(ir::ConvOrderName(runs[r].order));
      ExpectConvOutputsNear(runs[0], runs[r]);
      for (size_t l : lifs) {
        EXPECT_GT(testing::TotalSpikes(runs[0].result.trace[l]), 0u);
        EXPECT_EQ(runs[0].result.trace[l].spike_counts, runs[r].result.trace[l].spike_counts) << "step " << l;
      }
      EXPECT_EQ(runs[0].result.scores, runs[r].result.scores);
    }
  }
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// A large skin: forcing the folded operator (4096^2 taxel pairs x 2 x 3 channels = 384 MiB) is
// refused with the size, instead of allocating it; the cost model's own choice compiles.
TEST(ChooseConvOrderPass, ForcedEventColumnsOverTheTableBudgetIsRefused) {
  testing::ModelBuilder b(4096, 2, 4, /*binary=*/true);
  b.Conv("conv1", 1, 3).Lif("spike1").Flatten("flatten").Linear("fc1", 2).Lif("spike2").SpikeRate();
  const ir::Model model = b.Build();
  compiler::CompileOptions forced;
  forced.force_conv_order = ir::ConvOrder::kEventColumns;
  auto refused = compiler::CompileModel(model, forced);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("event-columns needs a 384 MiB table, over the 256 MiB limit"),
            std::string::npos)
      << refused.status().message();
  auto compiled = compiler::CompileModel(model, {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  const auto& conv = std::get<plan::GraphConvOp>(compiled->plan.steps[0].op);
  EXPECT_NE(conv.strategy, plan::ConvStrategy::kEventColumns);
  // Streaming 4096-float columns per event costs more than propagating 3 output channels.
  EXPECT_EQ(conv.strategy, plan::ConvStrategy::kHopsOnOutputs);
}

}  // namespace
}  // namespace taxel
