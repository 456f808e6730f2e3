#include "executor/static_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>

// The executor splits work over threads itself (by fixed blocks of samples), so every GEMM
// runs on the calling thread and results do not depend on the thread count.
#define EIGEN_DONT_PARALLELIZE
#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace taxel::kernels {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstView = Eigen::Map<const RowMatrix>;
using View = Eigen::Map<RowMatrix>;
using SparseView = Eigen::Map<const Eigen::SparseMatrix<float, Eigen::RowMajor, int>>;

// CheckPlan bounds every index below 2^31, so the CSR arrays can be read as Eigen's int indices.
SparseView Sparse(const plan::CsrMatrix& m) {
  return SparseView(m.rows, m.cols, static_cast<Eigen::Index>(m.column.size()),
                    reinterpret_cast<const int*>(m.row_begin.data()),
                    reinterpret_cast<const int*>(m.column.data()), m.value.data());
}

float Activated(plan::Activation a, float v) {
  switch (a) {
    case plan::Activation::kRelu: return v > 0.f ? v : 0.f;
    case plan::Activation::kSigmoid: return 1.f / (1.f + std::exp(-v));
    case plan::Activation::kNone: break;
  }
  return v;
}

// y [nodes][c] = G x for one sample, in the op's form; `temp` holds hyperedges x c floats.
void Propagate(const plan::StaticGraphConvOp& op, const float* x, uint32_t c, float* y, float* temp) {
  const Eigen::Index n = op.nodes;
  ConstView in(x, n, c);
  View out(y, n, c);
  switch (op.form) {
    case plan::PropagationForm::kFactored: {
      View edges(temp, op.right.rows, c);
      edges.noalias() = Sparse(op.right) * in;
      out.noalias() = Sparse(op.left) * edges;
      return;
    }
    case plan::PropagationForm::kSparse:
      out.noalias() = Sparse(op.g) * in;
      return;
    case plan::PropagationForm::kDense:
      out.noalias() = ConstView(op.dense_g.data(), n, n) * in;
      return;
  }
}

}  // namespace

void ApplyEpilogue(const plan::Epilogue& e, const float* bias, const float* acc, size_t rows,
                   uint32_t channels, float* out) {
  const uint32_t ratio = e.pool_ratio, pooled = channels / ratio;
  for (size_t r = 0; r < rows; ++r) {
    const float* a = acc + r * channels;
    float* o = out + r * pooled;
    if (ratio == 1) {
      for (uint32_t ch = 0; ch < channels; ++ch) o[ch] = Activated(e.activation, a[ch] + bias[ch]);
      continue;
    }
    for (uint32_t p = 0; p < pooled; ++p) {
      float m = a[p * ratio] + bias[p * ratio];
      for (uint32_t g = 1; g < ratio; ++g) m = std::max(m, a[p * ratio + g] + bias[p * ratio + g]);
      o[p] = Activated(e.activation, m);  // both activations are monotone: max first is the same
    }
  }
}

size_t StaticGraphConvScratchSize(const plan::StaticGraphConvOp& op, uint32_t batch) {
  const size_t rows = size_t{batch} * op.nodes, wide = std::max(op.in_channels, op.out_channels);
  const size_t edges = op.form == plan::PropagationForm::kFactored ? op.right.rows : 0;
  return rows * wide + rows * op.out_channels + edges * wide;
}

void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out,
                     float* scratch) {
  const size_t n = op.nodes, in = op.in_channels, oc = op.out_channels;
  const Eigen::Index rows = static_cast<Eigen::Index>(batch * n);
  float* first = scratch;                                // [rows][max(in, out)]
  float* acc = first + rows * std::max(in, oc);          // [rows][out]
  float* temp = acc + rows * oc;                         // [hyperedges][max(in, out)]
  ConstView theta(op.weight.data(), oc, in);
  if (op.theta_first) {
    View(first, rows, oc).noalias() = ConstView(x, rows, in) * theta.transpose();
    for (uint32_t s = 0; s < batch; ++s) Propagate(op, first + s * n * oc, oc, acc + s * n * oc, temp);
  } else {
    for (uint32_t s = 0; s < batch; ++s) Propagate(op, x + s * n * in, in, first + s * n * in, temp);
    View(acc, rows, oc).noalias() = ConstView(first, rows, in) * theta.transpose();
  }
  ApplyEpilogue(op.epilogue, op.bias.data(), acc, static_cast<size_t>(rows), op.out_channels, out);
}

size_t FullyConnectedScratchSize(const plan::FullyConnectedOp& op, uint32_t batch) {
  return size_t{batch} * op.out_features;
}

void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                    float* scratch) {
  const Eigen::Index in = op.in_features, oc = op.out_features;
  ConstView w(op.weight.data(), oc, in);
  if (batch == 1) {
    // One frame: a matrix-vector product over W's contiguous rows.
    Eigen::Map<Eigen::VectorXf>(scratch, oc).noalias() = w * Eigen::Map<const Eigen::VectorXf>(x, in);
  } else {
    View(scratch, batch, oc).noalias() = ConstView(x, batch, in) * w.transpose();
  }
  ApplyEpilogue(op.epilogue, op.bias.data(), scratch, batch, op.out_features, out);
}

void Activate(plan::Activation activation, float* x, size_t n) {
  for (size_t i = 0; i < n; ++i) x[i] = Activated(activation, x[i]);
}

void FeatureMaxPool(const float* x, size_t rows, uint32_t channels, uint32_t ratio, float* out) {
  const uint32_t pooled = channels / ratio;
  for (size_t r = 0; r < rows; ++r) {
    for (uint32_t p = 0; p < pooled; ++p) {
      const float* g = x + r * channels + p * ratio;
      out[r * pooled + p] = *std::max_element(g, g + ratio);
    }
  }
}

void Concat(const float* const* operands, const uint32_t* widths, size_t count, uint32_t rows,
            uint32_t batch, float* out) {
  for (uint32_t s = 0; s < batch; ++s) {
    for (uint32_t r = 0; r < rows; ++r) {
      for (size_t k = 0; k < count; ++k) {
        const uint32_t len = widths[k] / rows;
        std::memcpy(out, operands[k] + size_t{s} * widths[k] + size_t{r} * len, len * sizeof(float));
        out += len;
      }
    }
  }
}

}  // namespace taxel::kernels
