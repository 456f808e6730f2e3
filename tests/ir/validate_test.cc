// ValidateModel: one rejection test per rule (a mutation of the tiny model that still imports,
// and the message it must give), plus shape inference on valid models.
#include "ir/validate.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "ir/model_import.h"
#include "tests/ir/tiny_model.h"

namespace taxel {
namespace {

using testing::AppendLayer;
using testing::Concat;
using testing::Edit;
using testing::kTinyPath;
using testing::RemoveText;
using testing::TinyModelWith;

ir::Model ImportOrDie(const std::string& text) {
  auto model = ir::ImportModelText(text, kTinyPath);
  EXPECT_TRUE(model.ok()) << model.status().message();
  return model.ok() ? std::move(model).value() : ir::Model{};
}

std::string PoolLayer(const std::string& window, const std::string& stride,
                      const std::string& input = "events", const std::string& name = "pool") {
  return "layers { name: \"" + name + "\" input: \"" + input + "\" temporal_max_pool { window: " +
         window + " stride: " + stride + " } }\n";
}
std::string VoteLayer(const std::string& classes, const std::string& group,
                      const std::string& input = "rate", const std::string& name = "vote") {
  return "layers { name: \"" + name + "\" input: \"" + input + "\" voting { num_classes: " +
         classes + " group_size: " + group + " } }\n";
}
std::string BatchNormWith(const std::vector<Edit>& edits) {
  return testing::ApplyEdits(testing::kBatchNorm, edits);
}
// The chain conv -> spike1 -> rate: a readout straight on [taxels, channels].
std::vector<Edit> WithoutFlattenAndLinear() {
  return {RemoveText(testing::kFlat), RemoveText(testing::kFc), RemoveText(testing::kLif2),
          {"input: \"spike2\"", "input: \"spike1\""}};
}

struct RejectionCase {
  std::string name;
  std::vector<Edit> edits;
  std::vector<std::string> expected;  // substrings of the message (which must start with the path)
};

std::vector<RejectionCase> SensorCases() {
  return {
      {"num_taxels_zero", {{"num_taxels: 4", "num_taxels: 0"}},
       {"sensor, field 'num_taxels': expected 1..1073741824, found 0"}},
      {"num_taxels_absurd", {{"num_taxels: 4", "num_taxels: 4000000000"}},
       {"sensor, field 'num_taxels': expected 1..1073741824, found 4000000000"}},
      {"positions_count_mismatch", {RemoveText("positions { x: 1 y: 1 }")},
       {"sensor, field 'positions': expected 4 positions (one per taxel), found 3"}},
      {"positions_mixed_2d_3d", {{"positions { x: 1 y: 1 }", "positions { x: 1 y: 1 z: 0 }"}},
       {"sensor, field 'positions': expected z on every taxel (3-D) or on none (2-D), found a mix"}},
      {"position_not_finite", {{"positions { x: 1 y: 1 }", "positions { x: 1 y: nan }"}},
       {"sensor, field 'positions[3]': expected finite coordinates within +-1e15, found a non-finite value"}},
      {"position_absurd", {{"positions { x: 1 y: 1 }", "positions { x: 1 y: 1e200 }"}},
       {"sensor, field 'positions[3]': expected finite coordinates within +-1e15, found 1e+200"}},
      {"no_graph", {RemoveText(testing::kEdges)},
       {"sensor, field 'graph': expected one of edges, knn or mst (a tag_conv or gcn_conv layer uses it), found none"}},
      {"edges_length_mismatch",
       {{"target: [1, 0, 2, 0, 3, 1, 3, 2]", "target: [1, 0, 2, 0, 3, 1, 3]"}},
       {"sensor, field 'edges': expected as many targets as sources (8), found 7 targets"}},
      {"edge_source_out_of_range",
       {{"source: [0, 1, 0, 2, 1, 3, 2, 3]", "source: [0, 1, 0, 2, 1, 3, 2, 4]"}},
       {"sensor, field 'edges.source[7]': expected a taxel index below 4, found 4"}},
      {"edge_target_out_of_range",
       {{"target: [1, 0, 2, 0, 3, 1, 3, 2]", "target: [1, 0, 9, 0, 3, 1, 3, 2]"}},
       {"sensor, field 'edges.target[2]': expected a taxel index below 4, found 9"}},
      {"knn_k_zero", {{testing::kEdges, "knn { k: 0 }\n"}},
       {"sensor, field 'knn.k': expected 1..3, found 0"}},
      {"knn_k_not_below_taxels", {{testing::kEdges, "knn { k: 4 }\n"}},
       {"sensor, field 'knn.k': expected 1..3, found 4"}},
      {"knn_without_positions", {{testing::kEdges, "knn { k: 2 }\n"}, RemoveText(testing::kPositions)},
       {"sensor, field 'positions': expected taxel positions for a knn or mst graph rule, found none"}},
      {"mst_without_positions", {{testing::kEdges, "mst { root: 0 }\n"}, RemoveText(testing::kPositions)},
       {"sensor, field 'positions': expected taxel positions for a knn or mst graph rule, found none"}},
      {"mst_root_out_of_range", {{testing::kEdges, "mst { root: 4 }\n"}},
       {"sensor, field 'mst.root': expected a taxel index below 4, found 4"}},
      {"mst_negative_radius", {{testing::kEdges, "mst { root: 0 radius: -0.5 }\n"}},
       {"sensor, field 'mst.radius': expected a finite distance >= 0, found -0.5"}},
      {"mst_infinite_radius", {{testing::kEdges, "mst { root: 0 radius: inf }\n"}},
       {"sensor, field 'mst.radius': expected a finite distance >= 0, found inf"}},
  };
}

std::vector<RejectionCase> InputCases() {
  return {
      {"input_name_empty", {{"name: \"events\" taxels", "name: \"\" taxels"}},
       {"input, field 'name': expected a name for the input, found an empty name"}},
      {"input_taxels_mismatch", {{"taxels: 4 channels", "taxels: 5 channels"}},
       {"input, field 'taxels': expected 4 (sensor.num_taxels), found 5"}},
      {"input_channels_zero", {{"channels: 2 time_bins", "channels: 0 time_bins"}},
       {"input, field 'channels': expected 1..16384, found 0"}},
      {"input_channels_absurd", {{"channels: 2 time_bins", "channels: 16385 time_bins"}},
       {"input, field 'channels': expected 1..16384, found 16385"}},
      {"input_time_bins_zero", {{"time_bins: 10", "time_bins: 0"}},
       {"input, field 'time_bins': expected 1..1048576, found 0"}},
      {"input_time_bins_absurd", {{"time_bins: 10", "time_bins: 1048577"}},
       {"input, field 'time_bins': expected 1..1048576, found 1048577"}},
      // Each factor within its own bound, the product not: 4 x 16384 x 2^20 = 2^36 values.
      {"input_values_per_sample_absurd", {{"channels: 2 time_bins: 10", "channels: 16384 time_bins: 1048576"}},
       {"input, field 'taxels x channels x time_bins': expected at most 2147483648 values per sample, found "
        "68719476736 (65536 x 1048576)"}},
      {"input_kind_unspecified", {RemoveText(" kind: BINARY_SPIKES")},
       {"input, field 'kind': expected BINARY_SPIKES or REAL_VALUES, found none"}},
  };
}

std::vector<RejectionCase> GraphOfLayersCases() {
  return {
      {"layer_without_kind", {RemoveText(" flatten {}")},
       {"layer 'flat' ((none)): expected a layer kind (temporal_max_pool, tag_conv, batch_norm, lif, "
        "linear, flatten, spike_rate, voting, hypergraph_conv, gcn_conv, relu, sigmoid, feature_max_pool, "
        "concat, cheb_conv), found none"}},
      {"layer_name_empty", {{"name: \"flat\"", "name: \"\""}},
       {"layer 2, field 'name': expected a layer name, found an empty name"}},
      {"layer_name_duplicate", {{"name: \"flat\"", "name: \"spike1\""}},
       {"layer 2, field 'name': expected a unique name, found 'spike1' used twice"}},
      {"layer_named_like_input", {{"name: \"flat\"", "name: \"events\""}},
       {"layer 2, field 'name': expected a name other than an input's, found 'events'"}},
      {"dangling_input", {{"input: \"flat\"", "input: \"flatt\""}},
       {"layer 'fc', field 'input': expected a model input ('events') or a layer name, found "
        "'flatt', which is neither (dangling input)"}},
      {"cycle", {{"input: \"events\"\n", "input: \"spike1\"\n"}},
       {"layer 'conv', field 'input': expected a path back to a model input, found a cycle through 'spike1'"}},
      {"self_cycle", {{"input: \"flat\"", "input: \"fc\""}},
       {"layer 'fc', field 'input': expected a path back to a model input, found a cycle "
        "through 'fc'"}},
      {"branching", {AppendLayer("layers { name: \"extra\" input: \"spike1\" flatten {} }\n")},
       {"layer 'extra': expected every layer to lead to the output 'rate', found a second output "
        "(nothing reads this layer)"}},
      {"no_layers",
       {RemoveText(testing::kConv), RemoveText(testing::kLif1), RemoveText(testing::kFlat),
        RemoveText(testing::kFc), RemoveText(testing::kLif2), RemoveText(testing::kRate)},
       {"field 'layers': expected at least one layer, found none"}},
      {"output_not_last", {{testing::kOutput, "output: \"fc\"\n"}},
       {"field 'output': expected a layer no other layer reads, found 'fc', read by 'spike2'"}},
      {"output_unknown", {{testing::kOutput, "output: \"logits\"\n"}},
       {"field 'output': expected a layer name, found 'logits'"}},
      {"no_readout", {RemoveText(testing::kRate), RemoveText(testing::kOutput)},
       {"layer 'spike2': expected the model to end in a readout (spike_rate or voting) giving one "
        "score per class, found [2] x 10 steps binary"}},
      {"num_classes_mismatch", {{"num_classes: 2\n", "num_classes: 3\n"}},
       {"field 'num_classes': expected 2 (the output's size), found 3"}},
  };
}

std::vector<RejectionCase> PoolAndConvCases() {
  const std::string conv = "layer 'conv' (tag_conv), field ";
  return {
      {"pool_window_zero", testing::WithPool(PoolLayer("0", "1")),
       {"layer 'pool' (temporal_max_pool), field 'window': expected >= 1, found 0"}},
      {"pool_stride_zero", testing::WithPool(PoolLayer("2", "0")),
       {"layer 'pool' (temporal_max_pool), field 'stride': expected >= 1, found 0"}},
      {"pool_window_longer_than_input", testing::WithPool(PoolLayer("11", "1")),
       {"layer 'pool' (temporal_max_pool), field 'window': expected at most the 10 input time "
        "steps, found 11"}},
      {"pool_after_readout",
       {AppendLayer(PoolLayer("1", "1", "rate", "late_pool")), {testing::kOutput, "output: \"late_pool\"\n"}},
       {"layer 'late_pool' (temporal_max_pool), field 'input': expected values over time, found [2]"}},
      {"conv_k_above_16", {{"k: 1 in_channels", "k: 17 in_channels"}},
       {conv + "'k': expected 0..16, found 17"}},
      {"conv_in_channels_mismatch", {{"in_channels: 2 out", "in_channels: 3 out"}},
       {conv + "'in_channels': expected 2 (the input's channels), found 3"}},
      {"conv_out_channels_zero", {{"out_channels: 3", "out_channels: 0"}},
       {conv + "'out_channels': expected 1..16384, found 0"}},
      {"conv_normalization_unspecified", {RemoveText(" normalization: SYMMETRIC")},
       {conv + "'normalization': expected SYMMETRIC or NONE, found none"}},
      {"conv_wrong_number_of_hop_weights", {{"k: 1 in_channels", "k: 2 in_channels"}},
       {conv + "'hop_weights': expected 3 tensors (K+1), found 2"}},
      {"conv_hop_weight_shape",
       {{"hop_weights { shape: [3, 2] inline { values: [0.75", "hop_weights { shape: [2, 3] inline { values: [0.75"}},
       {conv + "'hop_weights[1]': expected shape [3, 2], found [2, 3] (inline)"}},
      {"conv_bias_shape", {{"bias { shape: [3]", "bias { shape: [1, 3]"}},
       {conv + "'bias': expected shape [3], found [1, 3] (inline)"}},
      {"conv_on_vectors",
       {{"input: \"flat\"", "input: \"conv2\""},
        AppendLayer("layers { name: \"conv2\" input: \"flat\" tag_conv { k: 0 in_channels: 12 "
                    "out_channels: 1 normalization: NONE hop_weights { shape: [1, 12] inline { "
                    "values: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0] } } } }\n")},
       {"layer 'conv2' (tag_conv), field 'input': expected per-step values [taxels, channels] over "
        "time, found [12] x 10 steps binary"}},
  };
}

std::vector<RejectionCase> BatchNormAndLifCases() {
  const std::string bn = "layer 'bn' (batch_norm), field ";
  const std::string lif = "layer 'spike1' (lif), field ";
  using testing::WithBatchNorm;
  return {
      {"bn_channels_mismatch", WithBatchNorm(BatchNormWith({{"channels: 3", "channels: 4"}})),
       {bn + "'channels': expected 3 (the input's last axis), found 4"}},
      {"bn_eps_zero", WithBatchNorm(BatchNormWith({{"eps: 1e-5", "eps: 0"}})),
       {bn + "'eps': expected a finite value > 0, found 0"}},
      {"bn_eps_negative", WithBatchNorm(BatchNormWith({{"eps: 1e-5", "eps: -0.25"}})),
       {bn + "'eps': expected a finite value > 0, found -0.25"}},
      {"bn_eps_infinite", WithBatchNorm(BatchNormWith({{"eps: 1e-5", "eps: inf"}})),
       {bn + "'eps': expected a finite value > 0, found inf"}},
      {"bn_alpha_zero", WithBatchNorm(BatchNormWith({{"alpha: 1", "alpha: 0"}})),
       {bn + "'alpha': expected > 0, found 0"}},
      {"bn_v_th_negative", WithBatchNorm(BatchNormWith({{"v_th: 0.5", "v_th: -0.5"}})),
       {bn + "'v_th': expected > 0, found -0.5"}},
      {"bn_missing_gamma",
       WithBatchNorm(BatchNormWith({RemoveText("    gamma { shape: [3] inline { values: [1, 0.5, 2] } }\n")})),
       {bn + "'gamma': expected a tensor of shape [3], found none"}},
      {"bn_beta_shape",
       WithBatchNorm(BatchNormWith({{"beta { shape: [3] inline { values: [0, 0.1, -0.1] } }",
                                     "beta { shape: [4] inline { values: [0, 0.1, -0.1, 0] } }"}})),
       {bn + "'beta': expected shape [3], found [4] (inline)"}},
      {"bn_negative_running_var",
       WithBatchNorm(BatchNormWith({{"values: [1, 2, 0.5]", "values: [1, -1, 0.5]"}})),
       {bn + "'running_var[1]': expected >= 0, found -1"}},
      {"bn_after_readout",
       {AppendLayer(testing::ApplyEdits(testing::kBatchNorm, {{"input: \"conv\"", "input: \"rate\""},
                                                              {"channels: 3", "channels: 2"}})),
        {testing::kOutput, "output: \"bn\"\n"}},
       {bn + "'input': expected values over time, found [2]"}},
      {"lif_decay_above_one", {{"decay: 0.5 threshold: 1", "decay: 1.5 threshold: 1"}},
       {lif + "'decay': expected 0..1, found 1.5"}},
      {"lif_decay_negative", {{"decay: 0.5 threshold: 1", "decay: -0.5 threshold: 1"}},
       {lif + "'decay': expected 0..1, found -0.5"}},
      {"lif_threshold_zero", {{"threshold: 1 reset", "threshold: 0 reset"}},
       {lif + "'threshold': expected a finite value > 0, found 0"}},
      {"lif_threshold_infinite", {{"threshold: 1 reset", "threshold: inf reset"}},
       {lif + "'threshold': expected a finite value > 0, found inf"}},
      {"lif_reset_unspecified", {RemoveText(" reset: TO_ZERO")},
       {lif + "'reset': expected TO_ZERO or SUBTRACT, found none"}},
  };
}

std::vector<RejectionCase> LinearAndReadoutCases() {
  const std::string fc = "layer 'fc' (linear), field ";
  using testing::WithVote;
  return {
      {"linear_not_flattened", {RemoveText(testing::kFlat), {"input: \"flat\"", "input: \"spike1\""}},
       {fc + "'input': expected per-step feature vectors over time (flatten first), found [4, 3] x "
             "10 steps binary"}},
      {"linear_in_features_mismatch", {{"in_features: 12", "in_features: 13"}},
       {fc + "'in_features': expected 12 (the input's features), found 13"}},
      {"linear_out_features_zero", {{"out_features: 2", "out_features: 0"}},
       {fc + "'out_features': expected 1..4194304, found 0"}},
      {"linear_weight_shape", {{"weight { shape: [2, 12]", "weight { shape: [12, 2]"}},
       {fc + "'weight': expected shape [2, 12], found [12, 2] (inline)"}},
      {"linear_missing_weight", {RemoveText(testing::kFcWeight)},
       {fc + "'weight': expected a tensor of shape [2, 12], found none"}},
      {"linear_bias_shape", {{"bias { shape: [2]", "bias { shape: [2, 1]"}},
       {fc + "'bias': expected shape [2], found [2, 1] (inline)"}},
      {"spike_rate_on_matrix", WithoutFlattenAndLinear(),
       {"layer 'rate' (spike_rate), field 'input': expected per-step feature vectors over time, "
        "found [4, 3] x 10 steps binary"}},
      {"spike_rate_twice",
       {AppendLayer("layers { name: \"rate2\" input: \"rate\" spike_rate {} }\n"),
        {testing::kOutput, "output: \"rate2\"\n"}},
       {"layer 'rate2' (spike_rate), field 'input': expected per-step feature vectors over time, "
        "found [2]"}},
      {"voting_group_mismatch", WithVote(VoteLayer("1", "3")),
       {"layer 'vote' (voting), field 'num_classes * group_size': expected 2 (the input's size), "
        "found 3"}},
      {"voting_zero_classes", WithVote(VoteLayer("0", "2")),
       {"layer 'vote' (voting), field 'num_classes': expected >= 1, found 0"}},
      {"voting_zero_group", WithVote(VoteLayer("1", "0")),
       {"layer 'vote' (voting), field 'group_size': expected >= 1, found 0"}},
      {"voting_on_time_series",
       {RemoveText(testing::kRate), AppendLayer(VoteLayer("1", "2", "spike2")),
        {testing::kOutput, "output: \"vote\"\n"}, {"num_classes: 2\n", "num_classes: 1\n"}},
       {"layer 'vote' (voting), field 'input': expected a rate vector (after spike_rate), found [2] "
        "x 10 steps binary"}},
      {"voting_after_voting",
       {AppendLayer(VoteLayer("2", "1") + VoteLayer("1", "2", "vote", "vote2")),
        {testing::kOutput, "output: \"vote2\"\n"}, {"num_classes: 2\n", "num_classes: 1\n"}},
       {"layer 'vote2' (voting), field 'input': expected a rate vector (after spike_rate), found "
        "the scores of voting layer 'vote'"}},
  };
}

std::vector<RejectionCase> AllCases() {
  std::vector<RejectionCase> all;
  for (auto part : {SensorCases(), InputCases(), GraphOfLayersCases(), PoolAndConvCases(),
                    BatchNormAndLifCases(), LinearAndReadoutCases()}) {
    all.insert(all.end(), part.begin(), part.end());
  }
  return all;
}

void PrintTo(const RejectionCase& c, std::ostream* os) { *os << c.name; }

class ValidateRejects : public ::testing::TestWithParam<RejectionCase> {};

TEST_P(ValidateRejects, NamesFileFieldExpectedAndFound) {
  const RejectionCase& c = GetParam();
  auto model = ir::ImportModelText(TinyModelWith(c.edits), kTinyPath);
  ASSERT_TRUE(model.ok()) << "the mutation must import (it tests validation): "
                          << model.status().message();
  auto analysis = ir::ValidateModel(*model);
  ASSERT_FALSE(analysis.ok()) << "accepted a model that breaks the rule";
  const std::string& message = analysis.status().message();
  EXPECT_EQ(message.rfind(kTinyPath + ": ", 0), 0u) << "message does not start with the path: " << message;
  for (const std::string& part : c.expected) {
    EXPECT_NE(message.find(part), std::string::npos) << "expected \"" << part << "\" in: " << message;
  }
}

INSTANTIATE_TEST_SUITE_P(Rules, ValidateRejects, ::testing::ValuesIn(AllCases()),
                         [](const auto& info) { return info.param.name; });

// ---------------------------------------------------------------------------------------------
// Valid models: what shape inference gives.

void ExpectShape(const ir::ValueShape& shape, std::vector<uint32_t> dims, uint32_t steps, bool binary,
                 const std::string& what) {
  EXPECT_EQ(shape.dims, dims) << what << ": " << shape.ToString();
  EXPECT_EQ(shape.time_steps, steps) << what << ": " << shape.ToString();
  EXPECT_EQ(shape.binary, binary) << what << ": " << shape.ToString();
}

TEST(ValidateModel, TinyModelShapes) {
  const ir::Model model = ImportOrDie(testing::TinyModelText());
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->order, (std::vector<size_t>{0, 1, 2, 3, 4, 5}));
  ASSERT_EQ(analysis->shapes.size(), 6u);
  ExpectShape(analysis->input_shape, {4, 2}, 10, true, "input");
  ExpectShape(analysis->shapes[0], {4, 3}, 10, false, "conv");
  ExpectShape(analysis->shapes[1], {4, 3}, 10, true, "spike1");
  ExpectShape(analysis->shapes[2], {12}, 10, true, "flat");
  ExpectShape(analysis->shapes[3], {2}, 10, false, "fc");
  ExpectShape(analysis->shapes[4], {2}, 10, true, "spike2");
  ExpectShape(analysis->shapes[5], {2}, 0, false, "rate");
}

TEST(ValidateModel, OrderFollowsInputsNotFilePosition) {
  const std::string text = testing::kHeader + "sensor {\n  name: \"square\"\n  num_taxels: 4\n  " +
                           testing::kPositions + "  " + testing::kEdges + "}\n" + testing::kInput +
                           testing::kRate + testing::kLif2 + testing::kFc + testing::kFlat +
                           testing::kLif1 + testing::kConv;
  const ir::Model model = ImportOrDie(text);
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->order, (std::vector<size_t>{5, 4, 3, 2, 1, 0}));
  ExpectShape(analysis->shapes[0], {2}, 0, false, "rate (listed first)");
  ExpectShape(analysis->shapes[5], {4, 3}, 10, false, "conv (listed last)");
}

TEST(ValidateModel, MessagesNameAnUnnamedModel) {
  ir::Model model = ImportOrDie(TinyModelWith({{"num_taxels: 4", "num_taxels: 0"}}));
  model.source_path.clear();
  auto analysis = ir::ValidateModel(model);
  ASSERT_FALSE(analysis.ok());
  EXPECT_EQ(analysis.status().message().rfind("<model>: sensor, field 'num_taxels'", 0), 0u)
      << analysis.status().message();
}

struct PoolCase {
  uint32_t window, stride, time_bins;
  uint32_t expected_steps;  // floor((T - window) / stride) + 1, worked out by hand
};

void PrintTo(const PoolCase& c, std::ostream* os) {
  *os << "window " << c.window << ", stride " << c.stride << ", T " << c.time_bins;
}

class PoolShape : public ::testing::TestWithParam<PoolCase> {};

TEST_P(PoolShape, TimeStepsAfterPooling) {
  const PoolCase& c = GetParam();
  const std::string t = std::to_string(c.time_bins);
  const ir::Model model = ImportOrDie(TinyModelWith(Concat(
      testing::WithPool(PoolLayer(std::to_string(c.window), std::to_string(c.stride))),
      {{"time_bins: 10", "time_bins: " + t}})));
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  ASSERT_EQ(analysis->order.front(), 6u);  // the appended pool layer comes first
  ExpectShape(analysis->shapes[6], {4, 2}, c.expected_steps, true, "pool");
  ExpectShape(analysis->shapes[0], {4, 3}, c.expected_steps, false, "conv after pool");
  ExpectShape(analysis->shapes[3], {2}, c.expected_steps, false, "fc");
  ExpectShape(analysis->shapes[5], {2}, 0, false, "rate");
}

INSTANTIATE_TEST_SUITE_P(Windows, PoolShape,
                         ::testing::Values(PoolCase{3, 2, 10, 4}, PoolCase{10, 1, 10, 1},
                                           PoolCase{10, 7, 10, 1}, PoolCase{4, 3, 10, 3},
                                           PoolCase{1, 1, 10, 10}, PoolCase{2, 5, 10, 2},
                                           PoolCase{5, 2, 250, 123}, PoolCase{5, 2, 11, 4}));

TEST(ValidateModel, BatchNormKeepsShapeAndDropsBinary) {
  const ir::Model model = ImportOrDie(TinyModelWith(testing::WithBatchNorm()));
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->order, (std::vector<size_t>{0, 6, 1, 2, 3, 4, 5}));
  ExpectShape(analysis->shapes[6], {4, 3}, 10, false, "bn");
}

TEST(ValidateModel, VotingReadout) {
  for (auto [classes, group, expected] : {std::tuple{"1", "2", 1u}, {"2", "1", 2u}}) {
    const ir::Model model = ImportOrDie(TinyModelWith(
        {testing::AppendLayer(VoteLayer(classes, group)), {testing::kOutput, "output: \"vote\"\n"},
         {"num_classes: 2\n", std::string("num_classes: ") + classes + "\n"}}));
    auto analysis = ir::ValidateModel(model);
    ASSERT_TRUE(analysis.ok()) << analysis.status().message();
    ExpectShape(analysis->shapes[6], {expected}, 0, false, "vote");
  }
}

TEST(ValidateModel, RealValuedInputIsNotBinary) {
  const ir::Model model = ImportOrDie(TinyModelWith({{"kind: BINARY_SPIKES", "kind: REAL_VALUES"}}));
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  ExpectShape(analysis->input_shape, {4, 2}, 10, false, "input");
  ExpectShape(analysis->shapes[2], {12}, 10, true, "flat of spikes");
}

// The limits of each rule are themselves valid: the rules reject only what they say.
TEST(ValidateModel, BoundaryValuesAreAccepted) {
  const std::vector<std::pair<std::string, std::vector<Edit>>> cases = {
      {"knn k = taxels - 1", {{testing::kEdges, "knn { k: 3 }\n"}}},
      {"mst last root, radius", {{testing::kEdges, "mst { root: 3 radius: 1.5 }\n"}}},
      {"3-D positions",
       {{testing::kPositions,
         "positions { x: 0 y: 0 z: 1 } positions { x: 1 y: 0 z: 1 } positions { x: 0 y: 1 z: 1 } "
         "positions { x: 1 y: 1 z: 0 }\n"}}},
      {"no edges at all", {{testing::kEdges, "edges {}\n"}}},
      {"decay 0", {{"decay: 0.5 threshold: 1", "decay: 0 threshold: 1"}}},
      {"decay 1", {{"decay: 0.5 threshold: 1", "decay: 1 threshold: 1"}}},
      {"no bias", {RemoveText("    bias { shape: [3] inline { values: [0.1, 0.2, 0.3] } }\n")}},
      {"no output name", {RemoveText(testing::kOutput)}},
      {"no num_classes", {RemoveText("num_classes: 2\n")}},
      {"pool window = T", testing::WithPool(PoolLayer("10", "1"))},
  };
  for (const auto& [label, edits] : cases) {
    auto model = ir::ImportModelText(TinyModelWith(edits), kTinyPath);
    ASSERT_TRUE(model.ok()) << label << ": " << model.status().message();
    auto analysis = ir::ValidateModel(*model);
    EXPECT_TRUE(analysis.ok()) << label << ": " << analysis.status().message();
  }
}

// Products of sizes that are each within their own bound (taxels, channels, time bins, k) but
// together would allocate more than the plan can index or memory holds. Built in memory: a
// file with 2^20 taxels would be large, and validation must refuse it before any allocation.
TEST(ValidateModel, ProductsOfSizesAreBounded) {
  struct Case {
    std::string name;
    std::function<void(ir::Model&)> mutate;
    std::string expected;
  };
  // The tiny model on n taxels (its 8 edges join the first four; no positions).
  auto with_taxels = [](ir::Model& m, uint32_t n) {
    m.sensor.num_taxels = n;
    m.sensor.positions.clear();
    m.inputs[0].taxels = n;
  };
  auto conv = [](ir::Model& m) -> ir::TagConv& { return std::get<ir::TagConv>(m.layers[0].kind); };
  const std::vector<Case> cases = {
      // 8 edges + 2^30 taxels (one self loop each) > 2^30 nonzeros.
      {"edges and taxels", [&](ir::Model& m) { with_taxels(m, 1u << 30); },
       "sensor, field 'edges': expected at most 1073741824 directed edges and taxels together (the graph "
       "operator's nonzeros, a self loop per taxel), found 8 edges on 1073741824 taxels"},
      // (2^30 - 65536) / (2 x 65536) = 8191.5: k = 8192 would make 2^30 directed edges.
      {"knn k times taxels",
       [&](ir::Model& m) {
         with_taxels(m, 65536);
         m.sensor.positions.assign(65536, {0.0, 0.0, 0.0});
         m.sensor.graph = ir::KnnRule{8192};
       },
       "sensor, field 'knn.k': expected at most 8191 on 65536 taxels"},
      // 2^21 taxels x 16 channels = 2^25 values per step > 2^24.
      {"input taxels x channels", [&](ir::Model& m) { with_taxels(m, 1u << 21); m.inputs[0].channels = 16; },
       "input, field 'taxels x channels': expected at most 16777216 values per time step, found 33554432 "
       "(2097152 x 16)"},
      // 2^20 taxels x 32 output channels = 2^25 per step.
      {"conv output per step", [&](ir::Model& m) { with_taxels(m, 1u << 20); conv(m).out_channels = 32; },
       "layer 'conv' (tag_conv), field 'out_channels': expected at most 16777216 output values per time step or "
       "frame (taxels x channels), found 33554432 (1048576 x 32)"},
      // The input, 2^20 x 2 x 1000 = 2.10e9, fits 2^31; the conv's 2^20 x 3 x 1000 = 3.15e9 does not.
      {"conv output per sample", [&](ir::Model& m) { with_taxels(m, 1u << 20); m.inputs[0].time_bins = 1000; },
       "layer 'conv' (tag_conv), field 'out_channels': expected at most 2147483648 output values per sample "
       "(taxels x channels x time steps), found 3145728000 (1048576 x 3 x 1000)"},
      // 17 hops x 16384 x 16384 = 4.56e9 weights, each channel count within 1..16384.
      {"conv hop weights",
       [&](ir::Model& m) {
         m.inputs[0].channels = 16384;
         conv(m).in_channels = conv(m).out_channels = 16384;
         conv(m).k = 16;
       },
       "layer 'conv' (tag_conv), field 'hop_weights': expected at most 2147483648 weights in all ((K+1) x in x "
       "out), found 4563402752 (17 x 16384 x 16384)"},
      // Flatten gives 3 x 2^20 = 3145728 features (within 2^22); x 1024 outputs = 3.2e9 weights.
      {"linear weights",
       [&](ir::Model& m) {
         with_taxels(m, 1u << 20);
         auto& fc = std::get<ir::Linear>(m.layers[3].kind);
         fc.in_features = 3u << 20;
         fc.out_features = 1024;
       },
       "layer 'fc' (linear), field 'in_features x out_features': expected at most 2147483648 weights, found "
       "3221225472 (3145728 x 1024)"},
  };
  for (const Case& c : cases) {
    ir::Model model = ImportOrDie(testing::TinyModelText());
    c.mutate(model);
    auto analysis = ir::ValidateModel(model);
    ASSERT_FALSE(analysis.ok()) << c.name << ": accepted";
    EXPECT_NE(analysis.status().message().find(c.expected), std::string::npos)
        << c.name << ": expected \"" << c.expected << "\" in: " << analysis.status().message();
  }
  // The bounds themselves are accepted: an input of 2^20 taxels x 16 channels is 2^24 values per
  // step; the conv's 3 x 2^20 outputs flatten into 3145728 features, within 2^22.
  ir::Model at_bound = ImportOrDie(testing::TinyModelText());
  with_taxels(at_bound, 1u << 20);
  at_bound.inputs[0].channels = 16;
  conv(at_bound).in_channels = 16;
  conv(at_bound).hop_weights[0].shape = conv(at_bound).hop_weights[1].shape = {3, 16};
  std::get<ir::Linear>(at_bound.layers[3].kind).in_features = 3u << 20;
  std::get<ir::Linear>(at_bound.layers[3].kind).weight.shape = {2, 3u << 20};
  auto analysis = ir::ValidateModel(at_bound);
  EXPECT_TRUE(analysis.ok()) << analysis.status().message();
}

TEST(ValidateModel, ConvWithSixteenHops) {
  std::string hops;
  for (int h = 0; h <= 16; ++h) hops += "    hop_weights { shape: [3, 2] inline { values: [1, 2, 3, 4, 5, 6] } }\n";
  const std::string conv =
      "layers {\n  name: \"conv\"\n  input: \"events\"\n  tag_conv {\n"
      "    k: 16 in_channels: 2 out_channels: 3 normalization: NONE add_self_loops: true\n" +
      hops + "  }\n}\n";
  const ir::Model model = ImportOrDie(TinyModelWith({{testing::kConv, conv}}));
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  const auto& tag = std::get<ir::TagConv>(model.layers[0].kind);
  EXPECT_EQ(tag.hop_weights.size(), 17u);
  EXPECT_FALSE(tag.symmetric_normalization);
  EXPECT_TRUE(tag.add_self_loops);
  EXPECT_FALSE(tag.bias.present);
}

}  // namespace
}  // namespace taxel
