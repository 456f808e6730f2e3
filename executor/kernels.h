// Kernels: plain functions over caller-owned buffers (they allocate and own nothing). The
// reference versions follow the model's formulas literally; the optimized ones exploit binary,
// sparse inputs and are tested against the references.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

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
// x binary, given by its active indices; needs op.hop_columns.
void GraphConvHopsOnInputsEvents(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count,
                                 float* out, float* scratch);
// x binary, given by its active indices.
void GraphConvEventColumns(const plan::GraphConvOp& op, const uint32_t* active, uint32_t count, float* out);

// Which taxels an event reaches within K hops: bit i of row j is set when some P^k[i][j] != 0
// (k = 0..K), read from op.hop_columns. Rows of words_per_row 64-bit words.
struct ReachTable {
  uint32_t words_per_row = 0;
  std::vector<uint64_t> bits;  // [nodes][words_per_row]
};
ReachTable BuildReachTable(const plan::GraphConvOp& op);

struct ConvLifBuffers {
  float* z = nullptr;             // GraphConvScratchSize(op) floats
  uint64_t* reached = nullptr;    // words_per_row
  uint32_t* taxels = nullptr;     // nodes
  float* current = nullptr;       // [nodes][out]: the conv's output, for the reached taxels
  bool fill_unreached = false;    // also write the bias rows of the others (a complete output)
};
// The event-driven hops-on-inputs conv (binary input, op.hop_columns) and the LIF that takes
// its output, in one pass: only the taxels some event reaches within K hops are projected (the
// others' current is the bias, exactly), and the LIF update lists its spikes as it goes. The
// same floats as GraphConvHopsOnInputsEvents then LifStep; returns the spike count.
uint32_t GraphConvEventsLif(const plan::GraphConvOp& op, const ReachTable& reach, const plan::LifOp& lif,
                            const uint32_t* active, uint32_t count, const ConvLifBuffers& buffers,
                            float* membrane, float* spikes, uint32_t* spike_list);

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
