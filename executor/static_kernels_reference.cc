#include <algorithm>
#include <cmath>
#include <vector>

#include "executor/static_kernels.h"

namespace taxel::kernels::reference {
namespace {

// G as a dense [nodes][nodes] matrix in double, from whichever form the op holds.
std::vector<double> DenseOperator(const plan::StaticGraphConvOp& op) {
  const size_t n = op.nodes;
  std::vector<double> g(n * n, 0.0);
  auto add_csr = [&](const plan::CsrMatrix& m, std::vector<double>& dense, size_t cols) {
    for (size_t i = 0; i < m.rows; ++i) {
      for (uint32_t e = m.row_begin[i]; e < m.row_begin[i + 1]; ++e) dense[i * cols + m.column[e]] += m.value[e];
    }
  };
  switch (op.form) {
    case plan::PropagationForm::kSparse: add_csr(op.g, g, n); break;
    case plan::PropagationForm::kDense:
      for (size_t i = 0; i < n * n; ++i) g[i] = op.dense_g[i];
      break;
    case plan::PropagationForm::kFactored: {
      const size_t e = op.left.cols;
      std::vector<double> left(n * e, 0.0), right(e * n, 0.0);
      add_csr(op.left, left, e);
      add_csr(op.right, right, n);
      for (size_t i = 0; i < n; ++i) {
        for (size_t k = 0; k < e; ++k) {
          if (left[i * e + k] == 0.0) continue;
          for (size_t j = 0; j < n; ++j) g[i * n + j] += left[i * e + k] * right[k * n + j];
        }
      }
      break;
    }
  }
  return g;
}

double Activated(plan::Activation a, double v) {
  if (a == plan::Activation::kRelu) return v > 0 ? v : 0;
  if (a == plan::Activation::kSigmoid) return 1.0 / (1.0 + std::exp(-v));
  return v;
}

// The literal order: y + bias, activation, then the max over each group.
void Epilogue(const plan::Epilogue& e, const std::vector<float>& bias, const std::vector<double>& y,
              size_t rows, uint32_t channels, float* out) {
  const uint32_t pooled = channels / e.pool_ratio;
  for (size_t r = 0; r < rows; ++r) {
    for (uint32_t p = 0; p < pooled; ++p) {
      double m = -INFINITY;
      for (uint32_t g = 0; g < e.pool_ratio; ++g) {
        const uint32_t c = p * e.pool_ratio + g;
        m = std::max(m, Activated(e.activation, y[r * channels + c] + bias[c]));
      }
      out[r * pooled + p] = static_cast<float>(m);
    }
  }
}

}  // namespace

void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out) {
  const size_t n = op.nodes, in = op.in_channels, oc = op.out_channels;
  const std::vector<double> g = DenseOperator(op);
  std::vector<double> gx(n * in), y(n * oc);
  for (uint32_t s = 0; s < batch; ++s) {
    const float* xs = x + s * n * in;
    std::fill(gx.begin(), gx.end(), 0.0);
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = 0; j < n; ++j) {
        for (size_t q = 0; q < in; ++q) gx[i * in + q] += g[i * n + j] * xs[j * in + q];
      }
    }
    for (size_t i = 0; i < n; ++i) {
      for (size_t c = 0; c < oc; ++c) {
        double sum = 0.0;
        for (size_t q = 0; q < in; ++q) sum += gx[i * in + q] * op.weight[c * in + q];
        y[i * oc + c] = sum;
      }
    }
    Epilogue(op.epilogue, op.bias, y, n, op.out_channels, out + s * n * (oc / op.epilogue.pool_ratio));
  }
}

void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out) {
  const size_t in = op.in_features, oc = op.out_features;
  std::vector<double> y(oc);
  for (uint32_t s = 0; s < batch; ++s) {
    for (size_t o = 0; o < oc; ++o) {
      double sum = 0.0;
      for (size_t j = 0; j < in; ++j) sum += double{op.weight[o * in + j]} * x[s * in + j];
      y[o] = sum;
    }
    Epilogue(op.epilogue, op.bias, y, 1, op.out_features, out + s * (oc / op.epilogue.pool_ratio));
  }
}

}  // namespace taxel::kernels::reference
