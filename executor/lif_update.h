// The LIF membrane update, written once for the executor and the trainer, in the reference's
// float order: reset to zero v' = ((v * decay) * (1 - s)) + I; subtract v' = (v - threshold * s) *
// decay + I; a spike where v' > threshold. Header-only and inline: both compile it with
// contraction off (-ffp-contract=off), so that the executor and the training forward spike
// exactly where PyTorch does.
#pragma once

namespace taxel::kernels {

inline float LifToZero(float v, float s, float current, float decay) { return ((v * decay) * (1.f - s)) + current; }

inline float LifSubtract(float v, float s, float current, float decay, float threshold) {
  return (v - threshold * s) * decay + current;
}

}  // namespace taxel::kernels
