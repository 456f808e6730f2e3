#include "executor/kernels.h"

#include <algorithm>
#include <cstring>

namespace taxel::kernels {

uint32_t GatherActive(const float* x, uint32_t n, uint32_t* active) {
  uint32_t count = 0;
  for (uint32_t i = 0; i < n; ++i) {
    active[count] = i;
    count += x[i] != 0.f;  // branch-free: the slot is overwritten unless x[i] is active
  }
  return count;
}

void TileBias(const float* bias, uint32_t nodes, uint32_t channels, float* out) {
  for (uint32_t i = 0; i < nodes; ++i) std::memcpy(out + size_t{i} * channels, bias, channels * sizeof(float));
}

void AddRows(const float* rows, uint32_t row_width, const uint32_t* active, uint32_t count,
             float* __restrict out) {
  for (uint32_t a = 0; a < count; ++a) {
    const float* __restrict row = rows + size_t{active[a]} * row_width;
    for (uint32_t i = 0; i < row_width; ++i) out[i] += row[i];
  }
}

uint32_t GraphConvScratchSize(const plan::GraphConvOp& op) {
  const uint32_t n = op.nodes;
  return std::max((op.hops + 1) * n * op.in_channels, 2 * n * op.out_channels);
}

void GraphConvHopsOnInputs(const plan::GraphConvOp& op, const float* x, float* __restrict out,
                           float* scratch) {
  const uint32_t n = op.nodes, in = op.in_channels, co = op.out_channels;
  float* z = scratch;  // z[k] = P^k x, [K+1][n][in]
  std::memcpy(z, x, size_t{n} * in * sizeof(float));
  for (uint32_t k = 1; k <= op.hops; ++k) {
    const float* prev = z + size_t{k - 1} * n * in;
    float* cur = z + size_t{k} * n * in;
    for (uint32_t i = 0; i < n; ++i) {
      for (uint32_t q = 0; q < in; ++q) cur[i * in + q] = 0.f;
      for (uint32_t e = op.row_begin[i]; e < op.row_begin[i + 1]; ++e) {
        const float v = op.value[e];
        const float* src = prev + size_t{op.column[e]} * in;
        for (uint32_t q = 0; q < in; ++q) cur[i * in + q] += v * src[q];
      }
    }
  }
  TileBias(op.bias.data(), n, co, out);
  for (uint32_t i = 0; i < n; ++i) {
    float* __restrict o = out + size_t{i} * co;
    for (uint32_t k = 0; k <= op.hops; ++k) {
      for (uint32_t q = 0; q < in; ++q) {
        const float zv = z[(size_t{k} * n + i) * in + q];
        if (zv == 0.f) continue;  // most taxels see no event within K hops
        const float* __restrict w = op.hop_weights.data() + (size_t{k} * in + q) * co;
        for (uint32_t c = 0; c < co; ++c) o[c] += zv * w[c];
      }
    }
  }
}

void GraphConvHopsOnOutputs(const plan::GraphConvOp& op, const float* x, float* __restrict out,
                            float* scratch) {
  const uint32_t n = op.nodes, in = op.in_channels, co = op.out_channels;
  float* acc = scratch;                   // Horner accumulator [n][co]
  float* next = scratch + size_t{n} * co;
  // out = Y_0 + P(Y_1 + P(Y_2 + ... P Y_K)), Y_k = x W_k^T.
  auto project = [&](uint32_t k, float* y) {
    for (uint32_t i = 0; i < n; ++i) {
      float* __restrict yi = y + size_t{i} * co;
      for (uint32_t q = 0; q < in; ++q) {
        const float xv = x[size_t{i} * in + q];
        if (xv == 0.f) continue;
        const float* __restrict w = op.hop_weights.data() + (size_t{k} * in + q) * co;
        for (uint32_t c = 0; c < co; ++c) yi[c] += xv * w[c];
      }
    }
  };
  std::fill(acc, acc + size_t{n} * co, 0.f);
  project(op.hops, acc);
  for (uint32_t k = op.hops; k-- > 0;) {
    std::fill(next, next + size_t{n} * co, 0.f);
    project(k, next);
    for (uint32_t i = 0; i < n; ++i) {
      float* __restrict dst = next + size_t{i} * co;
      for (uint32_t e = op.row_begin[i]; e < op.row_begin[i + 1]; ++e) {
        const float v = op.value[e];
        const float* __restrict src = acc + size_t{op.column[e]} * co;
        for (uint32_t c = 0; c < co; ++c) dst[c] += v * src[c];
      }
    }
    std::swap(acc, next);
  }
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t c = 0; c < co; ++c) out[size_t{i} * co + c] = acc[size_t{i} * co + c] + op.bias[c];
  }
}

void GraphConvEventColumns(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                           float* out) {
  const uint32_t width = op.nodes * op.out_channels;
  TileBias(op.bias.data(), op.nodes, op.out_channels, out);
  AddRows(op.event_columns.data(), width, active, count, out);
}

void ChannelAffine(const plan::ChannelAffineOp& op, const float* x, uint32_t width, float* out) {
  const uint32_t c = op.channels;
  for (uint32_t i = 0; i < width; i += c) {
    for (uint32_t k = 0; k < c; ++k) out[i + k] = x[i + k] * op.scale[k] + op.shift[k];
  }
}

void LinearDense(const plan::LinearOp& op, const float* x, float* __restrict y) {
  const uint32_t out = op.out_features;
  std::memcpy(y, op.bias.data(), out * sizeof(float));
  for (uint32_t j = 0; j < op.in_features; ++j) {
    const float xv = x[j];
    if (xv == 0.f) continue;
    const float* __restrict w = op.weight_by_input.data() + size_t{j} * out;
    for (uint32_t o = 0; o < out; ++o) y[o] += xv * w[o];
  }
}

uint32_t LifStep(const plan::LifOp& op, const float* __restrict current, uint32_t n,
                 float* __restrict membrane, float* __restrict spikes, uint32_t* active) {
  const float decay = op.decay, threshold = op.threshold;
  if (op.reset == plan::LifReset::kToZero) {
    // (v*decay)*(1-s) + I is exactly (s ? 0 : v*decay) + I for s in {0,1}: the same rounding.
    for (uint32_t i = 0; i < n; ++i) {
      const float leak = spikes[i] != 0.f ? 0.f : membrane[i] * decay;
      const float v = leak + current[i];
      membrane[i] = v;
      spikes[i] = v > threshold ? 1.f : 0.f;
    }
  } else {
    for (uint32_t i = 0; i < n; ++i) {
      const float v = (membrane[i] - threshold * spikes[i]) * decay + current[i];
      membrane[i] = v;
      spikes[i] = v > threshold ? 1.f : 0.f;
    }
  }
  return active ? GatherActive(spikes, n, active) : 0;
}

}  // namespace taxel::kernels
