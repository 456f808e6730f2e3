// Kernels of static (one frame per sample) plans: plain functions over caller-owned buffers,
// each over a block of `batch` samples stored [sample][value]. The optimized versions use Eigen
// (GEMMs on views of the buffers); the reference versions follow the formulas literally in
// double, with G made dense from whichever form the op holds, and are the tests' oracle.
#pragma once

#include <cstddef>
#include <cstdint>

#include "plan/plan.h"

namespace taxel::kernels {

// Scratch floats a block of `batch` samples needs.
size_t StaticGraphConvScratchSize(const plan::StaticGraphConvOp& op, uint32_t batch);
size_t FullyConnectedScratchSize(const plan::FullyConnectedOp& op, uint32_t batch);

// out = epilogue(G (x Theta^T) + bias), x [batch][nodes][in], out [batch][nodes][out / ratio].
void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out,
                     float* scratch);
// out = epilogue(x W^T + bias), x [batch][in], out [batch][out / ratio].
void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                    float* scratch);
// In place over n values.
void Activate(plan::Activation activation, float* x, size_t n);
// out[r][c] = max over g < ratio of x[r][c * ratio + g], for rows r of `channels` values.
void FeatureMaxPool(const float* x, size_t rows, uint32_t channels, uint32_t ratio, float* out);
// Per sample: for each of `rows` rows, the operands' rows end to end.
void Concat(const float* const* operands, const uint32_t* widths, size_t count, uint32_t rows,
            uint32_t batch, float* out);

// Bias, activation and pooling over `rows` accumulated rows of `channels` values.
void ApplyEpilogue(const plan::Epilogue& e, const float* bias, const float* acc, size_t rows,
                   uint32_t channels, float* out);

namespace reference {
void StaticGraphConv(const plan::StaticGraphConvOp& op, const float* x, uint32_t batch, float* out);
void FullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out);
}  // namespace reference

}  // namespace taxel::kernels
