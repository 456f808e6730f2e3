// A fully connected layer's input gradient, dL/dx[r][i] = dot(dL/dy[r], W^T[i]), one row and one
// block of 32 inputs at a time. The linear layer uses it for its own input gradient, and a LIF layer
// below it calls it from inside its backward pass (block by block, from the last step to the first)
// so that the [rows][inputs] gradient is never written out: both go through this one kernel, so
// they compute the same bits.
#pragma once

#include <cstddef>
#include <cstdint>


namespace taxel::train {

struct LinearInputGradient {
  const float* weight_by_input = nullptr;  // W^T: [inputs][outputs]
  const float* grad_out = nullptr;         // dL/dy: [rows][outputs]
  uint32_t inputs = 0;
  uint32_t outputs = 0;

  // out[i] = dL/dx[row][32 * block + i] for the set bits i of `needed`; other entries are left as
  // they are.
  // Out of line, in a file built with -ffp-contract=fast like the rest of training: the dots'
  // multiply-adds are fused there, and a caller built without contraction (the LIF layer) must
  // get the same bits.
  void Block(size_t row, uint32_t block, uint32_t needed, float* out) const;

  // The bits of block `block` that are inside [0, inputs).
  uint32_t BlockMask(uint32_t block) const {
    const uint32_t size = inputs - block * 32;
    return size >= 32 ? ~0u : (1u << size) - 1;
  }
};

}  // namespace taxel::train
