#include <vector>

#include "executor/kernels.h"

namespace taxel::kernels::reference {

void GraphConv(const plan::GraphConvOp& op, const float* x, float* out) {
  const uint32_t n = op.nodes, in = op.in_channels, co = op.out_channels;
  std::vector<float> z(x, x + size_t{n} * in), next(size_t{n} * in);
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t c = 0; c < co; ++c) out[i * co + c] = op.bias[c];
  }
  for (uint32_t k = 0; k <= op.hops; ++k) {
    if (k > 0) {  // z = P z
      for (uint32_t i = 0; i < n; ++i) {
        for (uint32_t q = 0; q < in; ++q) {
          float sum = 0.f;
          for (uint32_t e = op.propagation.row_begin[i]; e < op.propagation.row_begin[i + 1]; ++e) {
            sum += op.propagation.value[e] * z[op.propagation.column[e] * in + q];
          }
          next[i * in + q] = sum;
        }
      }
      z.swap(next);
    }
    for (uint32_t i = 0; i < n; ++i) {
      for (uint32_t c = 0; c < co; ++c) {
        float sum = 0.f;
        for (uint32_t q = 0; q < in; ++q) sum += z[i * in + q] * op.hop_weights[(k * in + q) * co + c];
        out[i * co + c] += sum;
      }
    }
  }
}

void LifStep(const plan::LifOp& op, const float* current, uint32_t n, float* membrane, float* spikes) {
  for (uint32_t i = 0; i < n; ++i) {
    float v;
    if (op.reset == plan::LifReset::kToZero) {
      v = ((membrane[i] * op.decay) * (1.f - spikes[i])) + current[i];
    } else {
      v = (membrane[i] - op.threshold * spikes[i]) * op.decay + current[i];
    }
    membrane[i] = v;
    spikes[i] = v > op.threshold ? 1.f : 0.f;
  }
}

void Linear(const plan::LinearOp& op, const float* x, float* y) {
  for (uint32_t o = 0; o < op.out_features; ++o) {
    float sum = 0.f;
    for (uint32_t j = 0; j < op.in_features; ++j) sum += op.weight_by_input[j * op.out_features + o] * x[j];
    y[o] = sum + op.bias[o];
  }
}

}  // namespace taxel::kernels::reference
