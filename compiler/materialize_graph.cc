#include <algorithm>
#include <utility>

#include "compiler/kd_tree_graphs.h"
#include "compiler/passes.h"

namespace taxel::compiler {
namespace {

// Undirected pairs (low, high) to a symmetric directed edge list, in pair order.
ir::EdgeList ToDirected(const std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
  ir::EdgeList edges;
  edges.source.reserve(2 * pairs.size());
  edges.target.reserve(2 * pairs.size());
  for (auto [a, b] : pairs) {
    edges.source.push_back(a);
    edges.target.push_back(b);
    edges.source.push_back(b);
    edges.target.push_back(a);
  }
  return edges;
}

// Edges a radius may add to an MST: beyond this the "graph" is nearly complete.
constexpr size_t kMaxRadiusPairs = size_t{1} << 22;

}  // namespace

// The rules are defined by brute force (every pair compared; tests/compiler keeps that
// definition as the reference); the k-d tree answers the same questions in O(n log n) on a
// skin, so a rule graph has no size bound of its own beyond the taxel limit.
Expected<ir::EdgeList> BuildKnnEdges(const ir::Sensor& sensor, uint32_t k) {
  const uint32_t n = sensor.num_taxels;
  if (k == 0 || k >= n || sensor.positions.size() != n) {
    return Status::Error("knn: expected 1 <= k < " + std::to_string(n) + " and a position per taxel");
  }
  const std::vector<uint32_t> neighbours = TaxelTree(sensor.positions).NearestNeighbours(k);
  std::vector<TaxelPair> pairs;
  pairs.reserve(neighbours.size());
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t r = 0; r < k; ++r) {
      const uint32_t j = neighbours[size_t{i} * k + r];
      pairs.push_back({std::min(i, j), std::max(i, j)});
    }
  }
  // Sorted and once each: a pair chosen from both ends is one undirected edge.
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return ToDirected(pairs);
}

// The unique tree under the order (distance, lower index, higher index); `root` no longer picks
// among tied trees (any tie-break gives the same total length) and is only range-checked.
Expected<ir::EdgeList> BuildMstEdges(const ir::Sensor& sensor, uint32_t root, double radius) {
  const uint32_t n = sensor.num_taxels;
  if (root >= n || sensor.positions.size() != n) {
    return Status::Error("mst: expected a root below " + std::to_string(n) + " and a position per taxel");
  }
  const TaxelTree kd_tree(sensor.positions);
  std::vector<TaxelPair> tree = kd_tree.MinimumSpanningTree();
  if (radius > 0.0) {
    const size_t tree_size = tree.size();  // tree[0, tree_size) is sorted: searched for each pair
    std::vector<uint32_t> near;
    for (uint32_t i = 0; i < n; ++i) {
      kd_tree.WithinRadius(i, radius, near);
      for (uint32_t j : near) {
        if (std::binary_search(tree.begin(), tree.begin() + tree_size, TaxelPair{i, j})) continue;
        if (tree.size() - tree_size == kMaxRadiusPairs) {
          return Status::Error("mst: radius " + std::to_string(radius) + " joins more than " +
                               std::to_string(kMaxRadiusPairs) + " pairs of taxels (the limit); expected a "
                               "radius of about the taxel spacing");
        }
        tree.push_back({i, j});
      }
    }
  }
  return ToDirected(tree);
}

namespace {

// A rule graph to its edge list, in place; an edge list (or no graph) stays as it is.
Status MaterializeOne(const ir::Sensor& sensor, ir::GraphSpec& graph, const std::string& label, PassLog& log) {
  Expected<ir::EdgeList> edges = Status::Error("no graph rule");
  if (const auto* knn = std::get_if<ir::KnnRule>(&graph)) {
    edges = BuildKnnEdges(sensor, knn->k);
    log.push_back("materialize_graph: " + label + "knn k=" + std::to_string(knn->k));
  } else if (const auto* mst = std::get_if<ir::MstRule>(&graph)) {
    edges = BuildMstEdges(sensor, mst->root, mst->radius);
    log.push_back("materialize_graph: " + label + "mst from taxel " + std::to_string(mst->root));
  } else {
    return Status::Ok();
  }
  if (!edges.ok()) return edges.status();
  log.back() += ", " + std::to_string(edges->source.size()) + " directed edges";
  graph = std::move(edges).value();
  return Status::Ok();
}

}  // namespace

Status MaterializeGraph(ir::Model& model, PassLog& log) {
  ir::Sensor& sensor = model.sensor;
  TAXEL_RETURN_IF_ERROR(MaterializeOne(sensor, sensor.graph, "", log));
  for (ir::NamedGraph& named : sensor.graphs) {
    TAXEL_RETURN_IF_ERROR(MaterializeOne(sensor, named.graph, "graph '" + named.name + "': ", log));
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
