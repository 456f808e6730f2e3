// Lowering: the validated, optimized IR becomes a plan (flat steps, precomputed operators).
#pragma once

#include "ir/model.h"
#include "plan/plan.h"
#include "support/status.h"

namespace taxel::compiler {

// With `move_weights`, each linear layer's weight matrix moves into the plan (the model's tensor
// is left empty), so that lowering never holds the largest weights twice.
Expected<plan::Plan> LowerToPlan(ir::Model& model, bool move_weights = false);
// An IR operator (double, as the passes compute it) rounded to float, as plans and the trainers
// hold it.
plan::CsrMatrix LowerCsr(const ir::SparseMatrix& m);

// plan_memory.cc: gives every step of a static plan a buffer, reusing a buffer once the value in
// it has been read for the last time (the output is kept), so the peak is about the two
// largest live activations.
void AssignBuffers(plan::Plan& plan);

// The folded operator of a TAGConv as rows per input (node*in + channel), each the
// [node*out + channel] contribution of that input being 1: sum_k P^k[i][j] W_k[c][p].
std::vector<float> BuildEventColumns(const ir::TagConv& conv, uint32_t nodes);

}  // namespace taxel::compiler
