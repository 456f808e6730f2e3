// Exact geometric neighbour queries on taxel positions, on a nanoflann k-d tree: what the knn and
// mst graph rules are built from. Internal to the compiler (nanoflann stays out of public headers).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

namespace taxel::compiler {

using Positions = std::vector<std::array<double, 3>>;
using TaxelPair = std::pair<uint32_t, uint32_t>;  // (lower index, higher index)

// The Euclidean distance the graph rules compare (as a double, square root included): the
// builders and their test references all use this one function, so ties are ties for all of them.
double TaxelDistance(const std::array<double, 3>& a, const std::array<double, 3>& b);

// A k-d tree over a set of positions (which must outlive it).
class TaxelTree {
 public:
  explicit TaxelTree(const Positions& positions);
  ~TaxelTree();
  TaxelTree(const TaxelTree&) = delete;
  TaxelTree& operator=(const TaxelTree&) = delete;

  // For each taxel i, the k other taxels nearest to it, nearest first, equal distances in
  // ascending index: row i is the result's [i * k, i * k + k). Needs k < the number of taxels.
  std::vector<uint32_t> NearestNeighbours(uint32_t k) const;

  // The taxels j > i with TaxelDistance(i, j) <= radius, ascending, into `out` (cleared first).
  void WithinRadius(uint32_t i, double radius, std::vector<uint32_t>& out) const;

  // The Euclidean minimum spanning tree under the strict order (distance, lower index, higher
  // index) on pairs: unique, so it depends neither on a root nor on the order of the taxels.
  // n - 1 pairs, sorted.
  std::vector<TaxelPair> MinimumSpanningTree() const;

 private:
  struct Index;
  const Positions& positions_;
  std::unique_ptr<Index> index_;
};

}  // namespace taxel::compiler
