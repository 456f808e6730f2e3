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

// Eigen's GEMM takes its packing buffers from the heap on every call once they pass its stack
// limit; this blocking hands it caller-owned memory instead, so a frame never allocates. Sizes
// are Eigen's own heuristic for the problem (m x n result, depth k), so results match Eigen's.
class CallerBlocking : public Eigen::internal::level3_blocking<float, float> {
 public:
  CallerBlocking(Eigen::Index m, Eigen::Index n, Eigen::Index k, float* space) {
    Sizes(m, n, k, m_mc, m_nc, m_kc);
    m_blockA = Aligned(space);
    m_blockB = Aligned(m_blockA + m_kc * m_mc);
  }
  static size_t Floats(Eigen::Index m, Eigen::Index n, Eigen::Index k) {
    Eigen::Index mc, nc, kc;
    Sizes(m, n, k, mc, nc, kc);
    return static_cast<size_t>(kc * mc + kc * nc) + 2 * kAlignFloats;
  }

 private:
  static constexpr size_t kAlignFloats = 16;  // 64 bytes, a whole AVX-512 vector
  static void Sizes(Eigen::Index m, Eigen::Index n, Eigen::Index k, Eigen::Index& mc, Eigen::Index& nc,
                    Eigen::Index& kc) {
    kc = k, mc = m, nc = n;
    Eigen::internal::computeProductBlockingSizes<float, float, 1, Eigen::Index>(kc, mc, nc, 1);
  }
  static float* Aligned(float* p) {
    const uintptr_t a = reinterpret_cast<uintptr_t>(p), align = kAlignFloats * sizeof(float);
    return reinterpret_cast<float*>((a + align - 1) / align * align);
  }
};

// Column-major C (m x n, leading dimension m) = A (m x k) B (k x n), A and B in the given storage
// orders with leading dimensions lda and ldb; `space` holds CallerBlocking::Floats(m, n, k).
template <int AOrder, int BOrder>
void Gemm(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* a, Eigen::Index lda, const float* b,
          Eigen::Index ldb, float* c, float* space) {
  std::fill(c, c + m * n, 0.f);
  CallerBlocking blocking(m, n, k, space);
  Eigen::internal::general_matrix_matrix_product<Eigen::Index, float, AOrder, false, float, BOrder, false,
                                                 Eigen::ColMajor, 1>::run(m, n, k, a, lda, b, ldb, c, 1, m, 1.f,
                                                                          blocking);
}

// y [rows][out] = x [rows][in] W^T, W [out][in]: column-major y^T = W x^T.
void TimesTransposed(const float* w, Eigen::Index out, Eigen::Index in, const float* x, Eigen::Index rows, float* y,
                     float* space) {
  Gemm<Eigen::RowMajor, Eigen::ColMajor>(out, rows, in, w, in, x, in, y, space);
}
size_t TimesTransposedSpace(size_t out, size_t in, size_t rows) {
  return CallerBlocking::Floats(static_cast<Eigen::Index>(out), static_cast<Eigen::Index>(rows),
                                static_cast<Eigen::Index>(in));
}

// y [nodes][c] = G x for one sample, in the op's form; `temp` holds hyperedges x c floats (the
// dense form: GEMM space).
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
      // Column-major y^T (c x n) = x^T (c x n) G^T, G row-major being G^T column-major.
      Gemm<Eigen::ColMajor, Eigen::ColMajor>(c, n, n, x, c, op.dense_g.data(), n, y, temp);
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
  const size_t dense = op.form == plan::PropagationForm::kDense
                           ? CallerBlocking::Floats(static_cast<Eigen::Index>(wide), op.nodes, op.nodes)
                           : 0;
  return rows * wide + rows * op.out_channels +
         std::max({edges * wide, dense, TimesTransposedSpace(op.out_channels, op.in_channels, rows)});
}

void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out,
                     float* scratch) {
  const size_t n = op.nodes, in = op.in_channels, oc = op.out_channels;
  const Eigen::Index rows = static_cast<Eigen::Index>(batch * n);
  float* first = scratch;                                // [rows][max(in, out)]
  float* acc = first + rows * std::max(in, oc);          // [rows][out]
  float* temp = acc + rows * oc;                         // [hyperedges][max(in, out)]
  if (op.theta_first) {
    TimesTransposed(op.weight.data(), oc, in, x, rows, first, temp);
    for (uint32_t s = 0; s < batch; ++s) Propagate(op, first + s * n * oc, oc, acc + s * n * oc, temp);
  } else {
    for (uint32_t s = 0; s < batch; ++s) Propagate(op, x + s * n * in, in, first + s * n * in, temp);
    TimesTransposed(op.weight.data(), oc, in, first, rows, acc, temp);
  }
  ApplyEpilogue(op.epilogue, op.bias.data(), acc, static_cast<size_t>(rows), op.out_channels, out);
}

size_t FullyConnectedScratchSize(const plan::FullyConnectedOp& op, uint32_t batch) {
  return size_t{batch} * op.out_features + TimesTransposedSpace(op.out_features, op.in_features, batch);
}

void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                    float* scratch) {
  const Eigen::Index in = op.in_features, oc = op.out_features;
  ConstView w(op.weight.data(), oc, in);
  if (batch == 1) {
    // One frame: a matrix-vector product over W's contiguous rows.
    Eigen::Map<Eigen::VectorXf>(scratch, oc).noalias() = w * Eigen::Map<const Eigen::VectorXf>(x, in);
  } else {
    TimesTransposed(op.weight.data(), oc, in, x, batch, scratch, scratch + size_t{batch} * oc);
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
