// A tiny valid model in text format, built from named pieces, and helpers to mutate it for
// rejection tests: 4 taxels with 2-D positions and explicit edges, input 4 x 2 x T=10 binary,
// TAGConv K=1 2->3 (inline), LIF, flatten, linear 12->2 (inline), LIF, spike_rate.
#pragma once

#include <gtest/gtest.h>

#include "tests/temp_dir.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "ir/model_import.h"
#include "ir/validate.h"

namespace taxel::testing {

// Never read from disk by the table tests (all tensors are inline); only named in messages.
inline const std::string kTinyPath = "/taxel-test/models/tiny.pbtxt";

inline const std::string kHeader =
    "ir_version: 1\n"
    "producer: \"test\"\n"
    "name: \"tiny\"\n"
    "num_classes: 2\n";
inline const std::string kPositions =
    "positions { x: 0 y: 0 } positions { x: 1 y: 0 } positions { x: 0 y: 1 } "
    "positions { x: 1 y: 1 }\n";
inline const std::string kEdges =
    "edges { source: [0, 1, 0, 2, 1, 3, 2, 3] target: [1, 0, 2, 0, 3, 1, 3, 2] }\n";
inline const std::string kInput =
    "input { name: \"events\" taxels: 4 channels: 2 time_bins: 10 kind: BINARY_SPIKES }\n";
inline const std::string kConv =
    "layers {\n"
    "  name: \"conv\"\n"
    "  input: \"events\"\n"
    "  tag_conv {\n"
    "    k: 1 in_channels: 2 out_channels: 3 normalization: SYMMETRIC\n"
    "    hop_weights { shape: [3, 2] inline { values: [0.5, -0.25, 1, 0.125, -1, 2] } }\n"
    "    hop_weights { shape: [3, 2] inline { values: [0.75, 0.25, -0.5, 1.5, 0, -2] } }\n"
    "    bias { shape: [3] inline { values: [0.1, 0.2, 0.3] } }\n"
    "  }\n"
    "}\n";
inline const std::string kLif1 =
    "layers { name: \"spike1\" input: \"conv\" lif { decay: 0.5 threshold: 1 reset: TO_ZERO } }\n";
inline const std::string kFlat = "layers { name: \"flat\" input: \"spike1\" flatten {} }\n";
inline const std::string kFcWeight =
    "    weight { shape: [2, 12] inline { values: [\n"
    "      -1.5, -1.375, -1.25, -1.125, -1, -0.875, -0.75, -0.625, -0.5, -0.375, -0.25, -0.125,\n"
    "      0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1, 1.125, 1.25, 1.375] } }\n";
inline const std::string kFc =
    "layers {\n"
    "  name: \"fc\"\n"
    "  input: \"flat\"\n"
    "  linear {\n"
    "    in_features: 12 out_features: 2\n"
    + kFcWeight +
    "    bias { shape: [2] inline { values: [0.05, -0.05] } }\n"
    "  }\n"
    "}\n";
inline const std::string kLif2 =
    "layers { name: \"spike2\" input: \"fc\" lif { decay: 0.25 threshold: 0.5 reset: SUBTRACT } }\n";
inline const std::string kRate = "layers { name: \"rate\" input: \"spike2\" spike_rate {} }\n";
inline const std::string kOutput = "output: \"rate\"\n";

// Optional layers to insert into the chain (see WithPool, WithBatchNorm, WithVote).
inline const std::string kPool =
    "layers { name: \"pool\" input: \"events\" temporal_max_pool { window: 3 stride: 2 } }\n";
inline const std::string kBatchNorm =
    "layers {\n"
    "  name: \"bn\"\n"
    "  input: \"conv\"\n"
    "  batch_norm {\n"
    "    channels: 3 eps: 1e-5 alpha: 1 v_th: 0.5\n"
    "    gamma { shape: [3] inline { values: [1, 0.5, 2] } }\n"
    "    beta { shape: [3] inline { values: [0, 0.1, -0.1] } }\n"
    "    running_mean { shape: [3] inline { values: [0.2, 0.3, 0.4] } }\n"
    "    running_var { shape: [3] inline { values: [1, 2, 0.5] } }\n"
    "  }\n"
    "}\n";
inline const std::string kVote =
    "layers { name: \"vote\" input: \"rate\" voting { num_classes: 1 group_size: 2 } }\n";

inline std::string TinyModelText() {
  return kHeader + "sensor {\n  name: \"square\"\n  num_taxels: 4\n  " + kPositions + "  " + kEdges +
         "}\n" + kInput + kConv + kLif1 + kFlat + kFc + kLif2 + kRate + kOutput;
}

// Replaces `from` (which must occur exactly once, so that an edit cannot silently miss) by `to`.
struct Edit {
  std::string from;
  std::string to;
};

inline size_t CountOccurrences(const std::string& text, const std::string& part) {
  size_t count = 0;
  for (size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++count;
  return count;
}

inline std::string ApplyEdits(std::string text, const std::vector<Edit>& edits) {
  for (const Edit& edit : edits) {
    const size_t count = CountOccurrences(text, edit.from);
    if (count != 1) {
      ADD_FAILURE() << "edit target occurs " << count << " times (expected once): " << edit.from;
      continue;
    }
    text.replace(text.find(edit.from), edit.from.size(), edit.to);
  }
  return text;
}

inline std::string TinyModelWith(const std::vector<Edit>& edits) {
  return ApplyEdits(TinyModelText(), edits);
}

// Layers are ordered by their inputs, not by their place in the file: append before `output`.
inline Edit AppendLayer(const std::string& layer) { return {kOutput, layer + kOutput}; }
inline Edit RemoveText(const std::string& text) { return {text, ""}; }

// The chain with a pool layer between the input and conv.
inline std::vector<Edit> WithPool(const std::string& pool_layer = kPool) {
  return {{"input: \"events\"\n", "input: \"pool\"\n"}, AppendLayer(pool_layer)};
}
// The chain with a batch norm between conv and spike1.
inline std::vector<Edit> WithBatchNorm(const std::string& bn_layer = kBatchNorm) {
  return {{"input: \"conv\" lif", "input: \"bn\" lif"}, AppendLayer(bn_layer)};
}
// The chain with a voting readout after rate (1 class of 2 neurons).
inline std::vector<Edit> WithVote(const std::string& vote_layer = kVote) {
  return {AppendLayer(vote_layer), {kOutput, "output: \"vote\"\n"}, {"num_classes: 2\n", "num_classes: 1\n"}};
}

inline std::vector<Edit> Concat(std::vector<Edit> a, const std::vector<Edit>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace taxel::testing
