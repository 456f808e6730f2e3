// Fresh parameters for training from scratch, drawn as PyTorch initializes these layers, from a
// seed (so a run is reproducible; the values are not PyTorch's own random stream).
#pragma once

#include <cstdint>
#include <string>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::train {

// Fills every trainable tensor of `model`, replacing any values it held:
//   TAGConv hop weights and bias: U(-b, b), b = 1 / sqrt(in * (K + 1)) (TactileSGNet's PyG TAGConv);
//   Linear weight and bias: U(-b, b), b = 1 / sqrt(in) (nn.Linear's default);
//   batch norm: gamma 1, beta 0, running mean 0, running variance 1.
// Tensors the model declares absent (a bias-free linear) stay absent.
void InitializeParameters(ir::Model& model, uint64_t seed);

// At most this many values are drawn (8 GiB of float32).
inline constexpr uint64_t kMaxValuesToDraw = uint64_t{1} << 31;
// Whether InitializeParameters can run on `model` as read from a file, whose sizes are not yet
// validated: every defined op's own fields pass its rules, and the layers declare at most
// kMaxValuesToDraw values. Call it before InitializeParameters on untrusted input.
Status CheckInitializable(const ir::Model& model, const std::string& where);

}  // namespace taxel::train
