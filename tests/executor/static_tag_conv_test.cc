// TAGConv in a static model: one frame per sample through the spiking models' graph-conv
// kernels, against out = sum_k (P^k X) W_k^T + b computed here in double from the model's own
// weights and a hand-built P = D^-1/2 A D^-1/2 of a path graph (degree: incoming edges).
#include <gtest/gtest.h>

#include <cmath>

#include "plan/plan_io.h"
#include "tests/compiler/static_builder.h"

namespace taxel {
namespace {

using static_test::StaticBuilder;

TEST(StaticTagConv, EachEvaluationOrderComputesTheHopSum) {
  constexpr uint32_t kNodes = 6, kIn = 2, kOut = 3, kHops = 2, kFrames = 4;
  StaticBuilder b(kNodes, kIn, 0, 31);
  ir::EdgeList path;
  for (uint32_t i = 0; i + 1 < kNodes; ++i) {
    path.source.push_back(i), path.target.push_back(i + 1);
    path.source.push_back(i + 1), path.target.push_back(i);
  }
  b.Edges(path).Tag("tag", "x", kHops, kIn, kOut).Add("flat", {"tag"}, ir::Flatten{}).Output("flat");
  const ir::Model model = b.Build();
  const auto& conv = std::get<ir::TagConv>(model.layers[0].kind);

  // P by hand: neighbours i-1 and i+1, degree 1 at the ends and 2 inside.
  std::vector<std::vector<double>> p(kNodes, std::vector<double>(kNodes, 0.0));
  const auto degree = [&](uint32_t i) { return (i == 0 || i + 1 == kNodes) ? 1.0 : 2.0; };
  for (uint32_t i = 0; i + 1 < kNodes; ++i) {
    p[i][i + 1] = p[i + 1][i] = 1.0 / std::sqrt(degree(i) * degree(i + 1));
  }
  std::mt19937 rng(5);
  const std::vector<float> x = testing::RandomValues(kFrames * kNodes * kIn, rng, -1.f, 1.f);
  std::vector<double> want(kFrames * kNodes * kOut, 0.0);
  for (uint32_t f = 0; f < kFrames; ++f) {
    std::vector<std::vector<double>> z(kNodes, std::vector<double>(kIn));
    for (uint32_t n = 0; n < kNodes; ++n) {
      for (uint32_t c = 0; c < kIn; ++c) z[n][c] = x[(f * kNodes + n) * kIn + c];
    }
    for (uint32_t k = 0; k <= kHops; ++k) {
      if (k > 0) {  // z = P z
        std::vector<std::vector<double>> next(kNodes, std::vector<double>(kIn, 0.0));
        for (uint32_t i = 0; i < kNodes; ++i) {
          for (uint32_t j = 0; j < kNodes; ++j) {
            for (uint32_t c = 0; c < kIn; ++c) next[i][c] += p[i][j] * z[j][c];
          }
        }
        z = next;
      }
      const std::vector<float>& w = conv.hop_weights[k].values;  // [out][in]
      for (uint32_t n = 0; n < kNodes; ++n) {
        for (uint32_t o = 0; o < kOut; ++o) {
          double sum = 0;
          for (uint32_t c = 0; c < kIn; ++c) sum += z[n][c] * w[o * kIn + c];
          want[(f * kNodes + n) * kOut + o] += sum + (k == 0 ? conv.bias.values[o] : 0.0);
        }
      }
    }
  }
  for (ir::ConvOrder order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs}) {
    compiler::CompileOptions options;
    options.force_conv_order = order;
    const executor::Executor exec = testing::MakeExecutor(model, options);
    ASSERT_TRUE(exec.plan().is_static);
    const auto run = testing::Must(exec.RunStatic({{x.data(), {kFrames, kNodes, kIn}}}));
    ASSERT_EQ(run.scores.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(run.scores[i], want[i], 1e-5) << ir::ConvOrderName(order) << " " << i;
  }
}

TEST(StaticTagConv, ThePlanCheckerRefusesPoolingOnAFrame) {
  StaticBuilder b(4, 2, 0, 3);
  b.Edges(ir::EdgeList{{0, 1, 2}, {1, 2, 3}}).Tag("tag", "x", 1, 2, 2).Add("flat", {"tag"}, ir::Flatten{}).Output("flat");
  plan::Plan plan = testing::Compile(b.Build()).plan;
  auto& conv = std::get<plan::GraphConvOp>(plan.steps[0].op);
  conv.pool_window = 2;
  const Status refused = plan::CheckPlan(plan, "frame.plan");
  EXPECT_NE(refused.message().find("frame.plan: step 0 'tag+flat' (pool+graph_conv): expected no temporal pooling in a "
                                   "static plan (window 1, stride 1), found window 2, stride 1"),
            std::string::npos)
      << refused.message();
}

}  // namespace
}  // namespace taxel
