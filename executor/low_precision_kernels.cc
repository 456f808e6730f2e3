// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "executor/low_precision_kernels.h"

#include <algorithm>
#include <cstring>
#include <vector>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "executor/static_kernels.h"

namespace taxel::kernels {
namespace {

using plan::WeightPrecision;

// GCC vector types, as kernels.cc's: sixteen float lanes per register.
typedef float Vec16 __attribute__((vector_size(64)));
constexpr uint32_t kLanes = 16;

template <class V, class T>
inline V LoadAs(const T* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline Vec16 LoadF(const float* p) { return LoadAs<Vec16>(p); }
inline void StoreF(float* p, Vec16 v) { std::memcpy(p, &v, sizeof v); }

inline float Widen1(int8_t q) { return static_cast<float>(q); }
inline float Widen1(uint16_t b) { return Bf16ToFloat(b); }
inline float Widen1(float f) { return f; }
inline Vec16 Widen16(const float* p) { return LoadF(p); }

// Sixteen stored weights as floats. With AVX-512, one widening load and a convert or shift (GCC
// 12 scalarizes the same conversion written with vector types); otherwise a loop it vectorizes.
#if defined(__AVX512F__)
inline Vec16 Widen16(const int8_t* p) {
  return reinterpret_cast<Vec16>(_mm512_cvtepi32_ps(_mm512_cvtepi8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)))));
}
inline Vec16 Widen16(const uint16_t* p) {
  const __m512i wide = _mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  return reinterpret_cast<Vec16>(_mm512_castsi512_ps(_mm512_slli_epi32(wide, 16)));
}
#else
template <class W>
inline Vec16 Widen16(const W* p) {
  Vec16 v;
  for (uint32_t k = 0; k < kLanes; ++k) v[k] = Widen1(p[k]);
  return v;
}
#endif

// The lanes added in a fixed order: a dot product depends on its inputs only.
inline float SumLanes(Vec16 v) {
  float s = 0.f;
  for (uint32_t k = 0; k < kLanes; ++k) s += v[k];
  return s;
}

constexpr uint32_t kRowBlock = 4;

// dots[r] = row r . x for kRowBlock rows (stride n), stored (widened as they are read: one pass
// over the weights) or already widened (W = float).
template <class W>
void DotStoredRows(const W* rows, const float* x, uint32_t n, float* dots) {
  Vec16 acc[kRowBlock] = {};
  uint32_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    const Vec16 xv = LoadF(x + i);
    for (uint32_t r = 0; r < kRowBlock; ++r) acc[r] += Widen16(rows + size_t{r} * n + i) * xv;
  }
  for (uint32_t r = 0; r < kRowBlock; ++r) {
    float tail = 0.f;
    for (uint32_t j = i; j < n; ++j) tail += Widen1(rows[size_t{r} * n + j]) * x[j];
    dots[r] = SumLanes(acc[r]) + tail;
  }
}

// The same for two samples at once over rows already widened to floats: each row load serves
// both samples.
void DotWidenedRows2(const float* rows, const float* x0, const float* x1, uint32_t n, float* dots0, float* dots1) {
  Vec16 a0[kRowBlock] = {}, a1[kRowBlock] = {};
  uint32_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    const Vec16 u = LoadF(x0 + i), v = LoadF(x1 + i);
    for (uint32_t r = 0; r < kRowBlock; ++r) {
      const Vec16 w = LoadF(rows + size_t{r} * n + i);
      a0[r] += w * u;
      a1[r] += w * v;
    }
  }
  for (uint32_t r = 0; r < kRowBlock; ++r) {
    float t0 = 0.f, t1 = 0.f;
    for (uint32_t j = i; j < n; ++j) t0 += rows[size_t{r} * n + j] * x0[j], t1 += rows[size_t{r} * n + j] * x1[j];
    dots0[r] = SumLanes(a0[r]) + t0;
    dots1[r] = SumLanes(a1[r]) + t1;
  }
}

template <class W>
void WidenRows(const W* __restrict w, size_t n, float* __restrict out) {
  size_t i = 0;
  for (; i + kLanes <= n; i += kLanes) StoreF(out + i, Widen16(w + i));
  for (; i < n; ++i) out[i] = Widen1(w[i]);
}

// acc [batch][out] = x W^T (int8: times each output's scale), row block by row block.
template <class W>
void FullyConnectedRows(const plan::FullyConnectedOp& op, const W* weight, const float* x, uint32_t batch,
                        float* acc, float* widened) {
  const uint32_t in = op.in_features, out = op.out_features;
  const bool int8 = op.precision == WeightPrecision::kInt8;
  for (uint32_t o = 0; o < out; o += kRowBlock) {
    const uint32_t block = std::min(kRowBlock, out - o);
    const W* rows = weight + size_t{o} * in;
    auto emit = [&](uint32_t b, const float* dots) {
      for (uint32_t r = 0; r < block; ++r) acc[size_t{b} * out + o + r] = int8 ? dots[r] * op.low.scale[o + r] : dots[r];
    };
    if (batch == 1 && block == kRowBlock) {
      float dots[kRowBlock];
      DotStoredRows(rows, x, in, dots);
      emit(0, dots);
      continue;
    }
    // Widened once per block (in L1), then read for every pair of samples; a short last block
    // is padded with zero rows, whose dots are dropped.
    WidenRows(rows, size_t{block} * in, widened);
    std::fill(widened + size_t{block} * in, widened + size_t{kRowBlock} * in, 0.f);
    uint32_t b = 0;
    for (; b + 2 <= batch; b += 2) {
      float d0[kRowBlock], d1[kRowBlock];
      DotWidenedRows2(widened, x + size_t{b} * in, x + size_t{b + 1} * in, in, d0, d1);
      emit(b, d0), emit(b + 1, d1);
    }
    if (b < batch) {
      float dots[kRowBlock];
      DotStoredRows(static_cast<const float*>(widened), x + size_t{b} * in, in, dots);
      emit(b, dots);
    }
  }
}

}  // namespace

// As kernels.cc's AddRows: blocks of 4 x 16 outputs stay in registers while the active rows
// stream past; the adds for each output are in active order, as the f32 kernel's.
void AddRowsBf16(const uint16_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, float* out) {
  uint32_t begin = 0;
  for (; begin + 4 * kLanes <= row_width; begin += 4 * kLanes) {
    Vec16 acc[4];
    for (uint32_t v = 0; v < 4; ++v) acc[v] = LoadF(out + begin + v * kLanes);
    for (uint32_t a = 0; a < count; ++a) {
      const uint16_t* row = rows + size_t{active[a]} * row_width + begin;
      for (uint32_t v = 0; v < 4; ++v) acc[v] += Widen16(row + v * kLanes);
    }
    for (uint32_t v = 0; v < 4; ++v) StoreF(out + begin + v * kLanes, acc[v]);
  }
  for (uint32_t a = 0; a < count && begin < row_width; ++a) {
    const uint16_t* __restrict w = rows + size_t{active[a]} * row_width;
    for (uint32_t c = begin; c < row_width; ++c) out[c] += Bf16ToFloat(w[c]);
  }
}

#if defined(__AVX512F__)
// sums[begin, begin + V*16) += rows[a][same range] for every active a, in V registers.
template <uint32_t V>
void AddRowsInt8Block(const int8_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, uint32_t begin,
                      int32_t* sums) {
  __m512i acc[V];
  for (uint32_t v = 0; v < V; ++v) acc[v] = _mm512_loadu_si512(sums + begin + v * kLanes);
  for (uint32_t a = 0; a < count; ++a) {
    const int8_t* row = rows + size_t{active[a]} * row_width + begin;
    for (uint32_t v = 0; v < V; ++v) {
      const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + v * kLanes));
      acc[v] = _mm512_add_epi32(acc[v], _mm512_cvtepi8_epi32(q));
    }
  }
  for (uint32_t v = 0; v < V; ++v) _mm512_storeu_si512(sums + begin + v * kLanes, acc[v]);
}
#endif

void AddRowsInt8(const int8_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, int32_t* sums) {
  uint32_t begin = 0;
#if defined(__AVX512F__)
  // A 128-output row in one sweep of the active list, as the f32 kernel reads it.
  for (; begin + 8 * kLanes <= row_width; begin += 8 * kLanes) AddRowsInt8Block<8>(rows, row_width, active, count, begin, sums);
  for (; begin + kLanes <= row_width; begin += kLanes) AddRowsInt8Block<1>(rows, row_width, active, count, begin, sums);
#endif
  for (uint32_t a = 0; a < count && begin < row_width; ++a) {
    const int8_t* __restrict w = rows + size_t{active[a]} * row_width;
    int32_t* __restrict s = sums;
    for (uint32_t c = begin; c < row_width; ++c) s[c] += w[c];
  }
}

void LinearEventsLowPrecision(const plan::LinearOp& op, const uint32_t* active, uint32_t count, float* y,
                              int32_t* sums) {
  const uint32_t out = op.out_features;
  if (op.precision == WeightPrecision::kBf16) {
    std::memcpy(y, op.bias.data(), out * sizeof(float));
    AddRowsBf16(op.low.bf16.data(), out, active, count, y);
    return;
  }
  std::fill(sums, sums + out, 0);
  AddRowsInt8(op.low.int8.data(), out, active, count, sums);
  for (uint32_t o = 0; o < out; ++o) y[o] = op.bias[o] + op.low.scale[o] * static_cast<float>(sums[o]);
}

void LinearDenseLowPrecision(const plan::LinearOp& op, const float* x, float* __restrict y) {
  const uint32_t out = op.out_features;
  const bool int8 = op.precision == WeightPrecision::kInt8;
  // int8: y holds the unscaled sums until the end.
  if (int8) {
    std::fill(y, y + out, 0.f);
  } else {
    std::memcpy(y, op.bias.data(), out * sizeof(float));
  }
  for (uint32_t j = 0; j < op.in_features; ++j) {
    const float xv = x[j];
    if (xv == 0.f) continue;
    if (int8) {
      const int8_t* __restrict w = op.low.int8.data() + size_t{j} * out;
      for (uint32_t o = 0; o < out; ++o) y[o] += xv * static_cast<float>(w[o]);
    } else {
      const uint16_t* __restrict w = op.low.bf16.data() + size_t{j} * out;
      for (uint32_t o = 0; o < out; ++o) y[o] += xv * Bf16ToFloat(w[o]);
    }
  }
  if (int8) {
    for (uint32_t o = 0; o < out; ++o) y[o] = op.bias[o] + op.low.scale[o] * y[o];
  }
}

size_t LowPrecisionFullyConnectedScratchSize(const plan::FullyConnectedOp& op, uint32_t batch) {
  // The accumulator and one widened row block.
  return size_t{batch} * op.out_features + size_t{kRowBlock} * op.in_features;
}

void LowPrecisionFullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                                float* scratch) {
  float* acc = scratch;
  float* widened = acc + size_t{batch} * op.out_features;
  if (op.precision == WeightPrecision::kBf16) {
    FullyConnectedRows(op, op.low.bf16.data(), x, batch, acc, widened);
  } else {
    FullyConnectedRows(op, op.low.int8.data(), x, batch, acc, widened);
  }
  ApplyEpilogue(op.epilogue, op.bias.data(), acc, batch, op.out_features, out);
}

namespace reference {
namespace {

std::vector<float> Widened(plan::WeightPrecision precision, const plan::LowPrecisionWeights& low,
                           size_t entries, uint32_t outputs, bool by_input) {
  std::vector<float> w(entries);
  for (size_t i = 0; i < entries; ++i) {
    if (precision == WeightPrecision::kBf16) {
      w[i] = Bf16ToFloat(low.bf16[i]);
    } else {
      const size_t o = by_input ? i % outputs : i / (entries / outputs);
      w[i] = static_cast<float>(low.int8[i]) * low.scale[o];
    }
  }
  return w;
}

// `op` with its stored matrix widened into `matrix` (stored by input, or by output).
template <class Op>
Op DequantizedOp(const Op& op, std::vector<float> Op::*matrix, bool by_input) {
  Op f = op;
  if (op.precision == WeightPrecision::kF32) return f;
  f.*matrix = Widened(op.precision, op.low, size_t{op.in_features} * op.out_features, op.out_features, by_input);
  f.precision = WeightPrecision::kF32;
  f.low = {};
  return f;
}

}  // namespace

plan::LinearOp Dequantized(const plan::LinearOp& op) {
  return DequantizedOp(op, &plan::LinearOp::weight_by_input, true);
}
plan::FullyConnectedOp Dequantized(const plan::FullyConnectedOp& op) {
  return DequantizedOp(op, &plan::FullyConnectedOp::weight, false);
}

}  // namespace reference
}  // namespace taxel::kernels
