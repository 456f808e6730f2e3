// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "executor/kernels.h"

#include <algorithm>
#include <cstring>

#include "executor/csr_kernels.h"
#include "executor/lif_update.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

// Vec16 values are passed between inline helpers in this file only, so the ABI note GCC gives
// for 64-byte vectors on targets without AVX-512 does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace taxel::kernels {

namespace {

// Bit b of the result is set when x[b] != 0, for 16 floats (a NaN counts as active, as != says).
inline uint32_t NonzeroMask16(const float* x) {
#if defined(__AVX512F__)
  return _mm512_cmp_ps_mask(_mm512_loadu_ps(x), _mm512_setzero_ps(), _CMP_NEQ_UQ);
#elif defined(__AVX2__)
  const __m256 zero = _mm256_setzero_ps();
  const uint32_t lo = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(x), zero, _CMP_NEQ_UQ));
  const uint32_t hi = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(x + 8), zero, _CMP_NEQ_UQ));
  return lo | (hi << 8);
#else
  uint32_t mask = 0;
  for (uint32_t b = 0; b < 16; ++b) mask |= static_cast<uint32_t>(x[b] != 0.f) << b;
  return mask;
#endif
}

// Appends base + b for every set bit b of mask to active[count...]; returns the new count.
// Needs count + 16 <= (room in active), which holds whenever count <= base and base + 16 <= n.
inline uint32_t AppendIndices(uint32_t mask, uint32_t base, uint32_t* active, uint32_t count) {
#if defined(__AVX512F__)
  // Compress in a register and store all 16 lanes (the compress-to-memory form is slow on some
  // cores); lanes past the set bits are overwritten by later appends.
  const __m512i lanes = _mm512_add_epi32(_mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
                                         _mm512_set1_epi32(static_cast<int>(base)));
  _mm512_storeu_si512(active + count, _mm512_maskz_compress_epi32(static_cast<__mmask16>(mask), lanes));
  return count + static_cast<uint32_t>(__builtin_popcount(mask));
#else
  for (; mask != 0; mask &= mask - 1) active[count++] = base + static_cast<uint32_t>(__builtin_ctz(mask));
  return count;
#endif
}

}  // namespace

uint32_t GatherActive(const float* x, uint32_t n, uint32_t* active) {
  // Sixteen values at a time to a bit mask, then one store per set bit: the cost follows the
  // number of spikes, not the layer width.
  uint32_t count = 0, i = 0;
  for (; i + 16 <= n; i += 16) count = AppendIndices(NonzeroMask16(x + i), i, active, count);
  for (; i < n; ++i) {
    if (x[i] != 0.f) active[count++] = i;
  }
  return count;
}

void TileBias(const float* bias, uint32_t nodes, uint32_t channels, float* out) {
  for (uint32_t i = 0; i < nodes; ++i) std::memcpy(out + size_t{i} * channels, bias, channels * sizeof(float));
}

namespace {

// Outputs are accumulated in blocks of four 16-float vectors that stay in registers while every
// active row streams past, instead of loading and storing the output once per row. GCC vector
// types keep the compiler from vectorizing across rows (with gathers) instead.
typedef float Vec16 __attribute__((vector_size(64)));
constexpr uint32_t kLanes = 16, kVectors = 4, kBlock = kLanes * kVectors;  // conv: 64 channels

inline Vec16 Load(const float* p) {
  Vec16 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void Store(float* p, Vec16 v) { std::memcpy(p, &v, sizeof v); }

// out[begin, begin + V*16) += rows[a][same range] for every active a, in V registers.
template <uint32_t V>
void AddRowsBlock(const float* rows, uint32_t row_width, const uint32_t* active, uint32_t count,
                  uint32_t begin, float* __restrict out) {
  Vec16 acc[V];
  for (uint32_t v = 0; v < V; ++v) acc[v] = Load(out + begin + v * kLanes);
  for (uint32_t a = 0; a < count; ++a) {
    const float* row = rows + size_t{active[a]} * row_width + begin;
    for (uint32_t v = 0; v < V; ++v) acc[v] += Load(row + v * kLanes);
  }
  for (uint32_t v = 0; v < V; ++v) Store(out + begin + v * kLanes, acc[v]);
}

}  // namespace

void AddRows(const float* rows, uint32_t row_width, const uint32_t* active, uint32_t count,
             float* __restrict out) {
  // Wide blocks first, so that a row of a narrow layer (128 outputs: 512 bytes) is read in one
  // sequential sweep; the sum for each output is in active order whatever the blocking.
  uint32_t begin = 0;
  for (; begin + 8 * kLanes <= row_width; begin += 8 * kLanes) AddRowsBlock<8>(rows, row_width, active, count, begin, out);
  for (; begin + 2 * kLanes <= row_width; begin += 2 * kLanes) AddRowsBlock<2>(rows, row_width, active, count, begin, out);
  if (begin < row_width) {
    for (uint32_t a = 0; a < count; ++a) {
      const float* __restrict row = rows + size_t{active[a]} * row_width;
      for (uint32_t i = begin; i < row_width; ++i) out[i] += row[i];
    }
  }
}

size_t GraphConvScratchSize(const plan::GraphConvOp& op) {
  // z (padded for the event-driven form), or the Horner pair of hops on outputs.
  return std::max(size_t{op.hops + 1} * op.padded_nodes() * op.in_channels,
                  size_t{2} * op.nodes * op.out_channels);
}

namespace {

// out[i] = bias + sum over (k, q) of z[k][q][i] * W_k[q] for taxels i0..i0+N-1 together: the N
// taxels share every weight load, and their N * kVectors independent sums keep the adders busy
// (one taxel alone waits on its own add latency).
template <uint32_t N>
void ProjectHopsBlock(const plan::GraphConvOp& op, const float* z, uint32_t z_stride, uint32_t i0,
                      uint32_t begin, float* __restrict out) {
  const uint32_t co = op.out_channels, terms = (op.hops + 1) * op.in_channels;
  Vec16 acc[N][kVectors];
  for (uint32_t v = 0; v < kVectors; ++v) {
    const Vec16 bias = Load(op.bias.data() + begin + v * kLanes);
    for (uint32_t m = 0; m < N; ++m) acc[m][v] = bias;
  }
  for (uint32_t t = 0; t < terms; ++t) {
    const float* row = op.hop_weights.data() + size_t{t} * co + begin;
    const float* zt = z + size_t{t} * z_stride + i0;
    for (uint32_t v = 0; v < kVectors; ++v) {
      const Vec16 w = Load(row + v * kLanes);
      for (uint32_t m = 0; m < N; ++m) acc[m][v] += zt[m] * w;
    }
  }
  for (uint32_t m = 0; m < N; ++m) {
    for (uint32_t v = 0; v < kVectors; ++v) Store(out + size_t{i0 + m} * co + begin + v * kLanes, acc[m][v]);
  }
}

// out[i] = bias + sum over (k, q) of z[k][q][i] * W_k[q], per taxel; z is channel-major.
// Every term is taken, zero or not: a zero term adds exactly +-0, and skipping it costs more in
// data-dependent branches than the multiply-add it saves. Terms are summed in (k, q) order.
void ProjectHops(const plan::GraphConvOp& op, const float* z, uint32_t z_stride, float* __restrict out) {
  const uint32_t n = op.nodes, co = op.out_channels, terms = (op.hops + 1) * op.in_channels;
  const float* w = op.hop_weights.data();
  uint32_t begin = 0;
  for (; begin + kBlock <= co; begin += kBlock) {
    uint32_t i = 0;
    for (; i + 4 <= n; i += 4) ProjectHopsBlock<4>(op, z, z_stride, i, begin, out);
    for (; i < n; ++i) ProjectHopsBlock<1>(op, z, z_stride, i, begin, out);
  }
  if (begin == co) return;
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t c = begin; c < co; ++c) {
      float acc = op.bias[c];
      for (uint32_t t = 0; t < terms; ++t) acc += z[size_t{t} * z_stride + i] * w[size_t{t} * co + c];
      out[size_t{i} * co + c] = acc;
    }
  }
}

}  // namespace

void GraphConvHopsOnInputs(const plan::GraphConvOp& op, const float* x, float* __restrict out,
                           float* scratch) {
  const uint32_t n = op.nodes, in = op.in_channels;
  float* z = scratch;  // z[k][q][i] = (P^k x)[i][q]
  for (uint32_t q = 0; q < in; ++q) {
    for (uint32_t i = 0; i < n; ++i) z[size_t{q} * n + i] = x[size_t{i} * in + q];
  }
  for (uint32_t k = 1; k <= op.hops; ++k) {
    for (uint32_t q = 0; q < in; ++q) {
      CsrTimesDenseFixed<1>(op.propagation, z + (size_t{k - 1} * in + q) * n, z + (size_t{k} * in + q) * n);
    }
  }
  ProjectHops(op, z, n, out);
}

void GraphConvHopsOnInputsEvents(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                                 float* __restrict out, float* scratch) {
  const uint32_t n = op.nodes, in = op.in_channels, stride = op.padded_nodes();
  float* __restrict z = scratch;  // z[k][q][i], rows padded to `stride`
  std::fill(z, z + size_t{op.hops + 1} * in * stride, 0.f);
  // Each input event at taxel j adds column j of every P^k: a few whole-vector adds instead of
  // K sparse products over the whole graph.
  for (uint32_t a = 0; a < count; ++a) {
    const uint32_t j = active[a] / in, q = active[a] % in;
    for (uint32_t k = 0; k <= op.hops; ++k) {
      const float* column = op.hop_columns.data() + (size_t{k} * n + j) * stride;
      float* zk = z + (size_t{k} * in + q) * stride;
      for (uint32_t i = 0; i < stride; i += kLanes) Store(zk + i, Load(zk + i) + Load(column + i));
    }
  }
  ProjectHops(op, z, stride, out);
}

namespace {

// out = Y_0 + P(Y_1 + P(Y_2 + ... P Y_K)), Y_k = x W_k^T, where project(k, y) adds x W_k^T to y.
template <class Project>
void HopsOnOutputs(const plan::GraphConvOp& op, Project project, float* __restrict out, float* scratch) {
  const uint32_t n = op.nodes, co = op.out_channels;
  float* acc = scratch;                   // Horner accumulator [n][co]
  float* next = scratch + size_t{n} * co;
  std::fill(acc, acc + size_t{n} * co, 0.f);
  project(op.hops, acc);
  for (uint32_t k = op.hops; k-- > 0;) {
    std::fill(next, next + size_t{n} * co, 0.f);
    project(k, next);
    // CsrTimesDenseAdd's loop, written out: inlined here GCC vectorizes it differently, measured
    // 11-13% slower (BM_GraphConv/hops_on_outputs, alternating builds).
    const plan::CsrMatrix& p = op.propagation;
    for (uint32_t i = 0; i < n; ++i) {
      float* __restrict dst = next + size_t{i} * co;
      for (uint32_t e = p.row_begin[i]; e < p.row_begin[i + 1]; ++e) {
        const float v = p.value[e];
        const float* __restrict src = acc + size_t{p.column[e]} * co;
        for (uint32_t c = 0; c < co; ++c) dst[c] += v * src[c];
      }
    }
    std::swap(acc, next);
  }
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t c = 0; c < co; ++c) out[size_t{i} * co + c] = acc[size_t{i} * co + c] + op.bias[c];
  }
}

}  // namespace

void GraphConvHopsOnOutputs(const plan::GraphConvOp& op, const float* x, float* __restrict out,
                            float* scratch) {
  const uint32_t n = op.nodes, in = op.in_channels, co = op.out_channels;
  HopsOnOutputs(op, [&](uint32_t k, float* y) {
    for (uint32_t i = 0; i < n; ++i) {
      float* __restrict yi = y + size_t{i} * co;
      for (uint32_t q = 0; q < in; ++q) {
        const float xv = x[size_t{i} * in + q];
        if (xv == 0.f) continue;
        const float* __restrict w = op.hop_weights.data() + (size_t{k} * in + q) * co;
        for (uint32_t c = 0; c < co; ++c) yi[c] += xv * w[c];
      }
    }
  }, out, scratch);
}

void GraphConvHopsOnOutputsEvents(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                                  float* __restrict out, float* scratch) {
  const uint32_t in = op.in_channels, co = op.out_channels;
  // An event (i, q) adds W_k[q] to row i: what the dense form adds for x = 1 (1 * w is w), in
  // the same ascending (i, q) order, without reading the silent inputs.
  HopsOnOutputs(op, [&](uint32_t k, float* y) {
    for (uint32_t a = 0; a < count; ++a) {
      const uint32_t i = active[a] / in, q = active[a] % in;
      float* __restrict yi = y + size_t{i} * co;
      const float* __restrict w = op.hop_weights.data() + (size_t{k} * in + q) * co;
      for (uint32_t c = 0; c < co; ++c) yi[c] += w[c];
    }
  }, out, scratch);
}

void GraphConvEventColumns(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                           float* out) {
  const uint32_t width = op.nodes * op.out_channels;
  TileBias(op.bias.data(), op.nodes, op.out_channels, out);
  AddRows(op.event_columns.data(), width, active, count, out);
}

void ChannelAffine(const plan::ChannelAffineOp& op, const float* __restrict x, uint32_t width,
                   float* __restrict out) {
  const uint32_t c = op.channels;
  const float* __restrict scale = op.scale.data();
  const float* __restrict shift = op.shift.data();
  for (size_t row = 0; row < width; row += c) {  // size_t: 32-bit index wrap-around blocks vectorizing
    const float* __restrict in = x + row;
    float* __restrict o = out + row;
    for (uint32_t k = 0; k < c; ++k) o[k] = in[k] * scale[k] + shift[k];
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
  // Plain loops the compiler vectorizes fully; the spike list is gathered in a second pass over
  // data still in L1 (measured faster than listing spikes inside the update loop).
  if (op.reset == plan::LifReset::kToZero) {
    for (uint32_t i = 0; i < n; ++i) {
      const float v = LifToZero(membrane[i], spikes[i], current[i], decay);
      membrane[i] = v;
      spikes[i] = v > threshold ? 1.f : 0.f;
    }
  } else {
    for (uint32_t i = 0; i < n; ++i) {
      const float v = LifSubtract(membrane[i], spikes[i], current[i], decay, threshold);
      membrane[i] = v;
      spikes[i] = v > threshold ? 1.f : 0.f;
    }
  }
  return active ? GatherActive(spikes, n, active) : 0;
}

}  // namespace taxel::kernels
