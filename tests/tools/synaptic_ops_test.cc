// CountSynapticOps and ConvReach against counts worked by hand on a 4-taxel path.
#include "tools/synaptic_ops.h"

#include <gtest/gtest.h>

#include "tests/test_models.h"

namespace taxel {
namespace {

using testing::Must;

// The path 0 - 1 - 2 - 3. Within K = 2 hops (P^0 = I, P^1, P^2): taxel 0 reaches {0, 1, 2},
// taxel 1 reaches {0, 1, 2, 3}, taxel 2 {0, 1, 2, 3}, taxel 3 {1, 2, 3}.
const std::vector<uint32_t> kPathReachK2 = {3, 4, 4, 3};
const std::vector<std::vector<bool>> kPathAdjacency = {
    {false, true, false, false}, {true, false, true, false}, {false, true, false, true}, {false, false, true, false}};

// A conv op on the path with only P stored (rows = targets), as the compiler stores it when
// the dense tables would be too large.
plan::GraphConvOp PathConv(uint32_t in_channels, uint32_t out_channels) {
  plan::GraphConvOp conv;
  conv.nodes = 4;
  conv.in_channels = in_channels;
  conv.out_channels = out_channels;
  conv.hops = 2;
  return conv;
}

TEST(ConvReach, TaxelsWithinKHopsThroughTheSparseOperator) {
  plan::GraphConvOp conv = PathConv(1, 3);
  plan::CsrMatrix& p = conv.propagation;
  p.rows = p.cols = 4;
  p.row_begin = {0};
  for (uint32_t i = 0; i < 4; ++i) {
    for (uint32_t j = 0; j < 4; ++j) {
      if (kPathAdjacency[i][j]) {
        p.column.push_back(j);
        p.value.push_back(0.5f);
      }
    }
    p.row_begin.push_back(static_cast<uint32_t>(p.column.size()));
  }
  EXPECT_EQ(tools::ConvReach(conv), kPathReachK2);
  conv.hops = 1;  // 0: {0, 1}; 1: {0, 1, 2}; 2: {1, 2, 3}; 3: {2, 3}
  EXPECT_EQ(tools::ConvReach(conv), (std::vector<uint32_t>{2, 3, 3, 2}));
}

// P^k's structure by boolean products of the adjacency (the path's P has no cancellations).
std::vector<std::vector<bool>> PathPower(int k) {
  std::vector<std::vector<bool>> power(4, std::vector<bool>(4, false));
  for (int i = 0; i < 4; ++i) power[i][i] = true;
  for (int step = 0; step < k; ++step) {
    std::vector<std::vector<bool>> next(4, std::vector<bool>(4, false));
    for (int i = 0; i < 4; ++i)
      for (int m = 0; m < 4; ++m)
        for (int j = 0; j < 4; ++j) next[i][j] = next[i][j] || (kPathAdjacency[i][m] && power[m][j]);
    power = next;
  }
  return power;
}

TEST(ConvReach, SameFromDenseHopColumnsAndFromEventColumns) {
  plan::GraphConvOp hops = PathConv(1, 3);
  const uint32_t stride = hops.padded_nodes();
  hops.hop_columns.assign(3 * 4 * stride, 0.f);
  for (int k = 0; k <= 2; ++k) {
    const auto power = PathPower(k);
    for (uint32_t j = 0; j < 4; ++j)
      for (uint32_t i = 0; i < 4; ++i) hops.hop_columns[(k * 4 + j) * stride + i] = power[i][j] ? 0.25f : 0.f;
  }
  EXPECT_EQ(tools::ConvReach(hops), kPathReachK2);

  // Two input channels; output taxel i is touched by input (j, q) when it is within 2 hops of
  // j: only one of the two channels and one of the three outputs carries the value.
  plan::GraphConvOp folded = PathConv(2, 3);
  folded.event_columns.assign(4 * 2 * 4 * 3, 0.f);
  const auto p1 = PathPower(1), p2 = PathPower(2);
  for (uint32_t j = 0; j < 4; ++j)
    for (uint32_t i = 0; i < 4; ++i)
      if (i == j || p1[i][j] || p2[i][j]) folded.event_columns[((j * 2 + j % 2) * 4 + i) * 3 + (i % 3)] = 1.f;
  EXPECT_EQ(tools::ConvReach(folded), kPathReachK2);
}

// The path model: events [1 taxel channel] -> TAGConv K=2, 1 -> 3 channels, hop weights all 1 ->
// LIF -> flatten (12) -> linear 12 -> 2 -> LIF -> spike rate, 5 time bins.
ir::Model PathModel(float conv_bias, float threshold) {
  testing::ModelBuilder b(4, 1, 5, true);
  b.Graph(testing::Undirected({{0, 1}, {1, 2}, {2, 3}}))
      .Conv("conv", 2, 3)
      .Lif("spike1", ir::LifReset::kToZero, 0.5f, threshold)
      .Flatten("flat")
      .Linear("fc", 2)
      .Lif("spike2")
      .SpikeRate();
  ir::Model model = b.Build();
  auto& conv = std::get<ir::TagConv>(model.layers[0].kind);
  for (ir::Tensor& w : conv.hop_weights) w = testing::MakeTensor({3, 1}, {1.f, 1.f, 1.f});
  conv.bias = testing::MakeTensor({3}, {conv_bias, conv_bias, conv_bias});
  return model;
}

// Two samples [2, 4 taxels, 1 channel, 5 bins]. Sample 0: taxel 0 fires at t = 0 and 3,
// taxel 2 at t = 1, taxel 3 at t = 4. Sample 1: no event.
std::vector<float> TwoSamples() {
  std::vector<float> x(2 * 4 * 5, 0.f);
  auto at = [&](int sample, int taxel, int t) -> float& { return x[(sample * 4 + taxel) * 5 + t]; };
  at(0, 0, 0) = at(0, 0, 3) = at(0, 2, 1) = at(0, 3, 4) = 1.f;
  return x;
}

TEST(CountSynapticOps, HandCountOnAPath) {
  const std::vector<int64_t> shape = {2, 4, 1, 5};
  const std::vector<float> samples = TwoSamples();
  // Conv, per event: reach x 3 output channels. Sample 0: taxel 0 twice (2 x 3 x 3 = 18),
  // taxel 2 once (4 x 3 = 12), taxel 3 once (3 x 3 = 9): 39. Sample 1: 0. Mean: 19.5.
  // Dense: 5 steps x 1 channel x (3 + 4 + 4 + 3) taxels reached x 3 = 210 for the conv, plus
  // 5 steps x 12 x 2 = 120 for the linear layer: 330.
  {
    // A threshold no current reaches (|P^k| <= 1, three hops of weight 1, no bias): no spike, so
    // the linear layer adds nothing.
    const executor::Executor exec = testing::MakeExecutor(PathModel(0.f, 1e6f));
    const tools::SynapticOps ops = Must(tools::CountSynapticOps(exec, samples.data(), shape));
    EXPECT_DOUBLE_EQ(ops.event_driven, 19.5);
    EXPECT_DOUBLE_EQ(ops.dense, 330);
    ASSERT_EQ(ops.spike_rates.size(), 2u);
    EXPECT_EQ(ops.spike_rates[0].second, 0.0);
  }
  {
    // Bias 1 and non-negative weights: a current >= 1 > threshold 0.5 at every step, so each of
    // the 4 x 3 neurons spikes at each of the 5 steps: 60 spikes per sample, each adding 2
    // weights in the linear layer (120). 19.5 + 120 = 139.5.
    const executor::Executor exec = testing::MakeExecutor(PathModel(1.f, 0.5f));
    const tools::SynapticOps ops = Must(tools::CountSynapticOps(exec, samples.data(), shape));
    EXPECT_DOUBLE_EQ(ops.event_driven, 139.5);
    EXPECT_DOUBLE_EQ(ops.dense, 330);
    ASSERT_EQ(ops.spike_rates.size(), 2u);
    EXPECT_EQ(ops.spike_rates[0].first.rfind("spike1", 0), 0u) << ops.spike_rates[0].first;  // may carry a fused flatten
    EXPECT_DOUBLE_EQ(ops.spike_rates[0].second, 1.0);
  }
}

}  // namespace
}  // namespace taxel
