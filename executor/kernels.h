// Kernels: plain functions over caller-owned buffers (they allocate and own nothing). The
// reference versions follow the model's formulas literally; the optimized ones exploit binary,
// sparse inputs and are tested against the references.
#pragma once

#include <cstddef>
#include <cstdint>

#include "plan/plan.h"

namespace taxel::kernels {

// Indices of the nonzero entries of x, ascending; returns how many.
uint32_t GatherActive(const float* x, uint32_t n, uint32_t* active);

// out[i*channels + c] = bias[c] for every node i.
void TileBias(const float* bias, uint32_t nodes, uint32_t channels, float* out);

// out += rows[a] for every a in active (rows are row_width floats each): event-driven
// accumulation of a binary input through a weight matrix stored by input.
void AddRows(const float* rows, uint32_t row_width, const uint32_t* active, uint32_t count, float* out);

// Scratch floats the graph-conv kernels need for `op`.
size_t GraphConvScratchSize(const plan::GraphConvOp& op);
void GraphConvHopsOnInputs(const plan::GraphConvOp& op, const float* x, float* out, float* scratch);
void GraphConvHopsOnOutputs(const plan::GraphConvOp& op, const float* x, float* out, float* scratch);
// x binary, given by its active indices: the same floats as GraphConvHopsOnOutputs.
void GraphConvHopsOnOutputsEvents(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                                  float* out, float* scratch);
// x binary, given by its active indices; needs op.hop_columns.
void GraphConvHopsOnInputsEvents(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                                 float* out, float* scratch);
// x binary, given by its active indices.
void GraphConvEventColumns(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count, float* out);

void ChannelAffine(const plan::ChannelAffineOp& op, const float* x, uint32_t width, float* out);

// y = bias + x W^T for dense x; W stored by input.
void LinearDense(const plan::LinearOp& op, const float* x, float* y);

// One LIF update. `spikes` holds the previous step's spikes on entry and this step's on exit.
// Writes the active indices of the new spikes when `active` is not null; returns their count.
uint32_t LifStep(const plan::LifOp& op, const float* current, uint32_t n, float* membrane,
                 float* spikes, uint32_t* active);

namespace reference {
// out = bias + sum_k (P^k x) W_k^T, computed hop by hop with dense loops over P's rows.
void GraphConv(const plan::GraphConvOp& op, const float* x, float* out);
// The reference form v = ((v * decay) * (1 - s)) + I ; s = (v > threshold).
void LifStep(const plan::LifOp& op, const float* current, uint32_t n, float* membrane, float* spikes);
void Linear(const plan::LinearOp& op, const float* x, float* y);
}  // namespace reference

}  // namespace taxel::kernels
