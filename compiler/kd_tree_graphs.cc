#include "compiler/kd_tree_graphs.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>

#include <nanoflann.hpp>

namespace taxel::compiler {

double TaxelDistance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

namespace {

constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
constexpr double kInfinity = std::numeric_limits<double>::infinity();

// The tree prunes on its own squared distances, accumulated per axis in another order than
// TaxelDistance; the bound it is given is widened by far more than that rounding, so no point at
// TaxelDistance <= d is ever pruned (the exact comparison happens on TaxelDistance afterwards).
// The smallest denormal keeps a bound of 0 (duplicate positions) open: the tree tests dist < bound.
double SearchBound(double distance) {
  return distance * distance * (1.0 + 1e-9) + std::numeric_limits<double>::denorm_min();
}

struct PositionsAdaptor {
  const Positions& positions;
  size_t kdtree_get_point_count() const { return positions.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return positions[i][dim]; }
  template <typename Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PositionsAdaptor>,
                                                   PositionsAdaptor, 3, uint32_t>;

// nanoflann's own k-nearest set breaks ties by the order it meets points in; this one keeps the
// k best by (TaxelDistance, index), as the brute-force definition of the rule does.
class NearestWithTies {
 public:
  NearestWithTies(const Positions& positions, uint32_t self, uint32_t k,
                  std::vector<std::pair<double, uint32_t>>& best)
      : positions_(positions), self_(self), k_(k), best_(best) {
    best_.clear();
  }
  size_t size() const { return best_.size(); }
  bool full() const { return best_.size() == k_; }
  double worstDist() const { return full() ? SearchBound(best_.back().first) : kInfinity; }
  bool addPoint(double /*squared*/, uint32_t j) {
    if (j == self_) return true;
    const std::pair<double, uint32_t> candidate{TaxelDistance(positions_[self_], positions_[j]), j};
    if (full() && !(candidate < best_.back())) return true;
    best_.insert(std::upper_bound(best_.begin(), best_.end(), candidate), candidate);
    if (best_.size() > k_) best_.pop_back();
    return true;
  }

 private:
  const Positions& positions_;
  uint32_t self_, k_;
  std::vector<std::pair<double, uint32_t>>& best_;
};

// A candidate tree edge; the strict order on edges makes the minimum spanning tree unique.
struct Edge {
  double distance = kInfinity;
  uint32_t low = kNone, high = kNone;
  bool operator<(const Edge& o) const { return std::tie(distance, low, high) < std::tie(o.distance, o.low, o.high); }
};

Edge EdgeBetween(const Positions& positions, uint32_t a, uint32_t b) {
  return {TaxelDistance(positions[a], positions[b]), std::min(a, b), std::max(a, b)};
}

// The nearest taxel of another component, folded into the best edge of the query's component:
// the bound is shared by all the component's taxels, so after one finds a short edge the others
// search only within it.
class NearestForeign {
 public:
  NearestForeign(const Positions& positions, const std::vector<uint32_t>& component, uint32_t self, Edge& best)
      : positions_(positions), component_(component), self_(self), own_(component[self]), best_(best) {}
  size_t size() const { return 0; }
  bool full() const { return true; }
  double worstDist() const { return SearchBound(best_.distance); }
  bool addPoint(double /*squared*/, uint32_t j) {
    if (component_[j] == own_) return true;
    const Edge candidate = EdgeBetween(positions_, self_, j);
    if (candidate < best_) best_ = candidate;
    return true;
  }

 private:
  const Positions& positions_;
  const std::vector<uint32_t>& component_;
  uint32_t self_, own_;
  Edge& best_;
};

class DisjointSets {
 public:
  explicit DisjointSets(uint32_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  uint32_t Find(uint32_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  bool Join(uint32_t a, uint32_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return false;
    parent_[std::max(a, b)] = std::min(a, b);
    return true;
  }

 private:
  std::vector<uint32_t> parent_;
};

}  // namespace

struct TaxelTree::Index {
  explicit Index(const Positions& positions)
      : adaptor{positions}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
  PositionsAdaptor adaptor;  // before `tree`, which keeps a reference to it
  KdTree tree;
};

TaxelTree::TaxelTree(const Positions& positions) : positions_(positions), index_(std::make_unique<Index>(positions)) {}
TaxelTree::~TaxelTree() = default;

std::vector<uint32_t> TaxelTree::NearestNeighbours(uint32_t k) const {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  std::vector<uint32_t> neighbours(size_t{n} * k);
  std::vector<std::pair<double, uint32_t>> best;
  best.reserve(k + 1);
  for (uint32_t i = 0; i < n; ++i) {
    NearestWithTies result(positions_, i, k, best);
    index_->tree.findNeighbors(result, positions_[i].data(), nanoflann::SearchParams(0, 0.0f, false));
    for (uint32_t r = 0; r < k; ++r) neighbours[size_t{i} * k + r] = best[r].second;
  }
  return neighbours;
}

void TaxelTree::WithinRadius(uint32_t i, double radius, std::vector<uint32_t>& out) const {
  out.clear();
  std::vector<std::pair<uint32_t, double>> found;
  index_->tree.radiusSearch(positions_[i].data(), SearchBound(radius), found, nanoflann::SearchParams(0, 0.0f, false));
  for (const auto& [j, squared] : found) {
    if (j > i && TaxelDistance(positions_[i], positions_[j]) <= radius) out.push_back(j);
  }
  std::sort(out.begin(), out.end());
}

// Boruvka's algorithm: each round every component takes its shortest outgoing edge, so the
// number of components at least halves and there are O(log n) rounds. A taxel's outgoing edge
// comes from its own k nearest neighbours when one of them lies in another component (they are
// a prefix of its sorted candidates); the tree is searched only for a taxel whose neighbours are
// all its own and whose k-th neighbour is nearer than its component's best edge so far. On a
// skin-like layout that is a thin boundary, so a round costs O(n log n). The bad case is a few
// large clusters far apart (farther than their own size): every taxel of a cluster then searches
// a ball holding its whole cluster, O(m^2) for a cluster of m taxels.
std::vector<TaxelPair> TaxelTree::MinimumSpanningTree() const {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  std::vector<TaxelPair> tree;
  if (n < 2) return tree;
  const uint32_t k = std::min<uint32_t>(8, n - 1);
  const std::vector<uint32_t> neighbours = NearestNeighbours(k);
  std::vector<double> kth_distance(n);
  for (uint32_t i = 0; i < n; ++i) {
    kth_distance[i] = TaxelDistance(positions_[i], positions_[neighbours[size_t{i} * k + k - 1]]);
  }
  DisjointSets sets(n);
  std::vector<uint32_t> component(n), to_search;
  std::vector<Edge> best(n);  // by component (its lowest taxel)
  tree.reserve(n - 1);
  while (tree.size() < n - 1) {
    for (uint32_t i = 0; i < n; ++i) component[i] = sets.Find(i);
    std::fill(best.begin(), best.end(), Edge{});
    to_search.clear();
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t* row = &neighbours[size_t{i} * k];
      const uint32_t* foreign = std::find_if(row, row + k, [&](uint32_t j) { return component[j] != component[i]; });
      if (foreign == row + k) {
        to_search.push_back(i);
        continue;
      }
      const Edge candidate = EdgeBetween(positions_, i, *foreign);
      if (candidate < best[component[i]]) best[component[i]] = candidate;
    }
    for (uint32_t i : to_search) {
      Edge& component_best = best[component[i]];
      // Every edge out of i is at least as long as its k-th neighbour: past the best, skip it.
      if (component_best.distance < kth_distance[i]) continue;
      NearestForeign result(positions_, component, i, component_best);
      index_->tree.findNeighbors(result, positions_[i].data(), nanoflann::SearchParams(0, 0.0f, false));
    }
    for (uint32_t c = 0; c < n; ++c) {
      if (component[c] != c || best[c].low == kNone) continue;
      // Two components may pick the same edge; the strict order rules out any other cycle.
      if (sets.Join(best[c].low, best[c].high)) tree.push_back({best[c].low, best[c].high});
    }
  }
  std::sort(tree.begin(), tree.end());
  return tree;
}

}  // namespace taxel::compiler
