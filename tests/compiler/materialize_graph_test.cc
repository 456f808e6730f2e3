// materialize_graph: a knn or mst rule becomes the explicit, symmetric edge list it describes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>

#include "compiler/passes.h"
#include "tests/test_models.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

using Pair = std::pair<uint32_t, uint32_t>;
using testing::Must;

ir::Sensor SensorAt(const std::vector<std::array<double, 3>>& positions, ir::GraphSpec graph = {}) {
  ir::Sensor s;
  s.name = "test";
  s.num_taxels = static_cast<uint32_t>(positions.size());
  s.position_dims = 2;
  s.positions = positions;
  s.graph = std::move(graph);
  return s;
}

ir::Sensor OnALine(const std::vector<double>& xs) {
  std::vector<std::array<double, 3>> positions;
  for (double x : xs) positions.push_back({x, 0.0, 0.0});
  return SensorAt(positions);
}

// The small test network on `sensor`'s taxels and graph.
ir::Model NetworkOn(const ir::Sensor& sensor) {
  testing::SmallNetwork net;
  net.taxels = sensor.num_taxels;
  ir::Model model = net.Build();
  model.sensor = sensor;
  return model;
}

// The undirected pairs (low, high) of an edge list, checking that it is symmetric and has no
// duplicate edges and no self loops.
std::set<Pair> UndirectedPairs(const ir::EdgeList& edges) {
  EXPECT_EQ(edges.source.size(), edges.target.size());
  std::set<Pair> directed, pairs;
  for (size_t e = 0; e < edges.source.size(); ++e) {
    const uint32_t a = edges.source[e], b = edges.target[e];
    EXPECT_NE(a, b) << "self loop at taxel " << a;
    EXPECT_TRUE(directed.insert({a, b}).second) << "duplicate edge " << a << " -> " << b;
    pairs.insert({std::min(a, b), std::max(a, b)});
  }
  for (auto [a, b] : directed) EXPECT_TRUE(directed.count({b, a})) << a << " -> " << b << " has no reverse";
  return pairs;
}

double Distance(const ir::Sensor& s, Pair p) {
  const auto& a = s.positions[p.first];
  const auto& b = s.positions[p.second];
  return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
}

double TotalLength(const ir::Sensor& s, const std::set<Pair>& pairs) {
  double total = 0;
  for (const Pair& p : pairs) total += Distance(s, p);
  return total;
}

bool Connected(uint32_t n, const std::set<Pair>& pairs) {
  std::vector<uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (auto [a, b] : pairs) parent[find(a)] = find(b);
  for (uint32_t i = 0; i < n; ++i) {
    if (find(i) != find(0)) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// The NeuTouch sensor from shared/sensors/neutouch.json.

struct NeuTouch {
  ir::Sensor sensor;
  ir::EdgeList mst_reference;
};

std::string NeuTouchPath() { return testing::SharedDir() + "/sensors/neutouch.json"; }

NeuTouch LoadNeuTouch() {
  std::ifstream file(NeuTouchPath());
  const nlohmann::json j = nlohmann::json::parse(file);
  std::vector<std::array<double, 3>> positions;
  for (const auto& p : j.at("positions_2d")) positions.push_back({p.at(0).get<double>(), p.at(1).get<double>(), 0.0});
  NeuTouch n{SensorAt(positions), {}};
  const auto& edges = j.at("mst_edges_reference").at("edge_index");
  n.mst_reference.source = edges.at(0).get<std::vector<uint32_t>>();
  n.mst_reference.target = edges.at(1).get<std::vector<uint32_t>>();
  return n;
}

// ---------------------------------------------------------------------------------------------
// kNN on five points on a line, x = 0, 0.5, 3, 5.5, 6 (worked by hand).

const std::vector<double> kLine = {0.0, 0.5, 3.0, 5.5, 6.0};

TEST(Knn, OneNearestNeighbourOnALine) {
  // 0 -> 1 (0.5), 1 -> 0 (0.5), 2 -> 1 (2.5, tied with 3 at 2.5: the lower index wins),
  // 3 -> 4 (0.5), 4 -> 3 (0.5). Without the tie rule 2 -> 3 would be as valid.
  const ir::EdgeList edges = Must(compiler::BuildKnnEdges(OnALine(kLine), 1));
  EXPECT_EQ(UndirectedPairs(edges), (std::set<Pair>{{0, 1}, {1, 2}, {3, 4}}));
  EXPECT_EQ(edges.source.size(), 6u);
}

TEST(Knn, TwoNearestNeighboursOnALine) {
  // 0: 1, 2.  1: 0, 2.  2: 1, 3 (tie 2.5/2.5).  3: 4, 2.  4: 3, 2 (distance 3 vs 6).
  const ir::EdgeList edges = Must(compiler::BuildKnnEdges(OnALine(kLine), 2));
  EXPECT_EQ(UndirectedPairs(edges), (std::set<Pair>{{0, 1}, {0, 2}, {1, 2}, {2, 3}, {2, 4}, {3, 4}}));
  EXPECT_EQ(edges.source.size(), 12u);
}

TEST(Knn, TiesBrokenByLowerIndexInTwoDimensions) {
  // Taxel 0 at the centre of a diamond 1 (1,0), 2 (0,1), 3 (-1,0), 4 (0,-1); k = 2.
  // 0: all four at 1 -> 1, 2.  Each outer taxel: 0 (at 1), then its two neighbours at sqrt 2,
  // tied -> the lower: 1 -> 2, 2 -> 1, 3 -> 2, 4 -> 1. So 3-4 is never chosen (3 and 4 both
  // lose their ties) and 0-3, 0-4 come only from 3 and 4 themselves.
  const ir::Sensor s = SensorAt({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}});
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildKnnEdges(s, 2))),
            (std::set<Pair>{{0, 1}, {0, 2}, {0, 3}, {0, 4}, {1, 2}, {2, 3}, {1, 4}}));
}

// ---------------------------------------------------------------------------------------------
// MST.

TEST(Mst, ChainOnALine) {
  // x = 0, 1, 3, 6: gaps 1, 2, 3; from root 2 Prim takes 2-1 (2), 1-0 (1), 2-3 (3).
  const ir::Sensor s = OnALine({0, 1, 3, 6});
  const std::set<Pair> pairs = UndirectedPairs(Must(compiler::BuildMstEdges(s, 2, 0.0)));
  EXPECT_EQ(pairs, (std::set<Pair>{{0, 1}, {1, 2}, {2, 3}}));
}

TEST(Mst, RadiusAddsExactlyThePairsWithinIt) {
  // x = 0, 1, 3, 6. Pair distances: 01=1 12=2 02=3 23=3 13=5 03=6. The tree is 01, 12, 23;
  // radius 3 (inclusive) adds 02 only; 13 and 03 are farther.
  const ir::Sensor s = OnALine({0, 1, 3, 6});
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildMstEdges(s, 0, 3.0))),
            (std::set<Pair>{{0, 1}, {1, 2}, {2, 3}, {0, 2}}));
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildMstEdges(s, 0, 2.999))),
            (std::set<Pair>{{0, 1}, {1, 2}, {2, 3}}));
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildMstEdges(s, 0, 5.0))),
            (std::set<Pair>{{0, 1}, {1, 2}, {2, 3}, {0, 2}, {1, 3}}));
}

TEST(Mst, NeuTouchFromRoot20IsAMinimumSpanningTree) {
  TAXEL_SKIP_UNLESS_EXISTS(NeuTouchPath());
  const NeuTouch neutouch = LoadNeuTouch();
  ASSERT_EQ(neutouch.sensor.num_taxels, 39u);
  const ir::EdgeList edges = Must(compiler::BuildMstEdges(neutouch.sensor, 20, 0.0));
  EXPECT_EQ(edges.source.size(), 76u);
  const std::set<Pair> tree = UndirectedPairs(edges);
  EXPECT_EQ(tree.size(), 38u);
  EXPECT_TRUE(Connected(39, tree));
  const std::set<Pair> reference = UndirectedPairs(neutouch.mst_reference);
  ASSERT_EQ(reference.size(), 38u);
  EXPECT_NEAR(TotalLength(neutouch.sensor, tree), TotalLength(neutouch.sensor, reference), 1e-9);
}

TEST(Mst, Deterministic) {
  TAXEL_SKIP_UNLESS_EXISTS(NeuTouchPath());
  const NeuTouch neutouch = LoadNeuTouch();
  const ir::EdgeList a = Must(compiler::BuildMstEdges(neutouch.sensor, 20, 0.0));
  const ir::EdgeList b = Must(compiler::BuildMstEdges(neutouch.sensor, 20, 0.0));
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.target, b.target);
}

// ---------------------------------------------------------------------------------------------
// The pass on the IR.

// Bounds on the rule builders, which compare every pair of taxels.
TEST(GraphRules, SizesThatWouldExhaustTimeOrMemoryAreRefused) {
  std::vector<double> xs(16385);
  std::iota(xs.begin(), xs.end(), 0.0);
  const ir::Sensor large = OnALine(xs);
  auto knn = compiler::BuildKnnEdges(large, 3);
  ASSERT_FALSE(knn.ok());
  EXPECT_EQ(knn.status().message(),
            "knn: expected at most 16384 taxels for a graph built by rule (the builder compares every pair), found "
            "16385; give the sensor an edge list instead");
  auto mst = compiler::BuildMstEdges(large, 0, 0.0);
  ASSERT_FALSE(mst.ok());
  EXPECT_NE(mst.status().message().find("mst: expected at most 16384 taxels"), std::string::npos);
  // A radius that joins (nearly) every pair: 3000 taxels give 4.5 million pairs, past the limit
  // of 2^22 (a radius of 1e9 on 20,000 taxels once exhausted 4 GB).
  std::vector<double> some(3000);
  std::iota(some.begin(), some.end(), 0.0);
  auto dense = compiler::BuildMstEdges(OnALine(some), 0, 1e9);
  ASSERT_FALSE(dense.ok());
  EXPECT_EQ(dense.status().message(),
            "mst: radius 1000000000.000000 joins more than 4194304 pairs of taxels (the limit); expected a radius of "
            "about the taxel spacing");
  // Just inside both limits still builds.
  EXPECT_TRUE(compiler::BuildMstEdges(OnALine(some), 0, 1.5).ok());
}

TEST(MaterializeGraphPass, ReplacesAKnnRuleByItsEdgeList) {
  ir::Sensor sensor = OnALine(kLine);
  sensor.graph = ir::KnnRule{2};
  ir::Model model = NetworkOn(sensor);
  testing::Compile(model);  // the whole pipeline accepts it
  const ir::EdgeList expected = Must(compiler::BuildKnnEdges(model.sensor, 2));

  compiler::PassLog log;
  ASSERT_TRUE(compiler::MaterializeGraph(model, log).ok());
  const auto* edges = std::get_if<ir::EdgeList>(&model.sensor.graph);
  ASSERT_NE(edges, nullptr) << "the rule is still there";
  EXPECT_EQ(edges->source, expected.source);
  EXPECT_EQ(edges->target, expected.target);
  UndirectedPairs(*edges);
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("knn k=2"), std::string::npos) << log[0];
  EXPECT_NE(log[0].find("12 directed edges"), std::string::npos) << log[0];
}

TEST(MaterializeGraphPass, ReplacesAnMstRuleAndKeepsAnEdgeList) {
  ir::Sensor sensor = OnALine({0, 1, 3, 6});
  sensor.graph = ir::MstRule{2, 0.0};
  ir::Model model = NetworkOn(sensor);
  compiler::PassLog log;
  ASSERT_TRUE(compiler::MaterializeGraph(model, log).ok());
  ASSERT_TRUE(std::holds_alternative<ir::EdgeList>(model.sensor.graph));
  EXPECT_EQ(UndirectedPairs(std::get<ir::EdgeList>(model.sensor.graph)), (std::set<Pair>{{0, 1}, {1, 2}, {2, 3}}));
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("mst from taxel 2"), std::string::npos) << log[0];

  // An explicit list (directed, even with a self loop) is the author's and is left exactly as is.
  const ir::EdgeList authored{{0, 1, 2}, {1, 1, 0}};
  model.sensor.graph = authored;
  log.clear();
  ASSERT_TRUE(compiler::MaterializeGraph(model, log).ok());
  EXPECT_EQ(std::get<ir::EdgeList>(model.sensor.graph).source, authored.source);
  EXPECT_EQ(std::get<ir::EdgeList>(model.sensor.graph).target, authored.target);
  EXPECT_TRUE(log.empty());
}

// A NeuTouch network whose sensor uses `mst { root: 20 }`, against the same network on the
// reference edge list. The reference broke ties between equally long edges with an unstable
// sort, so its tree may differ from Prim's deterministic one (both have the same total length):
// outputs are compared only when the two trees are the same; otherwise both must compile.
TEST(MaterializeGraphPass, MstRuleAgainstTheReferenceEdgeList) {
  TAXEL_SKIP_UNLESS_EXISTS(NeuTouchPath());
  const NeuTouch neutouch = LoadNeuTouch();
  ir::Model with_rule = NetworkOn(neutouch.sensor);
  with_rule.sensor.graph = ir::MstRule{20, 0.0};
  ir::Model with_list = with_rule;
  with_list.sensor.graph = neutouch.mst_reference;

  const compiler::CompileResult from_rule = testing::Compile(with_rule);
  const compiler::CompileResult from_list = testing::Compile(with_list);
  const std::set<Pair> tree = UndirectedPairs(std::get<ir::EdgeList>(from_rule.optimized.sensor.graph));
  const std::set<Pair> reference = UndirectedPairs(neutouch.mst_reference);
  if (tree != reference) {
    // Expected with the shipped NeuTouch layout: Prim's tree differs in a couple of tied edges.
    std::vector<Pair> diff;
    std::set_symmetric_difference(tree.begin(), tree.end(), reference.begin(), reference.end(),
                                  std::back_inserter(diff));
    std::cout << "[   NOTE   ] Prim's tree and the reference tree differ in " << diff.size()
              << " edges (ties broken differently); both compiled, outputs not compared\n";
    EXPECT_NEAR(TotalLength(neutouch.sensor, tree), TotalLength(neutouch.sensor, reference), 1e-9);
    return;
  }
  auto a = Must(executor::Executor::Create(from_rule.plan));
  auto b = Must(executor::Executor::Create(from_list.plan));
  const std::vector<float> input = testing::RandomInput(a.plan().inputs[0], 3, 11);
  EXPECT_EQ(testing::RunTraced(a, input, 3).scores, testing::RunTraced(b, input, 3).scores);
}

}  // namespace
}  // namespace taxel
