// bf16 and int8 weights: how the compiler stores them (hand-worked cases), and every
// low-precision kernel against its reference twin, the f32 reference kernel on the dequantized
// weights, on random inputs from fixed seeds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "compiler/passes.h"
#include "executor/kernels.h"
#include "executor/low_precision_kernels.h"
#include "executor/static_kernels.h"

namespace taxel {
namespace {

using plan::WeightPrecision;

plan::Plan OneStepPlan(plan::Op op, const std::string& name = "fc") {
  plan::Plan p;
  plan::Step step;
  step.name = name;
  step.op = std::move(op);
  p.steps.push_back(std::move(step));
  return p;
}

compiler::PrecisionChoice Every(WeightPrecision precision) {
  compiler::PrecisionChoice choice;
  choice.all = precision;
  choice.min_bytes = 0;
  return choice;
}

plan::LinearOp Quantized(plan::LinearOp op, WeightPrecision precision) {
  plan::Plan p = OneStepPlan(std::move(op));
  compiler::PassLog log;
  EXPECT_TRUE(compiler::QuantizeWeights(p, Every(precision), log).ok());
  return std::get<plan::LinearOp>(p.steps[0].op);
}

plan::FullyConnectedOp Quantized(plan::FullyConnectedOp op, WeightPrecision precision) {
  plan::Plan p = OneStepPlan(std::move(op));
  compiler::PassLog log;
  EXPECT_TRUE(compiler::QuantizeWeights(p, Every(precision), log).ok());
  return std::get<plan::FullyConnectedOp>(p.steps[0].op);
}

std::vector<float> Random(size_t n, std::mt19937& rng, float scale) {
  std::uniform_real_distribution<float> d(-scale, scale);
  std::vector<float> v(n);
  for (float& x : v) x = d(rng);
  return v;
}

plan::LinearOp RandomLinear(uint32_t in, uint32_t out, std::mt19937& rng) {
  plan::LinearOp op;
  op.in_features = in;
  op.out_features = out;
  op.weight_by_input = Random(size_t{in} * out, rng, 0.3f);
  op.bias = Random(out, rng, 0.5f);
  return op;
}

double MaxRelativeDiff(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    worst = std::max(worst, std::fabs(double{a[i]} - b[i]) / std::max(1.0, std::fabs(double{b[i]})));
  }
  return worst;
}

// ---- How weights are stored.

TEST(QuantizeWeights, Int8IsSymmetricPerOutputWithExactSteps) {
  // Stored by input: column o holds output o's weights. Output 0: max 1.27, step 0.01, so
  // 1.27 and -0.64 are exactly 127 and -64 steps (no clipping has less error). Output 1: max
  // 0.5; -0.25 is -63.5 steps, which rounds to even: -64.
  plan::LinearOp op;
  op.in_features = 2, op.out_features = 2;
  op.weight_by_input = {1.27f, 0.5f, -0.64f, -0.25f};
  op.bias = {0.f, 0.f};
  const plan::LinearOp q = Quantized(op, WeightPrecision::kInt8);
  EXPECT_EQ(q.precision, WeightPrecision::kInt8);
  EXPECT_TRUE(q.weight_by_input.empty());
  EXPECT_EQ(q.low.int8, (std::vector<int8_t>{127, 127, -64, -64}));
  ASSERT_EQ(q.low.scale.size(), 2u);
  EXPECT_FLOAT_EQ(q.low.scale[0], 0.01f);
  EXPECT_FLOAT_EQ(q.low.scale[1], 0.5f / 127.f);
}

TEST(QuantizeWeights, Int8ClipsARareLargeWeightWhenThatCutsTheError) {
  // One weight of 10 among 640 of +-1: at max-abs scale every small weight is 12.7 steps and
  // lands 0.3 steps off; clipping the large one by 2.5% (0.25 off) rounds the rest to 0.03 steps.
  constexpr uint32_t kIn = 641;
  plan::FullyConnectedOp op;
  op.in_features = kIn, op.out_features = 1;
  for (uint32_t i = 0; i < kIn; ++i) op.weight.push_back(i == 0 ? 10.f : (i % 2 ? 1.f : -1.f));
  op.bias = {0.f};
  const plan::FullyConnectedOp q = Quantized(op, WeightPrecision::kInt8);
  EXPECT_LT(q.low.scale[0], 10.f / 127.f);
  EXPECT_EQ(q.low.int8[0], 127);  // clipped at the top of the range
  double error = 0, max_abs_error = 0;
  for (uint32_t i = 1; i < kIn; ++i) {
    const double e = std::fabs(q.low.int8[i] * double{q.low.scale[0]} - op.weight[i]);
    error += e * e;
    max_abs_error = std::max(max_abs_error, e);
  }
  EXPECT_LE(max_abs_error, q.low.scale[0] / 2 * 1.0001);  // the small ones are within half a step
  const double max_abs_step = 10.0 / 127;
  const double at_max_abs = std::fabs(std::nearbyint(1.0 / max_abs_step) * max_abs_step - 1.0);
  EXPECT_LT(error, (kIn - 1) * at_max_abs * at_max_abs);
}

TEST(QuantizeWeights, AllZeroOutputHasScaleZero) {
  plan::LinearOp op;
  op.in_features = 2, op.out_features = 2;
  op.weight_by_input = {0.f, 2.f, 0.f, -1.f};
  op.bias = {0.f, 0.f};
  const plan::LinearOp q = Quantized(op, WeightPrecision::kInt8);
  EXPECT_EQ(q.low.scale[0], 0.f);
  EXPECT_EQ(q.low.int8[0], 0);
  EXPECT_EQ(q.low.int8[2], 0);
}

TEST(QuantizeWeights, RefusesNonFiniteWeightsAndStoresNothing) {
  plan::LinearOp op;
  op.in_features = 2, op.out_features = 1;
  op.weight_by_input = {1.f, std::nanf("")};
  op.bias = {0.f};
  plan::Plan p = OneStepPlan(op);
  compiler::PassLog log;
  const Status s = compiler::QuantizeWeights(p, Every(WeightPrecision::kInt8), log);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "layer 'fc': expected finite weights to store in a lower precision, found a NaN or infinity");
  EXPECT_EQ(std::get<plan::LinearOp>(p.steps[0].op).precision, WeightPrecision::kF32);
}

TEST(QuantizeWeights, OutputTooSmallForAStepIsStoredAsZero) {
  // max |w| / 127 underflows to 0: the output is stored as zeros with scale 0, as an all-zero one.
  plan::LinearOp op;
  op.in_features = 2, op.out_features = 1;
  op.weight_by_input = {1e-44f, 0.f};
  op.bias = {0.f};
  const plan::LinearOp q = Quantized(op, WeightPrecision::kInt8);
  EXPECT_EQ(q.low.scale, (std::vector<float>{0.f}));
  EXPECT_EQ(q.low.int8, (std::vector<int8_t>{0, 0}));
}

TEST(QuantizeWeights, Bf16RoundsToNearestEven) {
  // 1 + 2^-8 lies halfway between bf16 1.0 (0x3f80) and 1 + 2^-7 (0x3f81): even is 0x3f80.
  // 1 + 3 * 2^-8 lies halfway between 0x3f81 and 0x3f82: even is 0x3f82. 1 + 2^-8 + 2^-12
  // is past halfway: 0x3f81.
  plan::FullyConnectedOp op;
  op.in_features = 4, op.out_features = 1;
  op.weight = {1.f + 1.f / 256, 1.f + 3.f / 256, 1.f + 1.f / 256 + 1.f / 4096, -2.f};
  op.bias = {0.f};
  const plan::FullyConnectedOp q = Quantized(op, WeightPrecision::kBf16);
  EXPECT_EQ(q.low.bf16, (std::vector<uint16_t>{0x3f80, 0x3f82, 0x3f81, 0xc000}));
  EXPECT_TRUE(q.weight.empty());
}

TEST(QuantizeWeights, SmallLayersStayF32UnlessNamed) {
  plan::Plan p = OneStepPlan(plan::LinearOp{4, 2, std::vector<float>(8, 0.5f), {0.f, 0.f}, {}, {}});
  compiler::PassLog log;
  compiler::PrecisionChoice choice;
  choice.all = WeightPrecision::kInt8;  // default threshold: 32 bytes of weights stay f32
  ASSERT_TRUE(compiler::QuantizeWeights(p, choice, log).ok());
  EXPECT_EQ(std::get<plan::LinearOp>(p.steps[0].op).precision, WeightPrecision::kF32);
  choice.layers = {{"fc", WeightPrecision::kBf16}};
  ASSERT_TRUE(compiler::QuantizeWeights(p, choice, log).ok());
  EXPECT_EQ(std::get<plan::LinearOp>(p.steps[0].op).precision, WeightPrecision::kBf16);
}

TEST(QuantizeWeights, RejectsLayersThatAreAbsentOrHoldNoMatrix) {
  plan::Plan p = OneStepPlan(plan::LifOp{0.5f, 1.f, plan::LifReset::kToZero}, "spike1");
  compiler::PassLog log;
  compiler::PrecisionChoice choice;
  choice.layers = {{"spike1", WeightPrecision::kInt8}};
  Status s = compiler::QuantizeWeights(p, choice, log);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("--precision spike1: only linear and fully connected layers take int8 weights"),
            std::string::npos) << s.message();
  choice.layers = {{"fc9", WeightPrecision::kBf16}};
  s = compiler::QuantizeWeights(p, choice, log);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("found no step named 'fc9'"), std::string::npos) << s.message();
}

TEST(ParsePrecisionChoice, ReadsDefaultThenOverrides) {
  auto c = compiler::ParsePrecisionChoice("int8,fc3=f32,fc1=bf16");
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->all, WeightPrecision::kInt8);
  ASSERT_EQ(c->layers.size(), 2u);
  EXPECT_EQ(c->layers[0].first, "fc3");
  EXPECT_EQ(c->layers[0].second, WeightPrecision::kF32);
  EXPECT_EQ(c->layers[1].second, WeightPrecision::kBf16);
}

TEST(ParsePrecisionChoice, RejectsWithWhatWasFound) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"int4", "--precision: expected a precision f32, bf16 or int8, found 'int4'"},
      {"", "--precision: expected a precision f32, bf16 or int8, found ''"},
      {"int8,bf16", "--precision: expected LAYER=PRECISION after the first entry, found 'bf16'"},
      {"int8,=f32", "--precision: expected a layer name before '=' in '=f32'"},
      {"f32,fc1=int16", "--precision fc1: expected a precision f32, bf16 or int8, found 'int16'"},
      {"f32,fc1=int8,fc1=bf16", "--precision: layer 'fc1' is given twice"},
  };
  for (const auto& [text, message] : cases) {
    auto c = compiler::ParsePrecisionChoice(text);
    ASSERT_FALSE(c.ok()) << text;
    EXPECT_EQ(c.status().message(), message);
  }
}

// ---- Kernels against the f32 reference on the dequantized weights.

class LowPrecisionLinear : public ::testing::TestWithParam<WeightPrecision> {};

TEST_P(LowPrecisionLinear, EventsAndDenseMatchTheReference) {
  std::mt19937 rng(7);
  for (const auto& [in, out] : std::vector<std::pair<uint32_t, uint32_t>>{{1, 1}, {37, 5}, {300, 129}, {50, 200}}) {
    const plan::LinearOp op = Quantized(RandomLinear(in, out, rng), GetParam());
    const plan::LinearOp twin = kernels::reference::Dequantized(op);
    std::bernoulli_distribution spike(0.3);
    std::vector<float> x(in);
    std::vector<uint32_t> active;
    for (uint32_t j = 0; j < in; ++j) {
      x[j] = spike(rng) ? 1.f : 0.f;
      if (x[j] != 0.f) active.push_back(j);
    }
    std::vector<float> want(out), got(out);
    std::vector<int32_t> sums(out);
    kernels::reference::Linear(twin, x.data(), want.data());
    kernels::LinearEventsLowPrecision(op, active.data(), static_cast<uint32_t>(active.size()), got.data(), sums.data());
    EXPECT_LT(MaxRelativeDiff(got, want), 1e-5) << in << "x" << out;
    const std::vector<float> dense = Random(in, rng, 2.f);
    kernels::reference::Linear(twin, dense.data(), want.data());
    kernels::LinearDenseLowPrecision(op, dense.data(), got.data());
    EXPECT_LT(MaxRelativeDiff(got, want), 1e-5) << in << "x" << out;
  }
}

TEST(Int8Linear, SumsOverSpikesAreExactIntegers) {
  std::mt19937 rng(3);
  const plan::LinearOp op = Quantized(RandomLinear(200, 16, rng), WeightPrecision::kInt8);
  std::vector<uint32_t> active;
  for (uint32_t j = 0; j < 200; j += 3) active.push_back(j);
  std::vector<float> y(16);
  std::vector<int32_t> sums(16);
  kernels::LinearEventsLowPrecision(op, active.data(), static_cast<uint32_t>(active.size()), y.data(), sums.data());
  for (uint32_t o = 0; o < 16; ++o) {
    int32_t expected = 0;
    for (uint32_t j : active) expected += op.low.int8[size_t{j} * 16 + o];
    EXPECT_EQ(sums[o], expected);
    EXPECT_EQ(y[o], op.bias[o] + op.low.scale[o] * static_cast<float>(expected));
  }
}

TEST_P(LowPrecisionLinear, FullyConnectedMatchesTheReferenceForEveryBatch) {
  std::mt19937 rng(11);
  for (const auto& [in, out] : std::vector<std::pair<uint32_t, uint32_t>>{{1, 1}, {19, 6}, {200, 37}}) {
    plan::FullyConnectedOp f32;
    f32.in_features = in, f32.out_features = out;
    f32.weight = Random(size_t{in} * out, rng, 0.3f);
    f32.bias = Random(out, rng, 0.5f);
    f32.epilogue = out % 2 == 0 ? plan::Epilogue{plan::Activation::kRelu, 2} : plan::Epilogue{plan::Activation::kSigmoid, 1};
    const plan::FullyConnectedOp op = Quantized(f32, GetParam());
    const plan::FullyConnectedOp twin = kernels::reference::Dequantized(op);
    for (uint32_t batch : {1u, 3u, 16u}) {
      const std::vector<float> x = Random(size_t{batch} * in, rng, 1.f);
      const size_t width = size_t{batch} * op.out_features / op.epilogue.pool_ratio;
      std::vector<float> want(width), got(width);
      std::vector<float> scratch(kernels::LowPrecisionFullyConnectedScratchSize(op, batch));
      kernels::reference::FullyConnected(twin, x.data(), batch, want.data());
      kernels::LowPrecisionFullyConnected(op, x.data(), batch, got.data(), scratch.data());
      EXPECT_LT(MaxRelativeDiff(got, want), 1e-5) << in << "x" << out << " batch " << batch;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Precisions, LowPrecisionLinear,
                         ::testing::Values(WeightPrecision::kBf16, WeightPrecision::kInt8),
                         [](const auto& info) { return std::string(plan::WeightPrecisionName(info.param)); });

}  // namespace
}  // namespace taxel
