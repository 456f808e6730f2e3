// The static kernels against their reference twins (double precision, G made dense from the
// op's own form): every propagation form, both Theta orders, every activation and pool ratio,
// batches of 1 and several samples; and the packed fully connected layer against the plain one.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "executor/executor.h"
#include "executor/static_kernels.h"

namespace taxel {
namespace {

std::vector<float> Random(size_t n, std::mt19937& rng, float lo = -1.f, float hi = 1.f) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// A random hypergraph's factors on `n` nodes and `e` hyperedges (some nodes in none), with G
// their product, as CSR matrices.
struct Operator {
  plan::CsrMatrix left, right, g;
  std::vector<float> dense;
};
Operator RandomOperator(uint32_t n, uint32_t e, std::mt19937& rng) {
  std::vector<float> l(size_t{n} * e, 0.f), r(size_t{e} * n, 0.f);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (uint32_t v = 0; v + 1 < n; ++v) {  // the last node is in no hyperedge
    for (uint32_t k = 0; k < e; ++k) {
      if (u(rng) < 0.3f) l[size_t{v} * e + k] = u(rng), r[size_t{k} * n + v] = u(rng);
    }
  }
  auto to_csr = [](const std::vector<float>& m, uint32_t rows, uint32_t cols) {
    plan::CsrMatrix c{rows, cols, {0}, {}, {}};
    for (uint32_t i = 0; i < rows; ++i) {
      for (uint32_t j = 0; j < cols; ++j) {
        if (m[size_t{i} * cols + j] != 0.f) c.column.push_back(j), c.value.push_back(m[size_t{i} * cols + j]);
      }
      c.row_begin.push_back(static_cast<uint32_t>(c.column.size()));
    }
    return c;
  };
  Operator op;
  op.left = to_csr(l, n, e);
  op.right = to_csr(r, e, n);
  op.dense.assign(size_t{n} * n, 0.f);
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t k = 0; k < e; ++k) {
      for (uint32_t j = 0; j < n; ++j) op.dense[size_t{i} * n + j] += l[size_t{i} * e + k] * r[size_t{k} * n + j];
    }
  }
  op.g = to_csr(op.dense, n, n);
  return op;
}

void ExpectNear(const std::vector<float>& found, const std::vector<float>& expected, const std::string& what) {
  ASSERT_EQ(found.size(), expected.size()) << what;
  for (size_t i = 0; i < found.size(); ++i) {
    ASSERT_NEAR(found[i], expected[i], 1e-5 + 1e-5 * std::fabs(expected[i])) << what << " at " << i;
  }
}

TEST(StaticKernels, GraphConvMatchesReferenceForEveryFormOrderAndEpilogue) {
  std::mt19937 rng(5);
  const uint32_t n = 37, e = 6;
  const Operator g = RandomOperator(n, e, rng);
  for (auto [in, out] : {std::pair<uint32_t, uint32_t>{3, 8}, {16, 4}}) {
    for (plan::PropagationForm form :
         {plan::PropagationForm::kFactored, plan::PropagationForm::kSparse, plan::PropagationForm::kDense}) {
      for (bool theta_first : {true, false}) {
        for (plan::Activation act : {plan::Activation::kNone, plan::Activation::kRelu, plan::Activation::kSigmoid}) {
          for (uint32_t ratio : {1u, 2u, 4u}) {
            for (uint32_t batch : {1u, 5u}) {
              plan::StaticGraphConvOp op;
              op.nodes = n, op.in_channels = in, op.out_channels = out, op.form = form, op.theta_first = theta_first;
              if (form == plan::PropagationForm::kFactored) op.left = g.left, op.right = g.right;
              if (form == plan::PropagationForm::kSparse) op.g = g.g;
              if (form == plan::PropagationForm::kDense) op.dense_g = g.dense;
              op.weight = Random(size_t{out} * in, rng);
              op.bias = Random(out, rng);
              op.epilogue = {act, ratio};
              const std::vector<float> x = Random(size_t{batch} * n * in, rng, 0.f, 2.f);
              std::vector<float> got(size_t{batch} * n * (out / ratio)), want(got.size());
              std::vector<float> scratch(kernels::StaticGraphConvScratchSize(op));
              kernels::StaticGraphConv(op, x.data(), batch, got.data(), scratch.data());
              kernels::reference::StaticGraphConv(op, x.data(), batch, want.data());
              const std::string what = std::string(plan::PropagationFormName(form)) + (theta_first ? " theta first" : " theta after") +
                                       " act " + std::to_string(static_cast<int>(act)) + " ratio " +
                                       std::to_string(ratio) + " batch " + std::to_string(batch) + " " +
                                       std::to_string(in) + "->" + std::to_string(out);
              ExpectNear(got, want, what);
              // The node in no hyperedge receives nothing: its output is the epilogue of the bias.
              if (form != plan::PropagationForm::kDense && act == plan::Activation::kNone && ratio == 1) {
                for (uint32_t c = 0; c < out; ++c) EXPECT_FLOAT_EQ(got[size_t{n - 1} * out + c], op.bias[c]) << what;
              }
            }
          }
        }
      }
    }
  }
}

TEST(StaticKernels, PackedFullyConnectedMatchesReference) {
  std::mt19937 rng(9);
  // Shapes around the packing blocks: a remainder of rows and of depth, and a large layer.
  for (auto [in, out] : {std::pair<uint32_t, uint32_t>{7, 5}, {300, 211}, {2704, 1536}}) {
    plan::FullyConnectedOp op{in, out, Random(size_t{in} * out, rng), Random(out, rng), {plan::Activation::kRelu, 1},
                               plan::WeightPrecision::kF32, {}};
    for (uint32_t batch : {1u, 3u, 16u}) {
      std::vector<float> weight = op.weight;  // packing may release the source's pages
      const kernels::PackedWeights packed = kernels::PackWeights(weight.data(), out, in, 16, /*release_source=*/true);
      const std::vector<float> x = Random(size_t{batch} * in, rng);
      std::vector<float> got(size_t{batch} * out), want(got.size());
      std::vector<float> scratch(kernels::PackedFullyConnectedScratchSize(packed, batch));
      kernels::PackedFullyConnected(op, packed, x.data(), batch, got.data(), scratch.data());
      kernels::reference::FullyConnected(op, x.data(), batch, want.data());
      for (size_t i = 0; i < got.size(); ++i) {
        ASSERT_NEAR(got[i], want[i], 1e-4 + 1e-5 * std::fabs(want[i])) << in << "->" << out << " batch " << batch << " at " << i;
      }
    }
  }
}

TEST(StaticKernels, PoolingAndConcatByHand) {
  const std::vector<float> x = {1, 5, -2, 3, 0, 0, 7, -1};  // two rows of 4
  std::vector<float> pooled(4);
  kernels::FeatureMaxPool(x.data(), 2, 4, 2, pooled.data());
  EXPECT_EQ(pooled, (std::vector<float>{5, 3, 0, 7}));
  // Two samples of [2 rows x 1] and [2 rows x 2]: rows joined end to end.
  const std::vector<float> a = {1, 2, 3, 4}, b = {10, 11, 12, 13, 14, 15, 16, 17};
  const float* operands[2] = {a.data(), b.data()};
  const uint32_t widths[2] = {2, 4};
  std::vector<float> out(12);
  kernels::Concat(operands, widths, 2, 2, 2, out.data());
  EXPECT_EQ(out, (std::vector<float>{1, 10, 11, 2, 12, 13, 3, 14, 15, 4, 16, 17}));
}

// Every call stays inside the scratch the kernel asked for, whatever the batch and for the
// narrower of the two channel counts, though Eigen's block sizes for a smaller problem can be
// larger (31 nodes, 112 -> 8 channels: 12 samples' rows need 42,560 packing floats where 16
// samples' need 28,672, which once overran a block-sized scratch). A guard after the scratch
// catches a write past its end.
TEST(StaticKernels, SmallerCallsStayInsideTheScratch) {
  std::mt19937 rng(11);
  struct Shape {
    uint32_t nodes, in, out, capacity, batch;
    plan::PropagationForm form;
    bool theta_first;
  };
  for (const Shape& c : {Shape{31, 112, 8, 16, 12, plan::PropagationForm::kSparse, true},
                         Shape{31, 112, 14, 16, 9, plan::PropagationForm::kFactored, false},
                         Shape{400, 289, 288, 1, 1, plan::PropagationForm::kDense, true},
                         Shape{400, 288, 289, 1, 1, plan::PropagationForm::kDense, false}}) {
    const Operator g = RandomOperator(c.nodes, 5, rng);
    plan::StaticGraphConvOp op;
    op.nodes = c.nodes, op.in_channels = c.in, op.out_channels = c.out, op.form = c.form, op.theta_first = c.theta_first;
    if (c.form == plan::PropagationForm::kSparse) op.g = g.g;
    if (c.form == plan::PropagationForm::kFactored) op.left = g.left, op.right = g.right;
    if (c.form == plan::PropagationForm::kDense) op.dense_g = g.dense;
    op.weight = Random(size_t{c.out} * c.in, rng);
    op.bias = Random(c.out, rng);
    const std::vector<float> x = Random(size_t{c.batch} * c.nodes * c.in, rng);
    const size_t floats = kernels::StaticGraphConvScratchSize(op), guard = 1 << 16;
    std::vector<float> scratch(floats + guard, 12345.f);
    std::vector<float> got(size_t{c.batch} * c.nodes * c.out), want(got.size());
    kernels::StaticGraphConv(op, x.data(), c.batch, got.data(), scratch.data());
    kernels::reference::StaticGraphConv(op, x.data(), c.batch, want.data());
    const std::string what = std::to_string(c.nodes) + " nodes " + std::to_string(c.in) + "->" + std::to_string(c.out);
    for (size_t i = floats; i < scratch.size(); ++i) ASSERT_EQ(scratch[i], 12345.f) << what << ": wrote past the scratch at " << i;
    for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], want[i], 1e-4 + 1e-5 * std::fabs(want[i])) << what;
  }
}

// A plan that passes CheckPlan can still name buffers whose product with a session's capacity
// does not fit in memory: the session is refused before anything is allocated.
TEST(StaticSession, AbsurdBuffersAreRefusedBeforeAllocating) {
  plan::Plan plan;
  plan.is_static = true;
  const uint32_t width = 1u << 24;
  plan.inputs = {plan::InputSpec{"x", 0, 0, 0, false, width, {}}};
  for (uint32_t i = 0; i < 16; ++i) {
    plan.steps.push_back(plan::Step{"relu" + std::to_string(i), plan::ActivationOp{plan::Activation::kRelu}, width,
                                    width, false, 0, {i}, i});
    plan.buffer_floats.push_back(width);
  }
  plan.output = 16;
  auto exec = executor::Executor::Create(std::move(plan));
  ASSERT_TRUE(exec.ok()) << exec.status().message();
  auto session = exec->NewStaticSession(16);
  ASSERT_FALSE(session.ok());
  EXPECT_NE(session.status().message().find("16 samples of this plan need 16384 MiB of buffers and scratch, over the 4096 MiB limit"),
            std::string::npos)
      << session.status().message();
}

}  // namespace
}  // namespace taxel
