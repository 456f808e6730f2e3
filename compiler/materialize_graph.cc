#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include "compiler/passes.h"

namespace taxel::compiler {
namespace {

double Distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// Undirected pairs (low, high) to a symmetric directed edge list, in pair order.
ir::EdgeList ToDirected(const std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
  ir::EdgeList edges;
  for (auto [a, b] : pairs) {
    edges.source.push_back(a);
    edges.target.push_back(b);
    edges.source.push_back(b);
    edges.target.push_back(a);
  }
  return edges;
}

// The rule builders compare every pair of taxels (O(n^2) time); bounded so that a compile
// finishes within seconds. An edge list of any size is taken as given.
constexpr uint32_t kMaxRuleTaxels = 16384;
// Edges a radius may add to an MST: beyond this the "graph" is nearly complete.
constexpr size_t kMaxRadiusPairs = size_t{1} << 22;

Status CheckRuleSize(const char* rule, uint32_t n) {
  if (n <= kMaxRuleTaxels) return Status::Ok();
  return Status::Error(std::string(rule) + ": expected at most " + std::to_string(kMaxRuleTaxels) +
                       " taxels for a graph built by rule (the builder compares every pair), found " +
                       std::to_string(n) + "; give the sensor an edge list instead");
}

}  // namespace

Expected<ir::EdgeList> BuildKnnEdges(const ir::Sensor& sensor, uint32_t k) {
  const uint32_t n = sensor.num_taxels;
  if (k == 0 || k >= n || sensor.positions.size() != n) {
    return Status::Error("knn: expected 1 <= k < " + std::to_string(n) + " and a position per taxel");
  }
  TAXEL_RETURN_IF_ERROR(CheckRuleSize("knn", n));
  std::set<std::pair<uint32_t, uint32_t>> pairs;
  std::vector<std::pair<double, uint32_t>> by_distance;
  for (uint32_t i = 0; i < n; ++i) {
    by_distance.clear();
    for (uint32_t j = 0; j < n; ++j) {
      if (j != i) by_distance.push_back({Distance(sensor.positions[i], sensor.positions[j]), j});
    }
    // Equal distances go to the lower taxel index, so the graph does not depend on sort order.
    // Only the k nearest are ordered: O(n) per taxel, not O(n log n).
    std::nth_element(by_distance.begin(), by_distance.begin() + (k - 1), by_distance.end());
    std::sort(by_distance.begin(), by_distance.begin() + k);
    for (uint32_t r = 0; r < k; ++r) {
      const uint32_t j = by_distance[r].second;
      pairs.insert({std::min(i, j), std::max(i, j)});
    }
  }
  return ToDirected({pairs.begin(), pairs.end()});
}

// Prim's algorithm from `root`, O(n^2). Among edges of equal length it takes the one whose
// visited end was visited first, then the lowest unvisited index: deterministic, and any
// tie-break gives a tree of the same total length.
Expected<ir::EdgeList> BuildMstEdges(const ir::Sensor& sensor, uint32_t root, double radius) {
  const uint32_t n = sensor.num_taxels;
  if (root >= n || sensor.positions.size() != n) {
    return Status::Error("mst: expected a root below " + std::to_string(n) + " and a position per taxel");
  }
  TAXEL_RETURN_IF_ERROR(CheckRuleSize("mst", n));
  constexpr uint32_t kNone = UINT32_MAX;
  // For each unvisited taxel: its nearest visited taxel (the earliest visited among equals).
  std::vector<double> best(n, INFINITY);
  std::vector<uint32_t> best_from(n, kNone), visit_rank(n, kNone);
  std::vector<std::pair<uint32_t, uint32_t>> tree;
  uint32_t current = root;
  for (uint32_t rank = 0; rank < n; ++rank) {
    visit_rank[current] = rank;
    if (rank > 0) tree.push_back({best_from[current], current});
    for (uint32_t to = 0; to < n; ++to) {
      if (visit_rank[to] != kNone) continue;
      const double d = Distance(sensor.positions[current], sensor.positions[to]);
      if (d < best[to]) {  // strict: an earlier-visited end keeps an equal distance
        best[to] = d;
        best_from[to] = current;
      }
    }
    uint32_t next = kNone;
    for (uint32_t to = 0; to < n; ++to) {
      if (visit_rank[to] != kNone) continue;
      if (next == kNone || best[to] < best[next] ||
          (best[to] == best[next] && visit_rank[best_from[to]] < visit_rank[best_from[next]])) {
        next = to;  // ascending `to`: the lowest index wins the remaining ties
      }
    }
    current = next;
  }
  std::set<std::pair<uint32_t, uint32_t>> in_tree;
  for (auto [a, b] : tree) in_tree.insert({std::min(a, b), std::max(a, b)});
  if (radius > 0.0) {
    for (uint32_t i = 0; i < n; ++i) {
      for (uint32_t j = i + 1; j < n; ++j) {
        if (!in_tree.count({i, j}) && Distance(sensor.positions[i], sensor.positions[j]) <= radius) {
          if (tree.size() - in_tree.size() == kMaxRadiusPairs) {
            return Status::Error("mst: radius " + std::to_string(radius) + " joins more than " +
                                 std::to_string(kMaxRadiusPairs) + " pairs of taxels (the limit); expected a "
                                 "radius of about the taxel spacing");
          }
          tree.push_back({i, j});
        }
      }
    }
  }
  return ToDirected(tree);
}

Status MaterializeGraph(ir::Model& model, PassLog& log) {
  ir::Sensor& sensor = model.sensor;
  Expected<ir::EdgeList> edges = Status::Error("no graph rule");
  if (const auto* knn = std::get_if<ir::KnnRule>(&sensor.graph)) {
    edges = BuildKnnEdges(sensor, knn->k);
    log.push_back("materialize_graph: knn k=" + std::to_string(knn->k));
  } else if (const auto* mst = std::get_if<ir::MstRule>(&sensor.graph)) {
    edges = BuildMstEdges(sensor, mst->root, mst->radius);
    log.push_back("materialize_graph: mst from taxel " + std::to_string(mst->root));
  } else {
    return Status::Ok();  // already an edge list
  }
  if (!edges.ok()) return edges.status();
  log.back() += ", " + std::to_string(edges->source.size()) + " directed edges";
  sensor.graph = std::move(edges).value();
  return Status::Ok();
}

}  // namespace taxel::compiler
