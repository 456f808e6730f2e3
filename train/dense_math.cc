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

FloatCsr ToFloatCsr(const ir::SparseMatrix& m) {
  FloatCsr out;
  out.rows = m.rows;
  out.cols = m.cols;
  out.row_begin = m.row_begin;
  out.column = m.column;
  out.value.assign(m.value.begin(), m.value.end());
  return out;
}

FloatCsr Transposed(const FloatCsr& m) {
  FloatCsr t;
  t.rows = m.cols;
  t.cols = m.rows;
  t.row_begin.assign(size_t{t.rows} + 1, 0);
  for (uint32_t c : m.column) ++t.row_begin[c + 1];
  for (uint32_t r = 0; r < t.rows; ++r) t.row_begin[r + 1] += t.row_begin[r];
  t.column.resize(m.column.size());
  t.value.resize(m.value.size());
  std::vector<uint32_t> next(t.row_begin.begin(), t.row_begin.end() - 1);
  // Rows of m in order, so each row of the transpose lists its columns ascending.
  for (uint32_t r = 0; r < m.rows; ++r) {
    for (uint32_t e = m.row_begin[r]; e < m.row_begin[r + 1]; ++e) {
      const uint32_t slot = next[m.column[e]]++;
      t.column[slot] = r;
      t.value[slot] = m.value[e];
    }
  }
  return t;
}

void SparseTimesDense(const FloatCsr& m, const float* x, uint32_t width, float* y) {
  for (uint32_t r = 0; r < m.rows; ++r) {
    float* yr = y + size_t{r} * width;
    std::fill(yr, yr + width, 0.f);
    for (uint32_t e = m.row_begin[r]; e < m.row_begin[r + 1]; ++e) {
      const float g = m.value[e];
      const float* xr = x + size_t{m.column[e]} * width;
      for (uint32_t c = 0; c < width; ++c) yr[c] += g * xr[c];
    }
  }
}

}  // namespace taxel::train
