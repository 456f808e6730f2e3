// normalize_graph: each TAGConv gets its propagation operator P (CSR, rows = targets), as
// PyG's gcn_norm computes it: degree = incoming edges, duplicate edges add up.
#include <gtest/gtest.h>

#include <cmath>

#include "compiler/passes.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

using Dense = std::vector<std::vector<double>>;

enum class Norm { kSymmetric, kNone };

// A model of `n` taxels on `edges` whose one layer is a TAGConv with the given normalization.
ir::Model ConvModel(uint32_t n, const ir::EdgeList& edges, Norm norm, bool self_loops) {
  testing::ModelBuilder b(n, 1, 4, false);
  b.Graph(edges).Conv("conv", 1, 1, true, norm == Norm::kSymmetric, self_loops);
  return b.Lif("spike").Flatten("flatten").SpikeRate().Build();
}

ir::TagConv& ConvOf(ir::Model& model) { return std::get<ir::TagConv>(model.layers[0].kind); }

// Checks P's CSR arrays are consistent: n+1 row starts spanning the columns, columns in range
// and strictly ascending within a row (so no duplicate entries).
void ExpectValidCsr(const ir::SparseMatrix& p, uint32_t n) {
  EXPECT_EQ(p.rows, n);
  EXPECT_EQ(p.cols, n);
  ASSERT_EQ(p.row_begin.size(), n + 1u);
  EXPECT_EQ(p.row_begin.front(), 0u);
  EXPECT_EQ(p.row_begin.back(), p.column.size());
  EXPECT_EQ(p.column.size(), p.value.size());
  for (uint32_t i = 0; i < n; ++i) {
    ASSERT_LE(p.row_begin[i], p.row_begin[i + 1]);
    for (uint32_t e = p.row_begin[i]; e < p.row_begin[i + 1]; ++e) {
      EXPECT_LT(p.column[e], n);
      if (e > p.row_begin[i]) {
        EXPECT_LT(p.column[e - 1], p.column[e]) << "row " << i;
      }
    }
  }
}

Dense ToDense(const ir::SparseMatrix& p) {
  Dense d(p.rows, std::vector<double>(p.cols, 0.0));
  for (uint32_t i = 0; i < p.rows; ++i) {
    for (uint32_t e = p.row_begin[i]; e < p.row_begin[i + 1]; ++e) d[i][p.column[e]] += p.value[e];
  }
  return d;
}

// P for `edges` over `n` taxels, through the pass.
Dense Normalize(uint32_t n, const ir::EdgeList& edges, Norm norm, bool self_loops) {
  ir::Model model = ConvModel(n, edges, norm, self_loops);
  compiler::PassLog log;
  const Status status = compiler::NormalizeGraph(model, log);
  EXPECT_TRUE(status.ok()) << status.message();
  const auto& p = ConvOf(model).propagation;
  if (!p) {
    ADD_FAILURE() << "no propagation operator";
    return {};
  }
  ExpectValidCsr(*p, n);
  return ToDense(*p);
}

void ExpectDenseNear(const Dense& got, const Dense& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    for (size_t j = 0; j < got.size(); ++j) EXPECT_NEAR(got[i][j], want[i][j], 1e-15) << "P[" << i << "][" << j << "]";
  }
}

const ir::EdgeList kPath = testing::Undirected({{0, 1}, {1, 2}});  // 0 - 1 - 2

TEST(NormalizeGraph, SymmetricOnAPath) {
  // Degrees 1, 2, 1: P[0][1] = P[1][0] = P[1][2] = P[2][1] = 1/sqrt(1*2).
  const double h = 1 / std::sqrt(2.0);
  ExpectDenseNear(Normalize(3, kPath, Norm::kSymmetric, false), {{0, h, 0}, {h, 0, h}, {0, h, 0}});
}

TEST(NormalizeGraph, SymmetricWithSelfLoopsAsPyG14) {
  // A + I: degrees 2, 3, 2. P[i][i] = 1/deg(i); P[0][1] = P[1][2] = 1/sqrt(2*3).
  const double s6 = 1 / std::sqrt(6.0);
  ExpectDenseNear(Normalize(3, kPath, Norm::kSymmetric, true),
                  {{0.5, s6, 0}, {s6, 1.0 / 3, s6}, {0, s6, 0.5}});
}

TEST(NormalizeGraph, NoneIsTheAdjacency) {
  ExpectDenseNear(Normalize(3, kPath, Norm::kNone, false), {{0, 1, 0}, {1, 0, 1}, {0, 1, 0}});
  ExpectDenseNear(Normalize(3, kPath, Norm::kNone, true), {{1, 1, 0}, {1, 1, 1}, {0, 1, 1}});
}

TEST(NormalizeGraph, RowsAreTargets) {
  // One directed edge 0 -> 1: taxel 1 receives from 0, so P[1][0] is the entry.
  ExpectDenseNear(Normalize(2, ir::EdgeList{{0}, {1}}, Norm::kNone, false), {{0, 0}, {1, 0}});
  // Symmetric: deg(0) = 0 incoming, so the message is dropped (PyG masks 1/sqrt(0) to 0).
  ExpectDenseNear(Normalize(2, ir::EdgeList{{0}, {1}}, Norm::kSymmetric, false), {{0, 0}, {0, 0}});
}

TEST(NormalizeGraph, DuplicateEdgesAddUp) {
  // 0 -> 1 twice, 1 -> 0 once: A[1][0] = 2, A[0][1] = 1; degrees (incoming) 1 and 2.
  const ir::EdgeList edges{{0, 0, 1}, {1, 1, 0}};
  ExpectDenseNear(Normalize(2, edges, Norm::kNone, false), {{0, 1}, {2, 0}});
  const double r = 1 / std::sqrt(2.0);
  ExpectDenseNear(Normalize(2, edges, Norm::kSymmetric, false), {{0, 1 * r}, {2 * r, 0}});
}

TEST(NormalizeGraph, AnExplicitSelfLoopIsReplacedWhenAddingSelfLoops) {
  // As add_remaining_self_loops: a listed loop 1 -> 1 does not count twice.
  ir::EdgeList with_loop = kPath;
  with_loop.source.push_back(1);
  with_loop.target.push_back(1);
  ExpectDenseNear(Normalize(3, with_loop, Norm::kSymmetric, true), Normalize(3, kPath, Norm::kSymmetric, true));
  // Without add_self_loops the listed loop is an ordinary edge: degrees 1, 3, 1.
  const double a = 1 / std::sqrt(3.0);
  ExpectDenseNear(Normalize(3, with_loop, Norm::kSymmetric, false), {{0, a, 0}, {a, 1.0 / 3, a}, {0, a, 0}});
}

TEST(NormalizeGraph, IsolatedTaxelGetsAZeroRow) {
  const ir::EdgeList edges = testing::Undirected({{0, 1}});
  ir::Model model = ConvModel(3, edges, Norm::kSymmetric, false);
  compiler::PassLog log;
  ASSERT_TRUE(compiler::NormalizeGraph(model, log).ok());
  const ir::SparseMatrix& p = *ConvOf(model).propagation;
  EXPECT_EQ(p.row_begin[2], p.row_begin[3]) << "taxel 2 has no entries";
  ExpectDenseNear(ToDense(p), {{0, 1, 0}, {1, 0, 0}, {0, 0, 0}});
  // With self loops it hears only itself.
  EXPECT_DOUBLE_EQ(Normalize(3, edges, Norm::kSymmetric, true)[2][2], 1.0);
}

TEST(NormalizeGraphPass, IrBeforeAndAfter) {
  ir::Model model = ConvModel(10, testing::RingWithChords(10), Norm::kSymmetric, false);
  EXPECT_FALSE(ConvOf(model).propagation.has_value());
  compiler::PassLog log;
  ASSERT_TRUE(compiler::NormalizeGraph(model, log).ok());
  ASSERT_TRUE(ConvOf(model).propagation.has_value());
  const ir::SparseMatrix& p = *ConvOf(model).propagation;
  ExpectValidCsr(p, 10);
  const auto& edges = std::get<ir::EdgeList>(model.sensor.graph);
  EXPECT_EQ(p.column.size(), edges.source.size()) << "one entry per (distinct) edge";
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("conv: P 10x10, " + std::to_string(edges.source.size()) + " nonzeros, D^-1/2 A D^-1/2"),
            std::string::npos)
      << log[0];

  // An operator already present is kept (the pass runs once per conv).
  ConvOf(model).propagation->value[0] = 42.0;
  ASSERT_TRUE(compiler::NormalizeGraph(model, log).ok());
  EXPECT_EQ(ConvOf(model).propagation->value[0], 42.0);
  EXPECT_EQ(log.size(), 1u);
}

TEST(NormalizeGraphPass, NeedsAMaterializedGraph) {
  ir::Model model = ConvModel(3, kPath, Norm::kSymmetric, false);
  model.sensor.graph = ir::KnnRule{1};
  compiler::PassLog log;
  const Status status = compiler::NormalizeGraph(model, log);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("materialized"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// The K hops' powers, built with CXSparse products: on the path 0-1-2 (P[0][1] = P[1][0] =
// P[1][2] = P[2][1] = 1/sqrt(2)), P^2 = [[.5 0 .5] [0 1 0] [.5 0 .5]] and P^3 = P.
TEST(NormalizeGraphPass, BuildsThePowersTheHopsNeed) {
  testing::ModelBuilder b(3, 1, 4, false);
  b.Graph(testing::Undirected({{0, 1}, {1, 2}})).Conv("conv", 3, 1);
  ir::Model model = b.Lif("spike").Flatten("flatten").SpikeRate().Build();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::NormalizeGraph(model, log).ok());
  const ir::TagConv& conv = std::get<ir::TagConv>(model.layers[0].kind);
  ASSERT_EQ(conv.propagation_powers.size(), 2u);
  const double a = 1 / std::sqrt(2.0);
  const Dense p2 = ToDense(conv.propagation_powers[0]), p3 = ToDense(conv.propagation_powers[1]);
  const Dense want2 = {{0.5, 0, 0.5}, {0, 1, 0}, {0.5, 0, 0.5}}, want3 = {{0, a, 0}, {a, 0, a}, {0, a, 0}};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(p2[i][j], want2[i][j], 1e-15) << i << "," << j;
      EXPECT_NEAR(p3[i][j], want3[i][j], 1e-15) << i << "," << j;
    }
  }
  ExpectValidCsr(conv.propagation_powers[0], 3);
  EXPECT_NE(log[0].find("P^2..P^3: 9 nonzeros"), std::string::npos) << log[0];  // 5 + 4
}

}  // namespace
}  // namespace taxel
