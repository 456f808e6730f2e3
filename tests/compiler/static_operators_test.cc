// The static-model operator passes: materialize_hypergraphs, build_graph_operators (hypergraph
// and GCN operators against hand-worked matrices) and choose_propagation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "compiler/lower_to_plan.h"
#include "compiler/passes.h"
#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "plan/plan_io.h"
#include "tests/test_models.h"
#include "tests/test_paths.h"
#include "train/init.h"
#include "tests/compiler/static_builder.h"

namespace taxel {
namespace {

using namespace static_test;  // NOLINT: the builder and matrix checks of these tests
using testing::MakeTensor;
using testing::Must;
using testing::RandomTensor;

// ---------------------------------------------------------------------------------------------
// build_graph_operators: a hypergraph worked out by hand.
//
// 5 taxels; e0 = {0, 1, 2} with weight 2, e1 = {2, 3} with weight 1; taxel 4 in no hyperedge.
//   H (5 x 2) = [1 0; 1 0; 1 1; 0 1; 0 0],  w = (2, 1)
//   Dv = H w = (2, 2, 3, 1, 0),  Be = H^T 1 = (3, 2)

ir::Model HandHypergraphModel(ir::HypergraphNormalization norm) {
  StaticBuilder b(5, 1);
  b.Hypergraph("W", {Edge({0, 1, 2}, 2.f), Edge({2, 3}, 1.f)});
  b.HConv("hconv", "x", "W", 1, 1, norm).Add("flat", {"hconv"}, ir::Flatten{}).Fc("fc", "flat", 5, 1);
  return b.Build();
}

TEST(BuildGraphOperators, SymmetricHypergraphByHand) {
  ir::Model model = HandHypergraphModel(ir::HypergraphNormalization::kSymmetric);
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  BuildOperators(model);
  const ir::GraphOperator& op = OperatorOf<ir::HypergraphConv>(model);
  EXPECT_EQ(op.nodes, 5u);
  EXPECT_TRUE(op.factorable);
  EXPECT_EQ(op.form, ir::PropagationForm::kUnchosen);
  ExpectValidCsr(op.left, 5, 2, "left");
  ExpectValidCsr(op.right, 2, 5, "right");
  ExpectValidCsr(op.g, 5, 5, "G");
  const double r2 = std::sqrt(2.0), r3 = std::sqrt(3.0), r6 = std::sqrt(6.0);
  // left = Dv^-1/2 H: row v has dv^-1/2 in the columns of its hyperedges.
  ExpectDenseNear(ToDense(op.left), {{1 / r2, 0}, {1 / r2, 0}, {1 / r3, 1 / r3}, {0, 1}, {0, 0}}, "left");
  // right = W Be^-1 H^T Dv^-1/2: e0: (2/3) dv^-1/2 = sqrt2/3, sqrt2/3, 2/(3 sqrt3);
  // e1: (1/2) dv^-1/2 = 1/(2 sqrt3), 1/2.
  ExpectDenseNear(ToDense(op.right), {{r2 / 3, r2 / 3, 2 / (3 * r3), 0, 0}, {0, 0, 1 / (2 * r3), 0.5, 0}}, "right");
  // G[i][j] = sum_e H_ie H_je (w_e / Be_e) / sqrt(dv_i dv_j):
  //   G00 = G01 = G11 = (2/3) / 2 = 1/3;  G02 = G12 = (2/3) / sqrt(6) = sqrt6/9
  //   G22 = (2/3)/3 + (1/2)/3 = 7/18;  G23 = (1/2) / sqrt(3) = sqrt3/6;  G33 = (1/2)/1 = 1/2
  //   taxel 4: no hyperedge, so its row and column are zero.
  const double g02 = r6 / 9, g23 = r3 / 6;
  ExpectDenseNear(ToDense(op.g), {{1.0 / 3, 1.0 / 3, g02, 0, 0},
                                  {1.0 / 3, 1.0 / 3, g02, 0, 0},
                                  {g02, g02, 7.0 / 18, g23, 0},
                                  {0, 0, g23, 0.5, 0},
                                  {0, 0, 0, 0, 0}},
                  "G");
  // Stored entries: left and right 5 each (one per incidence), G the 3+3+4+2 structural ones.
  EXPECT_EQ(op.left.nonzeros(), 5u);
  EXPECT_EQ(op.right.nonzeros(), 5u);
  EXPECT_EQ(op.g.nonzeros(), 12u);
  EXPECT_EQ(op.g.row_begin[4], op.g.row_begin[5]) << "the isolated taxel's row holds entries";
}

TEST(BuildGraphOperators, PygHypergraphByHand) {
  ir::Model model = HandHypergraphModel(ir::HypergraphNormalization::kPyg);
  BuildOperators(model);
  const ir::GraphOperator& op = OperatorOf<ir::HypergraphConv>(model);
  EXPECT_TRUE(op.factorable);
  ExpectValidCsr(op.left, 5, 2, "left");
  ExpectValidCsr(op.right, 2, 5, "right");
  ExpectValidCsr(op.g, 5, 5, "G");
  // left = D^-1 H, D = H w = (2, 2, 3, 1, 0) (w only here); right = Be^-1 H^T, Be = (3, 2).
  ExpectDenseNear(ToDense(op.left), {{0.5, 0}, {0.5, 0}, {1.0 / 3, 1.0 / 3}, {0, 1}, {0, 0}}, "left");
  ExpectDenseNear(ToDense(op.right), {{1.0 / 3, 1.0 / 3, 1.0 / 3, 0, 0}, {0, 0, 0.5, 0.5, 0}}, "right");
  // G[i][j] = (1/D_i) sum_e H_ie H_je / Be_e:
  //   rows 0, 1: (1/2)(1/3) = 1/6 on columns 0, 1, 2
  //   row 2: (1/3)(1/3) = 1/9 on 0, 1; (1/3)(1/3 + 1/2) = 5/18 on 2; (1/3)(1/2) = 1/6 on 3
  //   row 3: (1/1)(1/2) = 1/2 on 2 and 3;  row 4: zero.
  const double s = 1.0 / 6;
  ExpectDenseNear(ToDense(op.g), {{s, s, s, 0, 0},
                                  {s, s, s, 0, 0},
                                  {1.0 / 9, 1.0 / 9, 5.0 / 18, s, 0},
                                  {0, 0, 0.5, 0.5, 0},
                                  {0, 0, 0, 0, 0}},
                  "G");
  EXPECT_EQ(op.g.row_begin[4], op.g.row_begin[5]);
}

// The factors multiply to G (in every form the executor may use), for an unequal hypergraph.
TEST(BuildGraphOperators, FactorsMultiplyToG) {
  for (auto norm : {ir::HypergraphNormalization::kSymmetric, ir::HypergraphNormalization::kPyg}) {
    StaticBuilder b(7, 2);
    b.Hypergraph("W", {Edge({0, 1, 2, 3}, 0.5f), Edge({3, 4}, 3.f), Edge({1, 4, 5, 6}, 1.25f), Edge({6}, 2.f)});
    b.HConv("hconv", "x", "W", 2, 1, norm).Add("flat", {"hconv"}, ir::Flatten{});
    ir::Model model = b.Build();
    BuildOperators(model);
    const ir::GraphOperator& op = OperatorOf<ir::HypergraphConv>(model);
    const Dense l = ToDense(op.left), r = ToDense(op.right);
    Dense product(7, std::vector<double>(7, 0.0));
    for (size_t i = 0; i < 7; ++i) {
      for (size_t e = 0; e < 4; ++e) {
        for (size_t j = 0; j < 7; ++j) product[i][j] += l[i][e] * r[e][j];
      }
    }
    ExpectDenseNear(ToDense(op.g), product, "G vs left * right", 1e-15);
  }
}

// materialize_hypergraphs: one hyperedge per patch first, then the explicit ones, each a sorted
// unique taxel list (a taxel named and also in a listed patch counts once in Be; validation
// refuses a taxel named twice).
TEST(MaterializeHypergraphs, PatchesResolvedSortedAndUnique) {
  StaticBuilder b(4, 1);
  b.Patch("p0", {1, 0}).Patch("p1", {2, 3});
  b.Hypergraph("H", {Edge({3, 1}, 2.f, {"p0"})}, /*per_patch=*/true);
  b.HConv("hconv", "x", "H", 1, 1, ir::HypergraphNormalization::kPyg).Add("flat", {"hconv"}, ir::Flatten{});
  ir::Model model = b.Build();
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  compiler::PassLog log;
  ASSERT_TRUE(compiler::MaterializeHypergraphs(model, log).ok());
  const ir::Hypergraph& h = model.sensor.hypergraphs[0];
  EXPECT_FALSE(h.hyperedge_per_patch);
  EXPECT_TRUE(h.patches_resolved());
  ASSERT_EQ(h.hyperedges.size(), 3u);
  EXPECT_EQ(h.hyperedges[0].name, "p0");
  EXPECT_EQ(h.hyperedges[0].taxels, (std::vector<uint32_t>{0, 1}));
  EXPECT_EQ(h.hyperedges[0].weight, 1.f);
  EXPECT_EQ(h.hyperedges[1].name, "p1");
  EXPECT_EQ(h.hyperedges[1].taxels, (std::vector<uint32_t>{2, 3}));
  EXPECT_EQ(h.hyperedges[2].taxels, (std::vector<uint32_t>{0, 1, 3}));
  EXPECT_TRUE(h.hyperedges[2].patches.empty());
  EXPECT_EQ(h.hyperedges[2].weight, 2.f);
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("H: 3 hyperedges, 7 (taxel, hyperedge) pairs"), std::string::npos) << log[0];
  // PyG right = Be^-1 H^T: the explicit hyperedge has 3 taxels, so 1/3 each.
  ASSERT_TRUE(compiler::BuildGraphOperators(model, log).ok());
  const Dense right = ToDense(OperatorOf<ir::HypergraphConv>(model).right);
  ExpectDenseNear({right[2]}, {{1.0 / 3, 1.0 / 3, 0, 1.0 / 3}}, "right row of the explicit hyperedge");
}

TEST(BuildGraphOperators, RefusesUnmaterializedHypergraph) {
  StaticBuilder b(4, 1);
  b.Patch("p0", {0, 1}).Patch("p1", {2, 3}).Hypergraph("H", {}, true);
  b.HConv("hconv", "x", "H", 1, 1).Add("flat", {"hconv"}, ir::Flatten{});
  ir::Model model = b.Build();
  compiler::PassLog log;
  const Status status = compiler::BuildGraphOperators(model, log);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("layer 'hconv': hypergraph 'H' must be materialized first"), std::string::npos)
      << status.message();
}

// ---------------------------------------------------------------------------------------------
// build_graph_operators: GCN as PyG's gcn_norm, G[i][j] = d_i^-1/2 d_j^-1/2 per edge j -> i,
// d = in-degree (with the self loop when there is one).

Dense GcnG(uint32_t n, const ir::EdgeList& edges, bool self_loops) {
  StaticBuilder b(n, 1);
  b.Edges(edges).Gcn("gcn", "x", 1, 1, self_loops).Add("flat", {"gcn"}, ir::Flatten{});
  ir::Model model = b.Build();
  EXPECT_TRUE(ir::ValidateModel(model).ok());
  BuildOperators(model);
  const ir::GraphOperator& op = OperatorOf<ir::GcnConv>(model);
  EXPECT_FALSE(op.factorable);
  EXPECT_EQ(op.nodes, n);
  EXPECT_EQ(op.left.nonzeros() + op.right.nonzeros(), 0u) << "a GCN operator has no factors";
  ExpectValidCsr(op.g, n, n, "G");
  return ToDense(op.g);
}

const ir::EdgeList kPath = testing::Undirected({{0, 1}, {1, 2}});  // 0 - 1 - 2

TEST(BuildGraphOperators, GcnPathWithSelfLoops) {
  // A + I = [1 1 0; 1 1 1; 0 1 1], d = (2, 3, 2):
  //   G00 = G22 = 1/2, G11 = 1/3, G01 = G10 = G12 = G21 = 1/sqrt(2*3) = 1/sqrt6.
  const double a = 1 / std::sqrt(6.0);
  ExpectDenseNear(GcnG(3, kPath, true), {{0.5, a, 0}, {a, 1.0 / 3, a}, {0, a, 0.5}}, "G");
}

TEST(BuildGraphOperators, GcnPathWithoutSelfLoops) {
  // A = [0 1 0; 1 0 1; 0 1 0], d = (1, 2, 1): G01 = G10 = G12 = G21 = 1/sqrt2, diagonal 0.
  const double h = 1 / std::sqrt(2.0);
  ExpectDenseNear(GcnG(3, kPath, false), {{0, h, 0}, {h, 0, h}, {0, h, 0}}, "G");
}

TEST(BuildGraphOperators, GcnExplicitSelfLoop) {
  ir::EdgeList edges = kPath;
  edges.source.push_back(1), edges.target.push_back(1);
  // With self loops, a listed loop is replaced by the added one (add_remaining_self_loops):
  // the same G as the plain path.
  const double a = 1 / std::sqrt(6.0);
  ExpectDenseNear(GcnG(3, edges, true), {{0.5, a, 0}, {a, 1.0 / 3, a}, {0, a, 0.5}}, "G with loops");
  // Without, it stays: d = (1, 3, 1); G01 = G10 = G12 = G21 = 1/sqrt3, G11 = 1/3.
  const double t = 1 / std::sqrt(3.0);
  ExpectDenseNear(GcnG(3, edges, false), {{0, t, 0}, {t, 1.0 / 3, t}, {0, t, 0}}, "G without loops");
}

TEST(BuildGraphOperators, GcnDirectedAndDuplicateEdges) {
  // 0 -> 1 only, self loops: in-degrees d = (1, 2): G00 = 1, G11 = 1/2, G10 = 1/sqrt2, G01 = 0.
  ExpectDenseNear(GcnG(2, ir::EdgeList{{0}, {1}}, true), {{1, 0}, {1 / std::sqrt(2.0), 0.5}}, "directed");
  // 0 -> 1 twice and 1 -> 0 once, self loops: d = (2, 3); duplicates add up:
  //   G10 = 2/sqrt6, G01 = 1/sqrt6, G00 = 1/2, G11 = 1/3.
  const double a = 1 / std::sqrt(6.0);
  ExpectDenseNear(GcnG(2, ir::EdgeList{{0, 0, 1}, {1, 1, 0}}, true), {{0.5, a}, {2 * a, 1.0 / 3}}, "duplicates");
}

// ---------------------------------------------------------------------------------------------
// choose_propagation.

// 16 taxels in 4 patches of 4 (a partition), one hyperedge per patch; conv in -> out channels.
ir::Model PatchPartitionModel(uint32_t in, uint32_t out) {
  StaticBuilder b(16, in);
  for (uint32_t p = 0; p < 4; ++p) b.Patch("p" + std::to_string(p), {4 * p, 4 * p + 1, 4 * p + 2, 4 * p + 3});
  b.Hypergraph("A", {}, true);
  b.HConv("hconv", "x", "A", in, out).Add("flat", {"hconv"}, ir::Flatten{});
  return b.Build();
}

Status Choose(ir::Model& model, std::optional<ir::PropagationForm> form = std::nullopt,
              std::optional<bool> theta_first = std::nullopt, compiler::PropagationCostModel costs = {},
              compiler::PassLog* log_out = nullptr) {
  compiler::PassLog log;
  Status s = compiler::MaterializeHypergraphs(model, log);
  if (s.ok()) s = compiler::BuildGraphOperators(model, log);
  if (s.ok()) s = compiler::ChoosePropagation(model, costs, form, theta_first, log);
  if (log_out) *log_out = log;
  return s;
}

TEST(ChoosePropagation, FactoredForAPatchPartition) {
  ir::Model model = PatchPartitionModel(3, 2);
  compiler::PassLog log;
  const Status s = Choose(model, std::nullopt, std::nullopt, {}, &log);
  ASSERT_TRUE(s.ok()) << s.message();
  const ir::GraphOperator& op = OperatorOf<ir::HypergraphConv>(model);
  // left, right: 16 entries each; G: 4 blocks of 4 x 4 = 64 entries.
  EXPECT_EQ(op.left.nonzeros() + op.right.nonzeros(), 32u);
  EXPECT_EQ(op.g.nonzeros(), 64u);
  // Propagated channels min(3, 2) = 2; multiply-adds: X Theta^T 16*3*2 = 96; factored
  // 32*2*3 = 192; sparse 64*2*3 = 384; dense 16*16*2*1 = 512.
  const compiler::PropagationCosts costs = compiler::EstimatePropagationCosts(op, 3, 2, {});
  EXPECT_EQ(costs.channels, 2u);
  EXPECT_DOUBLE_EQ(costs.gemm, 96);
  EXPECT_DOUBLE_EQ(costs.factored, 192);
  EXPECT_DOUBLE_EQ(costs.sparse, 384);
  EXPECT_DOUBLE_EQ(costs.dense, 512);
  EXPECT_EQ(op.form, ir::PropagationForm::kFactored);
  EXPECT_TRUE(op.theta_first) << "2 out <= 3 in: Theta first propagates fewer channels";
  ASSERT_FALSE(log.empty());
  EXPECT_NE(log.back().find("hconv: factored (cost)"), std::string::npos) << log.back();
}

TEST(ChoosePropagation, ThetaAfterWhenOutputIsWider) {
  ir::Model model = PatchPartitionModel(2, 5);
  ASSERT_TRUE(Choose(model).ok());
  EXPECT_FALSE(OperatorOf<ir::HypergraphConv>(model).theta_first);
  EXPECT_EQ(OperatorOf<ir::HypergraphConv>(model).form, ir::PropagationForm::kFactored);
}

TEST(ChoosePropagation, DenseForOneHyperedgeOverFewTaxels) {
  // 4 taxels in one hyperedge: factored (4+4)*c*3 = 24c, sparse 16*c*3 = 48c, dense 16c.
  StaticBuilder b(4, 2);
  b.Hypergraph("all", {Edge({0, 1, 2, 3})}).HConv("hconv", "x", "all", 2, 2).Add("flat", {"hconv"}, ir::Flatten{});
  ir::Model model = b.Build();
  ASSERT_TRUE(Choose(model).ok());
  EXPECT_EQ(OperatorOf<ir::HypergraphConv>(model).form, ir::PropagationForm::kDense);
}

TEST(ChoosePropagation, SparseForAGcnOnALongPath) {
  // A path of 16 taxels with self loops: G has 16 + 2*15 = 46 entries; sparse 46*c*3 = 138c
  // beats dense 256c, and there is no factored form.
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (uint32_t i = 0; i + 1 < 16; ++i) pairs.push_back({i, i + 1});
  StaticBuilder b(16, 1);
  b.Edges(testing::Undirected(pairs)).Gcn("g", "x", 1, 1).Add("flat", {"g"}, ir::Flatten{});
  ir::Model model = b.Build();
  ASSERT_TRUE(Choose(model).ok());
  const ir::GraphOperator& op = OperatorOf<ir::GcnConv>(model);
  EXPECT_EQ(op.g.nonzeros(), 46u);
  EXPECT_EQ(op.form, ir::PropagationForm::kSparse);
  EXPECT_LT(compiler::EstimatePropagationCosts(op, 1, 1, {}).factored, 0) << "factored must be n/a";
}

TEST(ChoosePropagation, ForcedFormAndThetaOrderAreRespected) {
  for (auto form : {ir::PropagationForm::kSparse, ir::PropagationForm::kDense, ir::PropagationForm::kFactored}) {
    for (bool theta_first : {false, true}) {
      ir::Model model = PatchPartitionModel(3, 2);
      compiler::PassLog log;
      const Status s = Choose(model, form, theta_first, {}, &log);
      ASSERT_TRUE(s.ok()) << s.message();
      EXPECT_EQ(OperatorOf<ir::HypergraphConv>(model).form, form) << ir::PropagationFormName(form);
      EXPECT_EQ(OperatorOf<ir::HypergraphConv>(model).theta_first, theta_first);
      EXPECT_NE(log.back().find(std::string(ir::PropagationFormName(form)) + " (forced)"), std::string::npos)
          << log.back();
    }
  }
}

TEST(ChoosePropagation, ForcedFactoredOnGcnIsRefused) {
  StaticBuilder b(3, 1);
  b.Edges(kPath).Gcn("g", "x", 1, 1).Add("flat", {"g"}, ir::Flatten{});
  ir::Model model = b.Build();
  const Status s = Choose(model, ir::PropagationForm::kFactored);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("layer 'g': the factored form needs a hypergraph operator; a GCN operator has only "
                             "the sparse and dense forms"),
            std::string::npos)
      << s.message();
  // Through the pipeline, the message names the model file too.
  compiler::CompileOptions options;
  options.force_propagation = ir::PropagationForm::kFactored;
  auto compiled = compiler::CompileModel(b.Build(), options);
  ASSERT_FALSE(compiled.ok());
  EXPECT_EQ(compiled.status().message().rfind("/taxel-test/static.pbtxt: layer 'g': the factored form", 0), 0u)
      << compiled.status().message();
}

TEST(ChoosePropagation, ForcedDenseOverTheLimitIsRefused) {
  ir::Model model = PatchPartitionModel(3, 2);
  compiler::PropagationCostModel costs;
  costs.max_dense_nodes = 8;
  const Status s = Choose(model, ir::PropagationForm::kDense, std::nullopt, costs);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("layer 'hconv': a dense operator of 16 nodes is over the 8-node limit"),
            std::string::npos)
      << s.message();
  // Unforced, dense is simply not a candidate.
  ir::Model again = PatchPartitionModel(3, 2);
  ASSERT_TRUE(Choose(again, std::nullopt, std::nullopt, costs).ok());
  EXPECT_LT(compiler::EstimatePropagationCosts(OperatorOf<ir::HypergraphConv>(again), 3, 2, costs).dense, 0);
}


// before the product, naming the hypergraph.
TEST(BuildGraphOperators, HyperedgesTooLargeForAnExplicitOperatorAreRefused) {
  const uint32_t n = 9000;
  std::string taxels;
  for (uint32_t i = 0; i < n; ++i) taxels += (i ? ", " : "") + std::to_string(i);
  const std::string text =
      "ir_version: 2 name: \"big\" execution: STATIC\n"
      "sensor { name: \"s\" num_taxels: 9000 hypergraphs { name: \"all\" hyperedges { taxels: [" + taxels + "] } } }\n"
      "inputs { name: \"x\" taxels: 9000 channels: 1 kind: REAL_VALUES }\n"
      "layers { name: \"h\" input: \"x\" hypergraph_conv { hypergraph: \"all\" in_channels: 1 out_channels: 1"
      " normalization: SYMMETRIC weight { shape: [1, 1] inline { values: [1] } } } }\n"
      "layers { name: \"flat\" input: \"h\" flatten {} }\n";
  auto model = ir::ImportModelText(text, "big.pbtxt");
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto compiled = compiler::CompileModel(std::move(model).value(), {});
  ASSERT_FALSE(compiled.ok());
  EXPECT_NE(compiled.status().message().find("hypergraph 'all': its operator G could have 81000000 nonzeros, over the 67108864 limit"),
            std::string::npos)
      << compiled.status().message();
}


}  // namespace
}  // namespace taxel
