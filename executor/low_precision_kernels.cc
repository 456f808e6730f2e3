#include "executor/low_precision_kernels.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "executor/static_kernels.h"

namespace taxel::kernels {
namespace {

using plan::WeightPrecision;

inline float Widen(uint16_t b) { return Bf16ToFloat(b); }
inline float Widen(int8_t q) { return static_cast<float>(q); }

template <class W>
void WidenRow(const W* __restrict w, uint32_t n, float* __restrict out) {
  for (uint32_t i = 0; i < n; ++i) out[i] = Widen(w[i]);
}

// Sixteen running sums per row, added in a fixed order: the result depends on the inputs only.
constexpr uint32_t kLanes = 16;
constexpr uint32_t kRowBlock = 4;

inline float SumLanes(const float* lanes, float tail) {
  float s = 0.f;
  for (uint32_t k = 0; k < kLanes; ++k) s += lanes[k];
  return s + tail;
}

// dots[r] = rows[r] . x for kRowBlock widened rows of n floats each (stride n).
void DotRowBlock(const float* __restrict rows, const float* __restrict x, uint32_t n, float* dots) {
  float lanes[kRowBlock][kLanes] = {};
  uint32_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    for (uint32_t r = 0; r < kRowBlock; ++r) {
      const float* __restrict w = rows + size_t{r} * n + i;
      for (uint32_t k = 0; k < kLanes; ++k) lanes[r][k] += w[k] * x[i + k];
    }
  }
  for (uint32_t r = 0; r < kRowBlock; ++r) {
    float tail = 0.f;
    for (uint32_t j = i; j < n; ++j) tail += rows[size_t{r} * n + j] * x[j];
    dots[r] = SumLanes(lanes[r], tail);
  }
}

template <class W>
void FullyConnectedRows(const plan::FullyConnectedOp& op, const W* weight, const float* x, uint32_t batch,
                        float* acc, float* rows) {
  const uint32_t in = op.in_features, out = op.out_features;
  const bool int8 = op.precision == WeightPrecision::kInt8;
  for (uint32_t o = 0; o < out; o += kRowBlock) {
    const uint32_t block = std::min(kRowBlock, out - o);
    // A short last block is padded with zero rows, whose dots are dropped.
    for (uint32_t r = 0; r < kRowBlock; ++r) {
      if (r < block) {
        WidenRow(weight + size_t{o + r} * in, in, rows + size_t{r} * in);
      } else {
        std::fill(rows + size_t{r} * in, rows + size_t{r + 1} * in, 0.f);
      }
    }
    for (uint32_t b = 0; b < batch; ++b) {
      float dots[kRowBlock];
      DotRowBlock(rows, x + size_t{b} * in, in, dots);
      for (uint32_t r = 0; r < block; ++r) acc[size_t{b} * out + o + r] = int8 ? dots[r] * op.low.scale[o + r] : dots[r];
    }
  }
}

}  // namespace

void AddRowsBf16(const uint16_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, float* out) {
  for (uint32_t a = 0; a < count; ++a) {
    const uint16_t* __restrict w = rows + size_t{active[a]} * row_width;
    float* __restrict y = out;
    for (uint32_t c = 0; c < row_width; ++c) y[c] += Bf16ToFloat(w[c]);
  }
}

void AddRowsInt8(const int8_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, int32_t* sums) {
  for (uint32_t a = 0; a < count; ++a) {
    const int8_t* __restrict w = rows + size_t{active[a]} * row_width;
    int32_t* __restrict s = sums;
    for (uint32_t c = 0; c < row_width; ++c) s[c] += w[c];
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
  return size_t{batch} * op.out_features + size_t{kRowBlock} * op.in_features;
}

void LowPrecisionFullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                                float* scratch) {
  float* acc = scratch;
  float* rows = scratch + size_t{batch} * op.out_features;
  if (op.precision == WeightPrecision::kBf16) {
    FullyConnectedRows(op, op.low.bf16.data(), x, batch, acc, rows);
  } else {
    FullyConnectedRows(op, op.low.int8.data(), x, batch, acc, rows);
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

}  // namespace

plan::LinearOp Dequantized(const plan::LinearOp& op) {
  plan::LinearOp f = op;
  if (op.precision == WeightPrecision::kF32) return f;
  f.weight_by_input = Widened(op.precision, op.low, size_t{op.in_features} * op.out_features, op.out_features, true);
  f.precision = WeightPrecision::kF32;
  f.low = {};
  return f;
}

plan::FullyConnectedOp Dequantized(const plan::FullyConnectedOp& op) {
  plan::FullyConnectedOp f = op;
  if (op.precision == WeightPrecision::kF32) return f;
  f.weight = Widened(op.precision, op.low, size_t{op.in_features} * op.out_features, op.out_features, false);
  f.precision = WeightPrecision::kF32;
  f.low = {};
  return f;
}

}  // namespace reference
}  // namespace taxel::kernels
