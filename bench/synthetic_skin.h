// Synthetic large skins for the scale benchmarks: a TactileSGNet-like spiking model on n taxels
// and event bins for it, made deterministically from a seed, in memory (no files).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/model.h"

namespace taxel::bench {

enum class SkinGraph {
  kKnn,        // a knn rule on the positions: the compiler builds the graph (k-d tree)
  kPatchGrid,  // an explicit edge list: a 4-neighbour grid inside each square patch
};
const char* SkinGraphName(SkinGraph graph);

struct SyntheticSkin {
  uint32_t taxels = 1000;
  SkinGraph graph = SkinGraph::kKnn;
  uint32_t knn_k = 8;
  uint32_t patch_side = 16;  // patches of patch_side x patch_side taxels
  uint32_t hops = 2;         // TAGConv K
  uint32_t channels = 32;    // the first TAGConv's output channels
  uint32_t classes = 10;
  uint32_t time_bins = 50;
  double active_fraction = 0.03;  // taxels with an event in a bin, in contact blobs
  uint32_t seed = 1;
};

// Taxels on a jittered plane, laid out patch by patch (patches of patch_side^2 taxels in a
// square arrangement), with the graph `skin.graph`. The network: TAGConv(K, 2 -> channels) ->
// LIF -> TAGConv(1, channels -> 2) -> LIF -> flatten -> linear(2 n -> classes) -> LIF -> spike
// rate. The second conv keeps the readout small: a linear layer straight on n x channels
// would hold n x channels x classes weights and pass the flatten bound past 10^5 taxels.
ir::Model MakeSyntheticSkinModel(const SyntheticSkin& skin);

// Binary events, time-major [time_bins][taxels * 2] (channels on/off), as Stream::Push takes
// them: a few contacts drifting over the skin, each firing the taxels within a small radius.
std::vector<float> MakeSyntheticEvents(const SyntheticSkin& skin);

}  // namespace taxel::bench
