// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "train/dense_math.h"

#include <algorithm>

namespace taxel::train {
namespace {

uint32_t Tiles(uint32_t n) { return (n + kProductTile - 1) / kProductTile; }

// C[:, tile] (+)= A * op(B)[:, tile], one Eigen product per tile of columns.
template <bool kTransposedB>
void TiledProduct(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t m, uint32_t k, uint32_t n,
                  bool accumulate) {
  ConstMatrixMap am(a, m, k);
  ParallelFor(pool, Tiles(n), [&](size_t first, size_t last) {
    for (size_t t = first; t < last; ++t) {
      const uint32_t begin = static_cast<uint32_t>(t) * kProductTile;
      const uint32_t width = std::min(kProductTile, n - begin);
      StridedMap cm(c + begin, m, width, Eigen::OuterStride<>(n));
      auto assign = [&](const auto& bm) {
        if (accumulate) {
          cm.noalias() += am * bm;
        } else {
          cm.noalias() = am * bm;
        }
      };
      if constexpr (kTransposedB) {
        assign(ConstMatrixMap(b + size_t{begin} * k, width, k).transpose());
      } else {
        assign(ConstStridedMap(b + begin, k, width, Eigen::OuterStride<>(n)));
      }
    }
  });
}

}  // namespace

void ProductABt(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t m, uint32_t k, uint32_t n,
                bool accumulate) {
  TiledProduct<true>(pool, a, b, c, m, k, n, accumulate);
}

void ProductAB(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t m, uint32_t k, uint32_t n,
               bool accumulate) {
  TiledProduct<false>(pool, a, b, c, m, k, n, accumulate);
}

void AccumulateAtB(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t k, uint32_t m, uint32_t n) {
  ConstMatrixMap bm(b, k, n);
  ParallelFor(pool, Tiles(m), [&](size_t first, size_t last) {
    for (size_t t = first; t < last; ++t) {
      const uint32_t begin = static_cast<uint32_t>(t) * kProductTile;
      const uint32_t height = std::min(kProductTile, m - begin);
      ConstStridedMap am(a + begin, k, height, Eigen::OuterStride<>(m));
      MatrixMap cm(c + size_t{begin} * n, height, n);
      cm.noalias() += am.transpose() * bm;
    }
  });
}

}  // namespace taxel::train
