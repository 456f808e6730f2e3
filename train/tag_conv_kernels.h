// The TAGConv's per-node products with their accumulators held in registers, for the common shape
// of K + 1 hops over kChannels input channels and outputs in 16-lane chunks. Each
// output's sum adds the same terms in the same order as the plain loops in tag_conv_layer.cc
// (features in order, zeros skipped, then the bias), so the bits are the same.
#pragma once

#include <cstddef>
#include <cstdint>

#include "train/vector_math.h"

namespace taxel::train {

// v in every lane, as one broadcast (a loop over the lanes compiles to stores and a reload).
inline Float16 Broadcast16(float v) {
  const Float16 first = {v};
  return TAXEL_SHUFFLE16(first, first, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
}

// acc + v * x where v != 0, acc where v == 0 (a skipped term), without a branch.
inline Float16 AddScaledUnlessZero(Float16 acc, float v, Float16 x) {
  const Float16 scale = Broadcast16(v);
  return scale != Float16{} ? acc + scale * x : acc;
}

// y[o] = (sum over nonzero features of feature * weight[hop][channel][o]) + bias[o] for
// o < 16 kChunks, a node's features (hop, channel) being z_node[hop * hop_stride + channel];
// weight rows are `outputs` apart. Features are read straight from memory (broadcast loads).
template <uint32_t kHops, uint32_t kChannels, uint32_t kChunks>
inline void NodeForward(const float* z_node, size_t hop_stride, const float* weight, uint32_t outputs,
                        const float* bias, float* y) {
  Float16 acc[kChunks] = {};
  for (uint32_t hop = 0; hop < kHops; ++hop) {
    for (uint32_t c = 0; c < kChannels; ++c) {
      const float v = z_node[hop * hop_stride + c];
      const float* w = weight + size_t{hop * kChannels + c} * outputs;
      for (uint32_t chunk = 0; chunk < kChunks; ++chunk) {
        acc[chunk] = AddScaledUnlessZero(acc[chunk], v, Load16(w + 16 * chunk));
      }
    }
  }
  for (uint32_t chunk = 0; chunk < kChunks; ++chunk) {
    const Float16 out = acc[chunk] + Load16(bias + 16 * chunk);
    std::memcpy(y + 16 * chunk, &out, sizeof out);
  }
}

// The weight (and bias) gradient of 16 outputs starting at o_begin over all rows: gw[f][o] +=
// feature f * g[n][o] for nonzero features, in (row, node) order; bias_grad[o] += g[n][o] when
// bias_grad is given. `feature_rows(r)` gives row r's [hop][node][channel] features, or null for a
// row whose features are all 0.
template <uint32_t kHops, uint32_t kChannels, class FeatureRows>
inline void WeightGradientChunk(size_t rows, uint32_t nodes, uint32_t outputs, uint32_t o_begin,
                                const float* grad_out, const FeatureRows& feature_rows, float* weight_grad,
                                float* bias_grad) {
  constexpr uint32_t kFeatures = kHops * kChannels;
  const size_t hop_stride = size_t{nodes} * kChannels;
  Float16 acc[kFeatures];
  for (uint32_t f = 0; f < kFeatures; ++f) acc[f] = Load16(weight_grad + size_t{f} * outputs + o_begin);
  Float16 bias_acc = bias_grad ? Load16(bias_grad + o_begin) : Float16{};
  for (size_t r = 0; r < rows; ++r) {
    const float* z = feature_rows(r);
    const float* g = grad_out + r * size_t{nodes} * outputs + o_begin;
    for (uint32_t n = 0; n < nodes; ++n) {
      const Float16 gn = Load16(g + size_t{n} * outputs);
      if (bias_grad) bias_acc += gn;
      if (z == nullptr) continue;
      const float* z_node = z + size_t{n} * kChannels;
      for (uint32_t hop = 0; hop < kHops; ++hop) {
        for (uint32_t c = 0; c < kChannels; ++c) {
          const uint32_t f = hop * kChannels + c;
          acc[f] = AddScaledUnlessZero(acc[f], z_node[hop * hop_stride + c], gn);
        }
      }
    }
  }
  for (uint32_t f = 0; f < kFeatures; ++f) std::memcpy(weight_grad + size_t{f} * outputs + o_begin, &acc[f], sizeof acc[f]);
  if (bias_grad) std::memcpy(bias_grad + o_begin, &bias_acc, sizeof bias_acc);
}

}  // namespace taxel::train
