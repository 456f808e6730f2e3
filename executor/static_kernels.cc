// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's packing
// and GEMM kernels, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "executor/static_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <sys/mman.h>
#include <unistd.h>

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
// orders with leading dimensions lda and ldb. The blocking is Eigen's for the largest problem the
// scratch was sized for (max_m x max_n, same k): Eigen's block sizes do not grow steadily with
// the problem, so a smaller call must reuse them (Eigen clamps them to the real sizes) rather
// than work out its own. `space` holds CallerBlocking::Floats(max_m, max_n, k).
template <int AOrder, int BOrder>
void Gemm(Eigen::Index m, Eigen::Index n, Eigen::Index k, const float* a, Eigen::Index lda, const float* b,
          Eigen::Index ldb, float* c, Eigen::Index max_m, Eigen::Index max_n, float* space) {
  std::fill(c, c + m * n, 0.f);
  CallerBlocking blocking(max_m, max_n, k, space);
  Eigen::internal::general_matrix_matrix_product<Eigen::Index, float, AOrder, false, float, BOrder, false,
                                                 Eigen::ColMajor, 1>::run(m, n, k, a, lda, b, ldb, c, 1, m, 1.f,
                                                                          blocking);
}

// y [rows][out] = x [rows][in] W^T, W [out][in]: column-major y^T = W x^T; rows <= max_rows.
void TimesTransposed(const float* w, Eigen::Index out, Eigen::Index in, const float* x, Eigen::Index rows,
                     Eigen::Index max_rows, float* y, float* space) {
  Gemm<Eigen::RowMajor, Eigen::ColMajor>(out, rows, in, w, in, x, in, y, out, max_rows, space);
}
size_t TimesTransposedSpace(size_t out, size_t in, size_t max_rows) {
  return CallerBlocking::Floats(static_cast<Eigen::Index>(out), static_cast<Eigen::Index>(max_rows),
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
    case plan::PropagationForm::kDense: {
      // Column-major y^T (c x n) = x^T (c x n) G^T, G row-major being G^T column-major; blocked
      // for the wider of the two channel counts, which the scratch was sized for.
      const Eigen::Index wide = std::max(op.in_channels, op.out_channels);
      Gemm<Eigen::ColMajor, Eigen::ColMajor>(c, n, n, x, c, op.dense_g.data(), n, y, wide, n, temp);
      return;
    }
  }
}

}  // namespace

namespace {

// out[p] = max over the group of `ratio` of v; R > 0 fixes the ratio at compile time so that the
// loop over groups vectorizes.
template <uint32_t R>
void PoolRow(const float* v, uint32_t pooled, uint32_t ratio, float* out) {
  const uint32_t r = R ? R : ratio;
  for (uint32_t p = 0; p < pooled; ++p) {
    float m = v[p * r];
    for (uint32_t g = 1; g < r; ++g) m = std::max(m, v[p * r + g]);
    out[p] = m;
  }
}

void PoolRowAnyRatio(const float* v, uint32_t pooled, uint32_t ratio, float* out) {
  switch (ratio) {
    case 2: return PoolRow<2>(v, pooled, ratio, out);
    case 4: return PoolRow<4>(v, pooled, ratio, out);
    case 8: return PoolRow<8>(v, pooled, ratio, out);
    case 16: return PoolRow<16>(v, pooled, ratio, out);
    default: return PoolRow<0>(v, pooled, ratio, out);
  }
}

}  // namespace

void ApplyEpilogue(const plan::Epilogue& e, const float* bias, float* acc, size_t rows,
                   uint32_t channels, float* out) {
  const uint32_t ratio = e.pool_ratio, pooled = channels / ratio;
  // Bias and activation in place over each row (one vector loop), then the max over groups:
  // both activations are monotone, so activating before pooling gives the same values.
  float* row = acc;
  for (size_t r = 0; r < rows; ++r, row += channels) {
    switch (e.activation) {
      case plan::Activation::kRelu:
        for (uint32_t c = 0; c < channels; ++c) row[c] = std::max(row[c] + bias[c], 0.f);
        break;
      case plan::Activation::kSigmoid:
        for (uint32_t c = 0; c < channels; ++c) row[c] = Activated(plan::Activation::kSigmoid, row[c] + bias[c]);
        break;
      case plan::Activation::kNone:
        for (uint32_t c = 0; c < channels; ++c) row[c] += bias[c];
        break;
    }
    if (ratio == 1) {
      std::copy(row, row + channels, out + r * channels);
    } else {
      PoolRowAnyRatio(row, pooled, ratio, out + r * pooled);
    }
  }
}

size_t StaticGraphConvScratchSize(const plan::StaticGraphConvOp& op) {
  const size_t rows = op.nodes, wide = std::max(op.in_channels, op.out_channels);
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
  const Eigen::Index rows = static_cast<Eigen::Index>(n);
  float* first = scratch;                                // [nodes][max(in, out)]
  float* acc = first + n * std::max(in, oc);             // [nodes][out]
  float* temp = acc + n * oc;                            // propagation or GEMM space
  // Sample by sample, so that each sample's intermediate rows stay in cache from the GEMM to
  // the epilogue (a block's accumulator is megabytes; one sample's is tens of kilobytes).
  const size_t out_width = n * op.out_features();
  for (uint32_t s = 0; s < batch; ++s) {
    if (op.theta_first) {
      TimesTransposed(op.weight.data(), oc, in, x + s * n * in, rows, rows, first, temp);
      Propagate(op, first, oc, acc, temp);
    } else {
      Propagate(op, x + s * n * in, in, first, temp);
      TimesTransposed(op.weight.data(), oc, in, first, rows, rows, acc, temp);
    }
    ApplyEpilogue(op.epilogue, op.bias.data(), acc, n, op.out_channels, out + s * out_width);
  }
}

namespace {

using Traits = Eigen::internal::gebp_traits<float, float>;
using LhsMapper = Eigen::internal::const_blas_data_mapper<float, Eigen::Index, Eigen::RowMajor>;
using RhsMapper = Eigen::internal::const_blas_data_mapper<float, Eigen::Index, Eigen::ColMajor>;
using ResMapper = Eigen::internal::blas_data_mapper<float, Eigen::Index, Eigen::ColMajor, Eigen::Unaligned, 1>;

// The first 64-byte aligned float of a buffer that has 16 floats to spare.
float* AlignedStart(float* p) {
  const uintptr_t a = reinterpret_cast<uintptr_t>(p);
  return reinterpret_cast<float*>((a + 63) / 64 * 64);
}

// Visits W's blocks in the order the product consumes them: row blocks, then depth blocks.
template <class Fn>
void ForEachBlock(const PackedWeights& w, Fn&& fn) {
  size_t offset = 0;
  for (Eigen::Index i = 0; i < w.rows; i += w.mc) {
    const Eigen::Index rows = std::min(w.mc, w.rows - i);
    for (Eigen::Index k = 0; k < w.depth; k += w.kc) {
      const Eigen::Index depth = std::min(w.kc, w.depth - k);
      fn(i, k, rows, depth, offset);
      // The kernel loads and stores packed blocks as whole aligned vectors: 64-byte block starts.
      offset += (static_cast<size_t>(rows * depth) + 15) / 16 * 16;
    }
  }
}

}  // namespace

namespace {

// Hands the whole pages inside [begin, end) back to the system (they read as zeros afterwards).
void ReleasePages(float* begin, float* end) {
  const uintptr_t page = static_cast<uintptr_t>(::sysconf(_SC_PAGESIZE));
  const uintptr_t first = (reinterpret_cast<uintptr_t>(begin) + page - 1) / page * page;
  const uintptr_t last = reinterpret_cast<uintptr_t>(end) / page * page;
  if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, MADV_DONTNEED);
}

}  // namespace

const float* PackedWeights::blocks() const { return AlignedStart(storage.get()); }

PackedWeights PackWeights(float* weight, uint32_t out, uint32_t in, uint32_t max_batch, bool release_source) {
  PackedWeights w;
  w.rows = out, w.depth = in, w.max_batch = max_batch;
  Eigen::Index kc = in, mc = out, nc = max_batch;
  Eigen::internal::computeProductBlockingSizes<float, float, 1, Eigen::Index>(kc, mc, nc, 1);
  // Row blocks of at most kMaxPackRows: packing releases W row block by row block, so this also
  // bounds how much of W is held twice while it is packed.
  constexpr Eigen::Index kMaxPackRows = 4 * Traits::mr;
  w.kc = kc, w.mc = std::min(mc, kMaxPackRows);
  size_t floats = 0;
  ForEachBlock(w, [&](Eigen::Index, Eigen::Index, Eigen::Index rows, Eigen::Index depth, size_t offset) {
    floats = offset + static_cast<size_t>(rows * depth);
  });
  w.storage.reset(new float[floats + 16]);
  Eigen::internal::gemm_pack_lhs<float, Eigen::Index, LhsMapper, Traits::mr, Traits::LhsProgress,
                                 Traits::LhsPacket4Packing, Eigen::RowMajor>
      pack;
  const LhsMapper lhs(weight, in);
  float* blocks = AlignedStart(w.storage.get());
  ForEachBlock(w, [&](Eigen::Index i, Eigen::Index k, Eigen::Index rows, Eigen::Index depth, size_t offset) {
    pack(blocks + offset, lhs.getSubMapper(i, k), depth, rows);
    // A row block is done once its last depth block is packed.
    if (release_source && k + depth == w.depth) ReleasePages(weight + i * in, weight + (i + rows) * in);
  });
  return w;
}

size_t PackedFullyConnectedScratchSize(const PackedWeights& w, uint32_t batch) {
  return size_t{batch} * static_cast<size_t>(w.rows) + static_cast<size_t>(w.kc) * batch + 16;
}

void PackedFullyConnected(const plan::FullyConnectedOp& op, const PackedWeights& packed, const float* x,
                          uint32_t batch, float* out, float* scratch) {
  // Column-major y^T (out x batch) = W x^T, block by block over the packed W.
  float* y = scratch;
  float* rhs_block = y + size_t{batch} * op.out_features;
  rhs_block = AlignedStart(rhs_block);
  std::fill(y, y + size_t{batch} * op.out_features, 0.f);
  const RhsMapper rhs(x, op.in_features);
  const ResMapper res(y, op.out_features, 1);
  Eigen::internal::gemm_pack_rhs<float, Eigen::Index, RhsMapper, Traits::nr, Eigen::ColMajor> pack_rhs;
  Eigen::internal::gebp_kernel<float, float, Eigen::Index, ResMapper, Traits::mr, Traits::nr, false, false> gebp;
  ForEachBlock(packed, [&](Eigen::Index i, Eigen::Index k, Eigen::Index rows, Eigen::Index depth, size_t offset) {
    pack_rhs(rhs_block, rhs.getSubMapper(k, 0), depth, batch);
    gebp(res.getSubMapper(i, 0), packed.blocks() + offset, rhs_block, rows, depth, batch, 1.f);
  });
  ApplyEpilogue(op.epilogue, op.bias.data(), y, batch, op.out_features, out);
}

void Activate(plan::Activation activation, float* x, size_t n) {
  for (size_t i = 0; i < n; ++i) x[i] = Activated(activation, x[i]);
}

void FeatureMaxPool(const float* x, size_t rows, uint32_t channels, uint32_t ratio, float* out) {
  const uint32_t pooled = channels / ratio;
  for (size_t r = 0; r < rows; ++r) PoolRowAnyRatio(x + r * channels, pooled, ratio, out + r * pooled);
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
