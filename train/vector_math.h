// Small loops the layers share, written with GCC vector extensions so that they vectorize on any
// x86 level while keeping one fixed floating-point order (the build does not let the compiler
// reassociate): a dot product is one 16-lane accumulator over the chunks, a fixed pairwise tree
// over the lanes, then the scalar tail. Dot4 computes four such dots at once, bit-identical to
// four calls of Dot, so that results never depend on how inputs were grouped.
#pragma once

#include <cstdint>
#include <cstring>

namespace taxel::train {

typedef float Float16 __attribute__((vector_size(64)));

inline Float16 Load16(const float* p) {
  Float16 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline float SumLanes(Float16 sum) {
  typedef int Index16 __attribute__((vector_size(64)));
  sum += __builtin_shuffle(sum, Index16{8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7});
  sum += __builtin_shuffle(sum, Index16{4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3});
  sum += __builtin_shuffle(sum, Index16{2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1});
  sum += __builtin_shuffle(sum, Index16{1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0});
  return sum[0];
}

inline float Dot(const float* a, const float* b, uint32_t n) {
  Float16 acc = {};
  uint32_t i = 0;
  for (; i + 16 <= n; i += 16) acc += Load16(a + i) * Load16(b + i);
  float total = SumLanes(acc);
  for (; i < n; ++i) total += a[i] * b[i];
  return total;
}

// out[k] = Dot(a, b[k], n) for k < 4, as four independent chains.
inline void Dot4(const float* a, const float* const b[4], uint32_t n, float out[4]) {
  Float16 acc0 = {}, acc1 = {}, acc2 = {}, acc3 = {};
  uint32_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const Float16 x = Load16(a + i);
    acc0 += x * Load16(b[0] + i);
    acc1 += x * Load16(b[1] + i);
    acc2 += x * Load16(b[2] + i);
    acc3 += x * Load16(b[3] + i);
  }
  out[0] = SumLanes(acc0), out[1] = SumLanes(acc1), out[2] = SumLanes(acc2), out[3] = SumLanes(acc3);
  for (uint32_t k = 0; k < 4; ++k) {
    for (uint32_t j = i; j < n; ++j) out[k] += a[j] * b[k][j];
  }
}

}  // namespace taxel::train
