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
typedef int Index16 __attribute__((vector_size(64)));

// A lane permutation of (a, b) with constant indices (16+ picks from b): GCC's and clang's
// spellings of the same exact operation.
#if defined(__clang__)
#define TAXEL_SHUFFLE16(a, b, ...) __builtin_shufflevector(a, b, __VA_ARGS__)
#else
#define TAXEL_SHUFFLE16(a, b, ...) __builtin_shuffle(a, b, Index16{__VA_ARGS__})
#endif

inline Float16 Load16(const float* p) {
  Float16 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline float SumLanes(Float16 sum) {
  sum += TAXEL_SHUFFLE16(sum, sum, 8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7);
  sum += TAXEL_SHUFFLE16(sum, sum, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3);
  sum += TAXEL_SHUFFLE16(sum, sum, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1);
  sum += TAXEL_SHUFFLE16(sum, sum, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0);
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

// SumLanes of four accumulators at once, into out[0..3]: the first two levels pair the
// accumulators up, the last two work inside groups of four lanes, so every sum is the one
// SumLanes forms.
inline void SumLanes4(Float16 acc0, Float16 acc1, Float16 acc2, Float16 acc3, float out[4]) {
#define TAXEL_LOW8 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23
#define TAXEL_HIGH8 8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31
#define TAXEL_LOW4 0, 1, 2, 3, 8, 9, 10, 11, 16, 17, 18, 19, 24, 25, 26, 27
#define TAXEL_HIGH4 4, 5, 6, 7, 12, 13, 14, 15, 20, 21, 22, 23, 28, 29, 30, 31
  const Float16 p01 = TAXEL_SHUFFLE16(acc0, acc1, TAXEL_LOW8) + TAXEL_SHUFFLE16(acc0, acc1, TAXEL_HIGH8);
  const Float16 p23 = TAXEL_SHUFFLE16(acc2, acc3, TAXEL_LOW8) + TAXEL_SHUFFLE16(acc2, acc3, TAXEL_HIGH8);
  Float16 q = TAXEL_SHUFFLE16(p01, p23, TAXEL_LOW4) + TAXEL_SHUFFLE16(p01, p23, TAXEL_HIGH4);
#undef TAXEL_LOW8
#undef TAXEL_HIGH8
#undef TAXEL_LOW4
#undef TAXEL_HIGH4
  q += TAXEL_SHUFFLE16(q, q, 2, 3, 0, 1, 6, 7, 4, 5, 10, 11, 8, 9, 14, 15, 12, 13);
  q += TAXEL_SHUFFLE16(q, q, 1, 0, 3, 2, 5, 4, 7, 6, 9, 8, 11, 10, 13, 12, 15, 14);
  out[0] = q[0], out[1] = q[4], out[2] = q[8], out[3] = q[12];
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
  SumLanes4(acc0, acc1, acc2, acc3, out);
  for (uint32_t k = 0; k < 4; ++k) {
    for (uint32_t j = i; j < n; ++j) out[k] += a[j] * b[k][j];
  }
}

// Dot4 for n = 16 * kChunks + tail with the chunks of `a` already in registers (loaded once for
// many calls) and the chunk loop unrolled: the same bits as Dot4.
template <uint32_t kChunks>
inline void Dot4Loaded(const Float16 (&a_chunks)[kChunks], const float* a, const float* const b[4], uint32_t n,
                       float out[4]) {
  Float16 acc0 = {}, acc1 = {}, acc2 = {}, acc3 = {};
  for (uint32_t c = 0; c < kChunks; ++c) {
    acc0 += a_chunks[c] * Load16(b[0] + 16 * c);
    acc1 += a_chunks[c] * Load16(b[1] + 16 * c);
    acc2 += a_chunks[c] * Load16(b[2] + 16 * c);
    acc3 += a_chunks[c] * Load16(b[3] + 16 * c);
  }
  SumLanes4(acc0, acc1, acc2, acc3, out);
  for (uint32_t k = 0; k < 4; ++k) {
    for (uint32_t j = 16 * kChunks; j < n; ++j) out[k] += a[j] * b[k][j];
  }
}

// Dot with the chunks of `a` in registers: the same bits as Dot.
template <uint32_t kChunks>
inline float DotLoaded(const Float16 (&a_chunks)[kChunks], const float* a, const float* b, uint32_t n) {
  Float16 acc = {};
  for (uint32_t c = 0; c < kChunks; ++c) acc += a_chunks[c] * Load16(b + 16 * c);
  float total = SumLanes(acc);
  for (uint32_t j = 16 * kChunks; j < n; ++j) total += a[j] * b[j];
  return total;
}

}  // namespace taxel::train
