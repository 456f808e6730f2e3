// Every optimized kernel against the literal reference in executor/kernels_reference.cc, on
// random inputs from fixed seeds, plus hand-worked cases for the small ones.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "compiler/lower_to_plan.h"
#include "executor/kernels.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

using testing::MaxAbsDiff;

struct ConvShape {
  uint32_t nodes, in, out, hops;
};

// A random sparse propagation operator: each entry present with probability `density`, every
// fifth row empty, values scaled so that row sums stay below 1 in magnitude (as a normalized
// operator's, so that P^K stays of order 1 and 1e-5 is a meaningful tolerance).
ir::SparseMatrix RandomOperator(uint32_t n, double density, std::mt19937& rng) {
  std::bernoulli_distribution present(density);
  const double scale = 1.0 / (1.0 + density * n);
  std::uniform_real_distribution<double> value(-scale, scale);
  ir::SparseMatrix p;
  p.rows = p.cols = n;
  p.row_begin.push_back(0);
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t j = 0; j < n && i % 5 != 4; ++j) {  // every fifth row empty
      if (!present(rng)) continue;
      p.column.push_back(j);
      p.value.push_back(value(rng));
    }
    p.row_begin.push_back(static_cast<uint32_t>(p.column.size()));
  }
  return p;
}

ir::TagConv RandomTagConv(const ConvShape& s, std::mt19937& rng) {
  ir::TagConv conv;
  conv.k = s.hops;
  conv.in_channels = s.in;
  conv.out_channels = s.out;
  for (uint32_t k = 0; k <= s.hops; ++k) conv.hop_weights.push_back(testing::RandomTensor({s.out, s.in}, rng, 1.f));
  conv.bias = testing::RandomTensor({s.out}, rng, 0.5f);
  conv.propagation = RandomOperator(s.nodes, 0.3, rng);
  return conv;
}

// The plan op for `conv` with the CSR operator and hop weights ([K+1][in][out]) and its event
// columns, as the kernels take them.
plan::GraphConvOp ToOp(const ir::TagConv& conv, uint32_t nodes) {
  plan::GraphConvOp op;
  op.nodes = nodes;
  op.in_channels = conv.in_channels;
  op.out_channels = conv.out_channels;
  op.hops = conv.k;
  op.propagation = plan::CsrMatrix{nodes, nodes, conv.propagation->row_begin, conv.propagation->column,
                                   std::vector<float>(conv.propagation->value.begin(), conv.propagation->value.end())};
  op.bias = conv.bias.values;
  op.hop_weights.resize(size_t{conv.k + 1} * conv.in_channels * conv.out_channels);
  for (uint32_t k = 0; k <= conv.k; ++k) {
    for (uint32_t c = 0; c < conv.out_channels; ++c) {
      for (uint32_t q = 0; q < conv.in_channels; ++q) {
        op.hop_weights[(k * conv.in_channels + q) * conv.out_channels + c] =
            conv.hop_weights[k].values[c * conv.in_channels + q];
      }
    }
  }
  op.event_columns = compiler::BuildEventColumns(conv, nodes);
  return op;
}

std::vector<float> Reference(const plan::GraphConvOp& op, const std::vector<float>& x) {
  std::vector<float> out(size_t{op.nodes} * op.out_channels);
  kernels::reference::GraphConv(op, x.data(), out.data());
  return out;
}

// Scratch filled with garbage: kernels must not depend on what it held.
std::vector<float> Scratch(const plan::GraphConvOp& op) {
  return std::vector<float>(kernels::GraphConvScratchSize(op), std::numeric_limits<float>::quiet_NaN());
}

const ConvShape kConvShapes[] = {{39, 2, 64, 3}, {10, 8, 3, 2}, {7, 1, 1, 0}, {12, 3, 5, 1}, {5, 4, 4, 5}};

TEST(GraphConvKernels, HopsOnInputsAndOutputsMatchTheReference) {
  uint32_t seed = 1;
  for (const ConvShape& s : kConvShapes) {
    for (bool binary : {false, true}) {
      SCOPED_TRACE("N=" + std::to_string(s.nodes) + " in=" + std::to_string(s.in) + " out=" +
                   std::to_string(s.out) + " K=" + std::to_string(s.hops) + (binary ? " binary" : " real"));
      std::mt19937 rng(seed++);
      const plan::GraphConvOp op = ToOp(RandomTagConv(s, rng), s.nodes);
      const size_t width = size_t{s.nodes} * s.in;
      const std::vector<float> x = binary ? testing::RandomBinary(width, rng, 0.2)
                                          : testing::RandomValues(width, rng, -1.f, 1.f);
      const std::vector<float> want = Reference(op, x);
      std::vector<float> got(want.size(), -7.f), scratch = Scratch(op);
      kernels::GraphConvHopsOnInputs(op, x.data(), got.data(), scratch.data());
      EXPECT_LE(MaxAbsDiff(got, want), 1e-5) << "hops on inputs";
      scratch = Scratch(op);
      kernels::GraphConvHopsOnOutputs(op, x.data(), got.data(), scratch.data());
      EXPECT_LE(MaxAbsDiff(got, want), 1e-5) << "hops on outputs";
    }
  }
}

// Column j of P^k, k = 0..K, in double by dense products, as op.hop_columns lays them out
// ([K+1][j][padded i]): what the event-driven kernels add per input event.
std::vector<float> HopColumns(const plan::GraphConvOp& op) {
  const size_t n = op.nodes, stride = op.padded_nodes();
  std::vector<double> power(n * n, 0.0), next(n * n);
  for (size_t i = 0; i < n; ++i) power[i * n + i] = 1.0;  // P^0
  std::vector<float> columns((op.hops + 1) * n * stride, 0.f);
  for (uint32_t k = 0; k <= op.hops; ++k) {
    if (k > 0) {  // power = P * power
      std::fill(next.begin(), next.end(), 0.0);
      for (size_t i = 0; i < n; ++i) {
        const plan::CsrMatrix& p = op.propagation;
        for (uint32_t e = p.row_begin[i]; e < p.row_begin[i + 1]; ++e) {
          for (size_t j = 0; j < n; ++j) next[i * n + j] += double{p.value[e]} * power[p.column[e] * n + j];
        }
      }
      power.swap(next);
    }
    for (size_t j = 0; j < n; ++j) {
      for (size_t i = 0; i < n; ++i) columns[(k * n + j) * stride + i] = static_cast<float>(power[i * n + j]);
    }
  }
  return columns;
}

// Every conv shape at input densities 0 to 1: its op (with the P^k columns), a binary input
// and the input's event list.
template <class Check>
void ForEachBinaryConvCase(uint32_t seed, Check check) {
  for (const ConvShape& s : kConvShapes) {
    for (double density : {0.0, 0.1, 0.5, 1.0}) {
      SCOPED_TRACE("N=" + std::to_string(s.nodes) + " density " + std::to_string(density));
      std::mt19937 rng(seed++);
      plan::GraphConvOp op = ToOp(RandomTagConv(s, rng), s.nodes);
      op.hop_columns = HopColumns(op);
      const std::vector<float> x = testing::RandomBinary(size_t{s.nodes} * s.in, rng, density);
      std::vector<uint32_t> active(x.size());
      active.resize(kernels::GatherActive(x.data(), static_cast<uint32_t>(x.size()), active.data()));
      check(op, x, active);
    }
  }
}

TEST(GraphConvKernels, EventColumnsMatchTheReferenceOnBinaryInput) {
  ForEachBinaryConvCase(100, [](const plan::GraphConvOp& op, const std::vector<float>& x,
                                const std::vector<uint32_t>& active) {
    std::vector<float> got(size_t{op.nodes} * op.out_channels, -7.f);
    kernels::GraphConvEventColumns(op, active.data(), static_cast<uint32_t>(active.size()), got.data());
    EXPECT_LE(MaxAbsDiff(got, Reference(op, x)), 1e-5);
  });
}

TEST(GraphConvKernels, EventDrivenHopsOnInputsMatchTheReference) {
  ForEachBinaryConvCase(300, [](const plan::GraphConvOp& op, const std::vector<float>& x,
                                const std::vector<uint32_t>& active) {
    std::vector<float> got(size_t{op.nodes} * op.out_channels, -7.f), scratch = Scratch(op);
    kernels::GraphConvHopsOnInputsEvents(op, active.data(), static_cast<uint32_t>(active.size()), got.data(),
                                         scratch.data());
    EXPECT_LE(MaxAbsDiff(got, Reference(op, x)), 1e-5);
  });
}

// On binary input the event form must add exactly what the dense form adds.
TEST(GraphConvKernels, EventDrivenHopsOnOutputsEqualTheDenseFormExactly) {
  ForEachBinaryConvCase(500, [](const plan::GraphConvOp& op, const std::vector<float>& x,
                                const std::vector<uint32_t>& active) {
    std::vector<float> dense(size_t{op.nodes} * op.out_channels, -7.f), events(dense.size(), -9.f);
    std::vector<float> scratch = Scratch(op);
    kernels::GraphConvHopsOnOutputs(op, x.data(), dense.data(), scratch.data());
    scratch = Scratch(op);
    kernels::GraphConvHopsOnOutputsEvents(op, active.data(), static_cast<uint32_t>(active.size()), events.data(),
                                          scratch.data());
    EXPECT_EQ(events, dense);
    EXPECT_LE(MaxAbsDiff(events, Reference(op, x)), 1e-5);
  });
}

TEST(GraphConvKernels, EventColumnsHandWorked) {
  // Two nodes, P = [[0, 1], [1, 0]], K = 1, one channel in and out: w0 = 2, w1 = 3, bias 0.5.
  // Column of input node 0: node 0 gets w0 = 2, node 1 gets P[1][0] w1 = 3.
  ir::TagConv conv;
  conv.k = 1;
  conv.in_channels = conv.out_channels = 1;
  conv.hop_weights = {testing::MakeTensor({1, 1}, {2.f}), testing::MakeTensor({1, 1}, {3.f})};
  conv.bias = testing::MakeTensor({1}, {0.5f});
  conv.propagation = ir::SparseMatrix{2, 2, {0, 1, 2}, {1, 0}, {1.0, 1.0}};
  EXPECT_EQ(compiler::BuildEventColumns(conv, 2), (std::vector<float>{2.f, 3.f, 3.f, 2.f}));
  const plan::GraphConvOp op = ToOp(conv, 2);
  const uint32_t active[] = {0};
  std::vector<float> out(2);
  kernels::GraphConvEventColumns(op, active, 1, out.data());
  EXPECT_EQ(out, (std::vector<float>{2.5f, 3.5f}));
}

// ---------------------------------------------------------------------------------------------
// LIF.

struct LifCase {
  std::vector<float> membrane, spikes, current;
};

// Membranes and currents around the threshold, previous spikes random.
LifCase RandomLifCase(uint32_t n, float threshold, std::mt19937& rng) {
  return {testing::RandomValues(n, rng, -0.5f, 2.f * threshold), testing::RandomBinary(n, rng, 0.4),
          testing::RandomValues(n, rng, -0.3f, 1.5f * threshold)};
}

void ExpectLifMatchesReference(const plan::LifOp& op, LifCase c, int steps) {
  LifCase ref = c;
  const uint32_t n = static_cast<uint32_t>(c.membrane.size());
  std::vector<uint32_t> active(n);
  for (int t = 0; t < steps; ++t) {
    const uint32_t count = kernels::LifStep(op, c.current.data(), n, c.membrane.data(), c.spikes.data(), active.data());
    kernels::reference::LifStep(op, ref.current.data(), n, ref.membrane.data(), ref.spikes.data());
    ASSERT_EQ(c.membrane, ref.membrane) << "step " << t;
    ASSERT_EQ(c.spikes, ref.spikes) << "step " << t;
    std::vector<uint32_t> want_active;
    for (uint32_t i = 0; i < n; ++i) {
      if (ref.spikes[i] != 0.f) want_active.push_back(i);
    }
    ASSERT_EQ(std::vector<uint32_t>(active.begin(), active.begin() + count), want_active);
  }
}

TEST(LifKernel, MatchesTheReferenceExactlyInBothResetModes) {
  for (plan::LifReset reset : {plan::LifReset::kToZero, plan::LifReset::kSubtract}) {
    for (uint32_t seed : {1u, 2u, 3u}) {
      SCOPED_TRACE((reset == plan::LifReset::kToZero ? "to zero, seed " : "subtract, seed ") + std::to_string(seed));
      std::mt19937 rng(seed);
      const plan::LifOp op{0.2f + 0.1f * seed, 0.5f, reset};
      ExpectLifMatchesReference(op, RandomLifCase(1000, op.threshold, rng), 20);
    }
  }
}

TEST(LifKernel, ExactTiesAtTheThresholdDoNotSpike) {
  for (plan::LifReset reset : {plan::LifReset::kToZero, plan::LifReset::kSubtract}) {
    const plan::LifOp op{0.5f, 0.5f, reset};
    // From rest: v = I. 0.5 is a tie (no spike), the neighbouring floats are on either side.
    const float below = std::nextafter(0.5f, 0.f), above = std::nextafter(0.5f, 1.f);
    LifCase c{{0, 0, 0, 0}, {0, 0, 0, 0}, {0.5f, below, above, 0.75f}};
    ExpectLifMatchesReference(op, c, 1);
    std::vector<float> mem(4, 0.f), spikes(4, 0.f);
    const uint32_t count = kernels::LifStep(op, c.current.data(), 4, mem.data(), spikes.data(), nullptr);
    EXPECT_EQ(spikes, (std::vector<float>{0, 0, 1, 1}));
    EXPECT_EQ(count, 0u) << "no active list asked for";
    // A tie reached by leaking: v = 0.5 * 0.5 + 0.25 = 0.5.
    std::vector<float> mem2 = {0.5f}, s2 = {0.f}, i2 = {0.25f};
    kernels::LifStep(op, i2.data(), 1, mem2.data(), s2.data(), nullptr);
    EXPECT_EQ(mem2[0], 0.5f);
    EXPECT_EQ(s2[0], 0.f);
  }
}

TEST(LifKernel, ResetModesHandWorked) {
  // decay 0.5, threshold 1, previous spike, membrane 3, current 0.25.
  const float current = 0.25f;
  std::vector<float> mem = {3.f}, spikes = {1.f};
  kernels::LifStep({0.5f, 1.f, plan::LifReset::kToZero}, &current, 1, mem.data(), spikes.data(), nullptr);
  EXPECT_EQ(mem[0], 0.25f);  // (3 * 0.5) * (1 - 1) + 0.25
  mem = {3.f};
  spikes = {1.f};
  kernels::LifStep({0.5f, 1.f, plan::LifReset::kSubtract}, &current, 1, mem.data(), spikes.data(), nullptr);
  EXPECT_EQ(mem[0], 1.25f);  // (3 - 1) * 0.5 + 0.25
  EXPECT_EQ(spikes[0], 1.f);
}

// ---------------------------------------------------------------------------------------------
// Linear, AddRows, GatherActive, ChannelAffine.

plan::LinearOp RandomLinear(uint32_t in, uint32_t out, std::mt19937& rng) {
  plan::LinearOp op;
  op.in_features = in;
  op.out_features = out;
  // As torch.nn.Linear's initialization: +-1/sqrt(in), so that outputs are of order 1.
  const float scale = 1.f / std::sqrt(static_cast<float>(in));
  op.weight_by_input = testing::RandomValues(size_t{in} * out, rng, -scale, scale);
  op.bias = testing::RandomValues(out, rng, -0.5f, 0.5f);
  return op;
}

std::vector<float> ReferenceLinear(const plan::LinearOp& op, const std::vector<float>& x) {
  std::vector<float> y(op.out_features);
  kernels::reference::Linear(op, x.data(), y.data());
  return y;
}

TEST(LinearKernels, DenseMatchesTheReference) {
  std::mt19937 rng(5);
  for (auto [in, out] : {std::pair{2496u, 128u}, {128u, 256u}, {1u, 1u}, {7u, 3u}}) {
    const plan::LinearOp op = RandomLinear(in, out, rng);
    std::vector<float> x = testing::RandomValues(in, rng, -1.f, 1.f);
    for (size_t j = 0; j < x.size(); j += 3) x[j] = 0.f;  // zeros are skipped, must not matter
    std::vector<float> y(out, -7.f);
    kernels::LinearDense(op, x.data(), y.data());
    EXPECT_LE(MaxAbsDiff(y, ReferenceLinear(op, x)), 1e-5) << in << " -> " << out;
  }
}

TEST(LinearKernels, AddRowsOfActiveInputsMatchesTheReferenceOnSpikes) {
  std::mt19937 rng(6);
  for (auto [in, out] : {std::pair{2496u, 128u}, {128u, 256u}, {256u, 36u}}) {
    for (double density : {0.0, 0.05, 0.5, 1.0}) {
      const plan::LinearOp op = RandomLinear(in, out, rng);
      const std::vector<float> x = testing::RandomBinary(in, rng, density);
      std::vector<uint32_t> active(in);
      const uint32_t count = kernels::GatherActive(x.data(), in, active.data());
      std::vector<float> y = op.bias;
      kernels::AddRows(op.weight_by_input.data(), out, active.data(), count, y.data());
      EXPECT_LE(MaxAbsDiff(y, ReferenceLinear(op, x)), 1e-5) << in << " -> " << out << " density " << density;
    }
  }
}

TEST(GatherActive, HandWritten) {
  const std::vector<float> x = {0.f, 1.f, 0.f, 0.f, 2.5f, -1.f, 0.f, -0.f, 1.f};
  std::vector<uint32_t> active(x.size(), 99);
  const uint32_t count = kernels::GatherActive(x.data(), static_cast<uint32_t>(x.size()), active.data());
  ASSERT_EQ(count, 4u);
  EXPECT_EQ(std::vector<uint32_t>(active.begin(), active.begin() + count), (std::vector<uint32_t>{1, 4, 5, 8}));
  EXPECT_EQ(kernels::GatherActive(x.data(), 1, active.data()), 0u);
  const std::vector<float> ones(5, 1.f);
  EXPECT_EQ(kernels::GatherActive(ones.data(), 5, active.data()), 5u);
  EXPECT_EQ(active[4], 4u);
}

TEST(ChannelAffine, HandWorked) {
  // Two channels over three nodes: y = x * scale[c] + shift[c].
  const plan::ChannelAffineOp op{2, {2.f, -0.5f}, {1.f, 0.25f}};
  const std::vector<float> x = {1.f, 2.f, 0.f, -4.f, 0.5f, 1.f};
  std::vector<float> y(6);
  kernels::ChannelAffine(op, x.data(), 6, y.data());
  EXPECT_EQ(y, (std::vector<float>{3.f, -0.75f, 1.f, 2.25f, 2.f, -0.25f}));
}

TEST(TileBias, RepeatsThePerChannelBias) {
  const float bias[] = {1.f, 2.f, 3.f};
  std::vector<float> out(6);
  kernels::TileBias(bias, 2, 3, out.data());
  EXPECT_EQ(out, (std::vector<float>{1, 2, 3, 1, 2, 3}));
}

}  // namespace
}  // namespace taxel
