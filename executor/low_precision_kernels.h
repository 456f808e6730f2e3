// Kernels for linear and fully connected weights stored in bf16 or int8 (plan::LowPrecisionWeights).
// They read 2 or 4 times fewer weight bytes than the f32 kernels; arithmetic stays float (bf16,
// and int8 on dense input) or exact int32 (int8 on binary spikes, one float scale per output at
// the end). Their reference twin is the f32 reference kernel on the dequantized weights.
#pragma once

#include <cstddef>
#include <cstdint>

#include "plan/plan.h"

namespace taxel::kernels {

inline float Bf16ToFloat(uint16_t b) {
  const uint32_t bits = uint32_t{b} << 16;
  float f;
  __builtin_memcpy(&f, &bits, sizeof f);
  return f;
}

// out += rows[a] for every a in active, rows of row_width bf16 values (AddRows' bf16 twin: the
// same additions in the same order).
void AddRowsBf16(const uint16_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, float* out);
// sums += rows[a] for every a in active, exactly, in int32.
void AddRowsInt8(const int8_t* rows, uint32_t row_width, const uint32_t* active, uint32_t count, int32_t* sums);

// A spiking linear step below f32. Binary input given by its active indices; `sums` holds
// out_features int32 values (int8 only).
void LinearEventsLowPrecision(const plan::LinearOp& op, const uint32_t* active, uint32_t count, float* y,
                              int32_t* sums);
// Dense input x.
void LinearDenseLowPrecision(const plan::LinearOp& op, const float* x, float* y);

// Scratch floats LowPrecisionFullyConnected needs for a block of `batch` samples.
size_t LowPrecisionFullyConnectedScratchSize(const plan::FullyConnectedOp& op, uint32_t batch);
// out = epilogue(x W^T + bias), x [batch][in], with W in op.low: each weight row is widened once
// per block and used for every sample of it.
void LowPrecisionFullyConnected(const plan::FullyConnectedOp& op, const float* x, uint32_t batch, float* out,
                                float* scratch);

namespace reference {
// The same layer with its stored weights widened to f32 (bf16 exactly, int8 * scale rounded once).
plan::LinearOp Dequantized(const plan::LinearOp& op);
plan::FullyConnectedOp Dequantized(const plan::FullyConnectedOp& op);
}  // namespace reference

}  // namespace taxel::kernels
