// The one sparse propagation kernel set: Y = M X for a CSR matrix M and a row-major dense X
// [cols][width], used by the executor's graph convolutions and by the trainers' TAGConv and
// hypergraph/GCN layers. Header-only, so that each library compiles it under its own
// floating-point contraction setting (the executor matches PyTorch's rounding exactly; training
// may fuse multiply-adds): the operations and their order are the same everywhere, row by row,
// each row's entries in column order.
#pragma once

#include <cstddef>
#include <cstdint>

#include "plan/plan.h"

namespace taxel::kernels {

// y[r][c] = sum over row r of m: value * x[column][c], for a width known at compile time (the
// inner loop unrolled and kept in registers).
template <uint32_t kWidth>
inline void CsrTimesDenseFixed(const plan::CsrMatrix& m, const float* __restrict x, float* __restrict y) {
  for (uint32_t r = 0; r < m.rows; ++r) {
    float out[kWidth] = {};
    for (uint32_t e = m.row_begin[r]; e < m.row_begin[r + 1]; ++e) {
      const float w = m.value[e];
      const float* in = x + size_t{m.column[e]} * kWidth;
      for (uint32_t c = 0; c < kWidth; ++c) out[c] += w * in[c];
    }
    for (uint32_t c = 0; c < kWidth; ++c) y[size_t{r} * kWidth + c] = out[c];
  }
}

// y[r][c] += sum over row r of m: value * x[column][c].
inline void CsrTimesDenseAdd(const plan::CsrMatrix& m, const float* __restrict x, uint32_t width,
                             float* __restrict y) {
  const uint32_t* begin = m.row_begin.data();
  const uint32_t* column = m.column.data();
  const float* value = m.value.data();
  for (uint32_t r = 0; r < m.rows; ++r) {
    float* __restrict yr = y + size_t{r} * width;
    for (uint32_t e = begin[r]; e < begin[r + 1]; ++e) {
      const float w = value[e];
      const float* __restrict xr = x + size_t{column[e]} * width;
      for (uint32_t c = 0; c < width; ++c) yr[c] += w * xr[c];
    }
  }
}

// y = M x: y[r][c] = sum over row r of m: value * x[column][c].
inline void CsrTimesDense(const plan::CsrMatrix& m, const float* __restrict x, uint32_t width, float* __restrict y) {
  if (width == 1) return CsrTimesDenseFixed<1>(m, x, y);
  if (width == 2) return CsrTimesDenseFixed<2>(m, x, y);  // the EvTouch models' input channels
  for (size_t i = 0; i < size_t{m.rows} * width; ++i) y[i] = 0.f;
  CsrTimesDenseAdd(m, x, width, y);
}

}  // namespace taxel::kernels
