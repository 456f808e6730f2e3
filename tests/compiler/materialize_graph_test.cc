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
#include <random>
#include <set>
#include <tuple>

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
// Brute-force references: the rules' definitions, comparing every pair (O(n^2)). The compiler
// builds the same graphs on a k-d tree.

// The rules' distance, rounded as the compiler rounds it (so that ties are the same ties).
double PairDistance(const ir::Sensor& s, uint32_t a, uint32_t b) {
  const auto& p = s.positions[a];
  const auto& q = s.positions[b];
  const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// kNN as the compiler defined it before the k-d tree: each taxel's k nearest, equal distances to
// the lower index; the union of the chosen pairs, sorted.
std::set<Pair> BruteForceKnnPairs(const ir::Sensor& s, uint32_t k) {
  const uint32_t n = s.num_taxels;
  std::set<Pair> pairs;
  std::vector<std::pair<double, uint32_t>> by_distance;
  for (uint32_t i = 0; i < n; ++i) {
    by_distance.clear();
    for (uint32_t j = 0; j < n; ++j) {
      if (j != i) by_distance.push_back({PairDistance(s, i, j), j});
    }
    std::sort(by_distance.begin(), by_distance.end());
    for (uint32_t r = 0; r < k; ++r) pairs.insert({std::min(i, by_distance[r].second), std::max(i, by_distance[r].second)});
  }
  return pairs;
}

// Kruskal over all pairs in the strict order (distance, low, high): the unique tree that order
// defines, ties included.
std::set<Pair> KruskalReferencePairs(const ir::Sensor& s) {
  const uint32_t n = s.num_taxels;
  std::vector<std::tuple<double, uint32_t, uint32_t>> all;
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t j = i + 1; j < n; ++j) all.emplace_back(PairDistance(s, i, j), i, j);
  }
  std::sort(all.begin(), all.end());
  std::vector<uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::set<Pair> tree;
  for (const auto& [d, a, b] : all) {
    if (find(a) == find(b)) continue;
    parent[find(a)] = find(b);
    tree.insert({a, b});
  }
  return tree;
}

// Prim's algorithm from `root`, O(n^2), as the compiler built the MST before the k-d tree (its
// ties go to the earliest-visited end, then the lowest index): an independent minimum tree.
std::set<Pair> PrimReferencePairs(const ir::Sensor& s, uint32_t root) {
  const uint32_t n = s.num_taxels;
  constexpr uint32_t kNone = UINT32_MAX;
  std::vector<double> best(n, INFINITY);
  std::vector<uint32_t> best_from(n, kNone), visit_rank(n, kNone);
  std::set<Pair> tree;
  uint32_t current = root;
  for (uint32_t rank = 0; rank < n; ++rank) {
    visit_rank[current] = rank;
    if (rank > 0) tree.insert({std::min(best_from[current], current), std::max(best_from[current], current)});
    for (uint32_t to = 0; to < n; ++to) {
      if (visit_rank[to] != kNone) continue;
      const double d = PairDistance(s, current, to);
      if (d < best[to]) {
        best[to] = d;
        best_from[to] = current;
      }
    }
    uint32_t next = kNone;
    for (uint32_t to = 0; to < n; ++to) {
      if (visit_rank[to] != kNone) continue;
      if (next == kNone || best[to] < best[next] ||
          (best[to] == best[next] && visit_rank[best_from[to]] < visit_rank[best_from[next]])) {
        next = to;
      }
    }
    current = next;
  }
  return tree;
}

// Pairs within `radius` (inclusive) that are not in `tree`.
std::set<Pair> BruteForceRadiusPairs(const ir::Sensor& s, double radius, const std::set<Pair>& tree) {
  std::set<Pair> pairs;
  for (uint32_t i = 0; i < s.num_taxels; ++i) {
    for (uint32_t j = i + 1; j < s.num_taxels; ++j) {
      if (PairDistance(s, i, j) <= radius && !tree.count({i, j})) pairs.insert({i, j});
    }
  }
  return pairs;
}

// Layouts: uniform random in a square (distinct distances almost surely), a regular grid (many
// equal distances), a grid with every position taken several times, and far-apart clusters.
ir::Sensor RandomLayout(uint32_t n, uint32_t seed, int dims = 2) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coordinate(0.0, 10.0);
  std::vector<std::array<double, 3>> positions(n);
  for (auto& p : positions) p = {coordinate(rng), coordinate(rng), dims == 3 ? coordinate(rng) : 0.0};
  return SensorAt(positions);
}

ir::Sensor GridLayout(uint32_t side, uint32_t copies = 1) {
  std::vector<std::array<double, 3>> positions;
  for (uint32_t c = 0; c < copies; ++c) {
    for (uint32_t y = 0; y < side; ++y) {
      for (uint32_t x = 0; x < side; ++x) positions.push_back({0.5 * x, 0.5 * y, 0.0});
    }
  }
  return SensorAt(positions);
}

ir::Sensor FarClusters(uint32_t clusters, uint32_t per_cluster, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(-1.0, 1.0);
  std::vector<std::array<double, 3>> positions;
  for (uint32_t c = 0; c < clusters; ++c) {
    for (uint32_t t = 0; t < per_cluster; ++t) positions.push_back({100.0 * c + offset(rng), 37.0 * (c % 2) + offset(rng), 0.0});
  }
  return SensorAt(positions);
}

struct NamedLayout {
  std::string name;
  ir::Sensor sensor;
};

std::vector<NamedLayout> ReferenceLayouts() {
  return {{"random 2-d, 400", RandomLayout(400, 1)},
          {"random 2-d, 777", RandomLayout(777, 2)},
          {"random 3-d, 500", RandomLayout(500, 3, 3)},
          {"grid 20x20", GridLayout(20)},
          {"grid 13x13, each position 3 times", GridLayout(13, 3)},
          {"4 far-apart clusters of 100", FarClusters(4, 100, 4)}};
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
  // x = 0, 1, 3, 6: gaps 1, 2, 3; the tree is the chain 0-1, 1-2, 2-3 whatever the root.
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

// ---------------------------------------------------------------------------------------------
// The k-d tree builders against the brute-force definitions.

TEST(Knn, SameEdgesAsBruteForceOnRandomGridAndDuplicateLayouts) {
  for (const NamedLayout& layout : ReferenceLayouts()) {
    for (uint32_t k : {1u, 2u, 3u, 5u, 8u, 13u}) {
      SCOPED_TRACE(layout.name + ", k = " + std::to_string(k));
      const ir::EdgeList edges = Must(compiler::BuildKnnEdges(layout.sensor, k));
      const std::set<Pair> expected = BruteForceKnnPairs(layout.sensor, k);
      EXPECT_EQ(UndirectedPairs(edges), expected);
      // In ascending pair order, each pair as (low, high) then (high, low).
      ASSERT_EQ(edges.source.size(), 2 * expected.size());
      size_t e = 0;
      for (auto [a, b] : expected) {
        EXPECT_EQ(edges.source[e], a);
        EXPECT_EQ(edges.target[e], b);
        e += 2;
      }
    }
  }
}

TEST(Mst, SameTreeAsKruskalInTheStrictOrderAndAsLongAsPrims) {
  for (const NamedLayout& layout : ReferenceLayouts()) {
    SCOPED_TRACE(layout.name);
    const ir::Sensor& s = layout.sensor;
    const std::set<Pair> tree = UndirectedPairs(Must(compiler::BuildMstEdges(s, 0, 0.0)));
    EXPECT_EQ(tree, KruskalReferencePairs(s));
    const std::set<Pair> prim = PrimReferencePairs(s, s.num_taxels / 2);
    const double length = TotalLength(s, tree);
    EXPECT_NEAR(length, TotalLength(s, prim), 1e-9 * length);
    // Random layouts have distinct distances (almost surely): then every minimum tree is this one.
    if (layout.name.rfind("random", 0) == 0) {
      EXPECT_EQ(tree, prim);
    }
  }
}

TEST(Mst, RootDoesNotChangeTheTree) {
  const ir::Sensor s = GridLayout(9);  // ties everywhere: Prim's tree would depend on the root
  const ir::EdgeList from_0 = Must(compiler::BuildMstEdges(s, 0, 0.0));
  const ir::EdgeList from_40 = Must(compiler::BuildMstEdges(s, 40, 0.0));
  EXPECT_EQ(from_0.source, from_40.source);
  EXPECT_EQ(from_0.target, from_40.target);
}

TEST(Mst, RadiusAddsTheSamePairsAsBruteForce) {
  for (const NamedLayout& layout : ReferenceLayouts()) {
    SCOPED_TRACE(layout.name);
    const std::set<Pair> tree = KruskalReferencePairs(layout.sensor);
    for (double radius : {0.5, 0.75, 1.3}) {  // 0.5 is the grids' spacing: ties on the boundary
      std::set<Pair> expected = BruteForceRadiusPairs(layout.sensor, radius, tree);
      expected.insert(tree.begin(), tree.end());
      EXPECT_EQ(UndirectedPairs(Must(compiler::BuildMstEdges(layout.sensor, 0, radius))), expected)
          << "radius " << radius;
    }
  }
}

// No size bound of their own: 20,000 taxels at x = 0, 1, 2, ... (past the 16,384 that the
// pairwise builders allowed). kNN with k = 2 joins each taxel to both neighbours, except the
// ends, which reach two to one side: pairs (i, i + 1), plus (0, 2) and (n - 3, n - 1). The MST is
// the chain (i, i + 1).
TEST(GraphRules, LargeLayoutsBuildByRule) {
  const uint32_t n = 20000;
  std::vector<double> xs(n);
  std::iota(xs.begin(), xs.end(), 0.0);
  const ir::Sensor line = OnALine(xs);
  std::set<Pair> chain;
  for (uint32_t i = 0; i + 1 < n; ++i) chain.insert({i, i + 1});
  std::set<Pair> knn = chain;
  knn.insert({0, 2});
  knn.insert({n - 3, n - 1});
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildKnnEdges(line, 2))), knn);
  EXPECT_EQ(UndirectedPairs(Must(compiler::BuildMstEdges(line, 0, 0.0))), chain);
}

TEST(GraphRules, RadiusThatJoinsNearlyEveryPairIsRefused) {
  // 3000 taxels give 4.5 million pairs, past the limit of 2^22 (a radius of 1e9 on 20,000 taxels
  // once exhausted 4 GB).
  std::vector<double> some(3000);
  std::iota(some.begin(), some.end(), 0.0);
  auto dense = compiler::BuildMstEdges(OnALine(some), 0, 1e9);
  ASSERT_FALSE(dense.ok());
  EXPECT_EQ(dense.status().message(),
            "mst: radius 1000000000.000000 joins more than 4194304 pairs of taxels (the limit); expected a radius of "
            "about the taxel spacing");
  // Just inside the limit still builds.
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
// sort, so its tree may differ from the rule's deterministic one (both have the same total length):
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
    // Possible with the shipped NeuTouch layout: the trees may differ in tied edges.
    std::vector<Pair> diff;
    std::set_symmetric_difference(tree.begin(), tree.end(), reference.begin(), reference.end(),
                                  std::back_inserter(diff));
    std::cout << "[   NOTE   ] the rule's tree and the reference tree differ in " << diff.size()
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
