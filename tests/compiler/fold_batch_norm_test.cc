// fold_batch_norm: an inference-time (td)BN right after a TAGConv becomes part of the conv's
// weights and bias, and the BN layer disappears.
#include <gtest/gtest.h>

#include "compiler/passes.h"
#include "ir/validate.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

using testing::FindLayer;
using testing::LayerNamed;

// Real-valued input -> TAGConv -> tdBN -> LIF -> FC -> LIF -> FC -> LIF -> rate.
ir::Model ConvBnModel(uint32_t seed = 7) {
  testing::SmallNetwork net;
  net.binary = false;
  net.batch_norm = true;
  net.seed = seed;
  return net.Build();
}

TEST(FoldBatchNormPass, IrBeforeAndAfter) {
  ir::Model model = ConvBnModel();
  ASSERT_NE(FindLayer<ir::BatchNorm>(model), nullptr);
  EXPECT_EQ(LayerNamed(model, "spike1")->inputs[0], "bn1");
  const size_t layers = model.layers.size();

  compiler::PassLog log;
  ASSERT_TRUE(compiler::FoldBatchNorm(model, log).ok());
  EXPECT_EQ(FindLayer<ir::BatchNorm>(model), nullptr) << "the batch norm layer is still there";
  EXPECT_EQ(model.layers.size(), layers - 1);
  const ir::TagConv* conv = FindLayer<ir::TagConv>(model);
  ASSERT_NE(conv, nullptr);
  EXPECT_TRUE(conv->folded_batch_norm);
  EXPECT_EQ(LayerNamed(model, "spike1")->inputs[0], "conv1") << "the LIF reads the conv directly";
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  ASSERT_EQ(log.size(), 1u);
  EXPECT_EQ(log[0], "fold_batch_norm: bn1 folded into conv1");
}

TEST(FoldBatchNormPass, LeavesABatchNormNotAfterAConv) {
  // BN straight on the input: nothing to fold into.
  testing::ModelBuilder b(10, 2, 8, false);
  ir::Model model = b.BatchNorm("bn0").Conv("conv1", 1, 4).Lif("spike1").Flatten("flatten").SpikeRate().Build();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FoldBatchNorm(model, log).ok());
  EXPECT_NE(FindLayer<ir::BatchNorm>(model), nullptr);
  EXPECT_FALSE(FindLayer<ir::TagConv>(model)->folded_batch_norm);
  EXPECT_TRUE(log.empty());
}

TEST(FoldBatchNormPass, LeavesAConvThatAnotherLayerAlsoReads) {
  // A second reader of conv1 would see the tdBN's scaling if it were folded into the conv.
  ir::Model model = ConvBnModel();
  const ir::TagConv before = *FindLayer<ir::TagConv>(model);
  model.layers.push_back(ir::Layer{"side", {"conv1"}, ir::Lif{0.5f, 1.f, ir::LifReset::kToZero}});
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FoldBatchNorm(model, log).ok());
  EXPECT_NE(FindLayer<ir::BatchNorm>(model), nullptr) << "the tdBN was folded into a conv with two readers";
  EXPECT_FALSE(FindLayer<ir::TagConv>(model)->folded_batch_norm);
  EXPECT_EQ(FindLayer<ir::TagConv>(model)->hop_weights[0].values, before.hop_weights[0].values);
  EXPECT_TRUE(log.empty());
}

// A one-channel K=1 conv, weights w0 = 2, w1 = -1, bias 0.5, then BN gamma 3, beta 0.25,
// mean 1, var 3, eps 1, alpha 1, v_th 0.5:
//   s = alpha * v_th * gamma / sqrt(var + eps) = 0.5 * 3 / 2 = 0.75
//   w0' = 0.75 * 2 = 1.5, w1' = 0.75 * -1 = -0.75, b' = 0.75 * (0.5 - 1) + 0.25 = -0.125
// and without a conv bias b' = 0.75 * (0 - 1) + 0.25 = -0.5.
ir::Model HandWorkedModel(bool conv_bias) {
  testing::ModelBuilder b(3, 1, 4, false);
  b.Graph(testing::Undirected({{0, 1}, {1, 2}})).Conv("conv", 1, 1, conv_bias).BatchNorm("bn");
  ir::Model model = b.Lif("spike").Flatten("flatten").SpikeRate().Build();
  auto& conv = std::get<ir::TagConv>(model.layers[0].kind);
  conv.hop_weights[0].values = {2.f};
  conv.hop_weights[1].values = {-1.f};
  if (conv_bias) conv.bias.values = {0.5f};
  auto& bn = std::get<ir::BatchNorm>(model.layers[1].kind);
  bn.gamma.values = {3.f};
  bn.beta.values = {0.25f};
  bn.running_mean.values = {1.f};
  bn.running_var.values = {3.f};
  bn.eps = 1.f;
  bn.alpha = 1.f;
  bn.v_th = 0.5f;
  return model;
}

TEST(FoldBatchNorm, HandWorkedSingleChannel) {
  ir::Model model = HandWorkedModel(true);
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FoldBatchNorm(model, log).ok());
  const ir::TagConv& conv = *FindLayer<ir::TagConv>(model);
  EXPECT_EQ(conv.hop_weights[0].values, std::vector<float>{1.5f});
  EXPECT_EQ(conv.hop_weights[1].values, std::vector<float>{-0.75f});
  ASSERT_TRUE(conv.bias.present);
  EXPECT_EQ(conv.bias.values, std::vector<float>{-0.125f});
}

TEST(FoldBatchNorm, HandWorkedWithoutConvBias) {
  ir::Model model = HandWorkedModel(false);
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FoldBatchNorm(model, log).ok());
  const ir::TagConv& conv = *FindLayer<ir::TagConv>(model);
  ASSERT_TRUE(conv.bias.present) << "folding creates the bias";
  EXPECT_EQ(conv.bias.shape, std::vector<int64_t>{1});
  EXPECT_EQ(conv.bias.values, std::vector<float>{-0.5f});
  EXPECT_EQ(conv.hop_weights[0].values, std::vector<float>{1.5f});
}

// The current fed into the first LIF (conv output when folded, BN output when not) and every
// later result agree with and without the pass.
TEST(FoldBatchNorm, OutputsWithAndWithoutThePassAgree) {
  for (uint32_t seed : {7u, 8u, 9u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const ir::Model model = ConvBnModel(seed);
    compiler::CompileOptions unfolded_options;
    unfolded_options.fold_batch_norm = false;
    const executor::Executor folded = testing::MakeExecutor(model);
    const executor::Executor unfolded = testing::MakeExecutor(model, unfolded_options);
    ASSERT_EQ(unfolded.plan().steps.size(), folded.plan().steps.size() + 1);

    const uint32_t batch = 4;
    const std::vector<float> input = testing::RandomInput(folded.plan().inputs[0], batch, seed + 100);
    const executor::BatchResult a = testing::RunTraced(folded, input, batch);
    const executor::BatchResult b = testing::RunTraced(unfolded, input, batch);

    const size_t lif_a = testing::LifSteps(folded.plan())[0], lif_b = testing::LifSteps(unfolded.plan())[0];
    ASSERT_TRUE(std::holds_alternative<plan::GraphConvOp>(folded.plan().steps[lif_a - 1].op));
    ASSERT_TRUE(std::holds_alternative<plan::ChannelAffineOp>(unfolded.plan().steps[lif_b - 1].op));
    EXPECT_LE(testing::MaxAbsDiff(a.trace[lif_a - 1].first_output, b.trace[lif_b - 1].first_output), 1e-5)
        << "the LIF's input current at the first step";
    EXPECT_LE(testing::MaxAbsDiff(a.trace[lif_a].first_membrane, b.trace[lif_b].first_membrane), 1e-5);
    EXPECT_GT(testing::TotalSpikes(a.trace[lif_a]), 0u) << "a comparison without spikes proves little";
    EXPECT_EQ(a.trace[lif_a].spike_counts, b.trace[lif_b].spike_counts);
    EXPECT_LE(testing::MaxAbsDiff(a.scores, b.scores), 1e-5);
  }
}

}  // namespace
}  // namespace taxel
