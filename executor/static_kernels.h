// Kernels of static (one frame per sample) plans: plain functions over caller-owned buffers,
// each over a block of `batch` samples stored [sample][value]. The optimized versions use Eigen
// (GEMMs on views of the buffers); the reference versions follow the formulas literally in
// double, with G made dense from whichever form the op holds, and are the tests' oracle.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "plan/plan.h"

namespace taxel::kernels {

// Scratch floats (one sample's worth: the kernel runs sample by sample).
size_t StaticGraphConvScratchSize(const plan::StaticGraphConvOp& op);

// out = epilogue(G (x Theta^T) + bias), x [batch][nodes][in], out [batch][nodes][out / ratio].
void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out,
                     float* scratch);
// In place over n values.
void Activate(plan::Activation activation, float* x, size_t n);
// out[r][c] = max over g < ratio of x[r][c * ratio + g], for rows r of `channels` values.
void FeatureMaxPool(const float* x, size_t rows, uint32_t channels, uint32_t ratio, float* out);
// Per sample: for each of `rows` rows, the operands' rows end to end.
void Concat(const float* const* operands, const uint32_t* widths, size_t count, uint32_t rows,
            uint32_t batch, float* out);

// Bias, activation and pooling over `rows` accumulated rows of `channels` values; `acc` is
// overwritten (it is the producer's scratch).
void ApplyEpilogue(const plan::Epilogue& e, const float* bias, float* acc, size_t rows, uint32_t channels,
                   float* out);

// A fully connected layer's W [out][in] packed once into the GEMM's own blocked layout (Eigen's
// packed left-hand side, blocked for batches of up to `max_batch`), so a frame streams the
// weights as the kernel reads them instead of repacking them on every call.
struct PackedWeights {
  int64_t rows = 0, depth = 0;  // out, in
  int64_t mc = 0, kc = 0;       // block sizes along rows and depth
  uint32_t max_batch = 0;
  // The blocks, each from a 64-byte boundary; left uninitialized until packed, so its pages are
  // touched only as they are filled.
  std::unique_ptr<float[]> storage;
  const float* blocks() const;
};
// Packs W [out][in]. With `release_source`, the pages of W's rows already packed are handed back
// to the system as packing goes (W must not be read afterwards), so packing never holds the
// weights twice.
PackedWeights PackWeights(float* weight, uint32_t out, uint32_t in, uint32_t max_batch, bool release_source);
size_t PackedFullyConnectedScratchSize(const PackedWeights& w, uint32_t batch);
// out = epilogue(x W^T + bias), x [batch][in], out [batch][out / ratio], with W from `packed`
// (op.weight is not read); batch <= packed.max_batch.
void PackedFullyConnected(const plan::FullyConnectedOp& op, const PackedWeights& packed, const float* x,
                          uint32_t batch, float* out, float* scratch);

namespace reference {
void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out);
void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out);
}  // namespace reference

}  // namespace taxel::kernels
