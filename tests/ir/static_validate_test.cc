// Static (one frame per sample) models: validation of the sensor's patches and hypergraphs, the
// several inputs, the layer DAG and the static layers (one rejection test per rule, a mutation of
// a tiny static model and the message it must give); import of sensor_file; export round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ir/model_export.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "support/tensor_io.h"
#include "tests/ir/tiny_model.h"
#include "tests/temp_dir.h"

namespace taxel {
namespace {

using testing::ApplyEdits;
using testing::Edit;
using testing::RemoveText;
using testing::TempDir;

const std::string kStaticPath = "/taxel-test/models/static_tiny.pbtxt";

// 4 taxels; patches p0 = {0, 1} (a 1 x 2 grid) and p1 = {2, 3}; hypergraph H = one hyperedge per
// patch plus the explicit hyperedge "bridge" {1, 2} of weight 0.5.
const std::string kStaticHeader =
    "ir_version: 2\n"
    "producer: \"test\"\n"
    "name: \"static_tiny\"\n"
    "description: \"a tiny HGCN\"\n"
    "execution: STATIC\n"
    "num_classes: 2\n";
const std::string kPatch0 = "  patches { name: \"p0\" taxels: [0, 1] rows: 1 cols: 2 }\n";
const std::string kPatch1 = "  patches { name: \"p1\" taxels: [2, 3] }\n";
const std::string kBridge = "    hyperedges { name: \"bridge\" description: \"p0 to p1\" taxels: [1, 2] weight: 0.5 }\n";
const std::string kHypergraph =
    "  hypergraphs {\n"
    "    name: \"H\"\n"
    "    description: \"one per patch and a bridge\"\n"
    "    hyperedge_per_patch: true\n" +
    kBridge +
    "  }\n";
const std::string kStaticSensorBody =
    "  name: \"two_patches\"\n"
    "  num_taxels: 4\n" +
    kPatch0 + kPatch1 + kHypergraph;
const std::string kStaticSensor = "sensor {\n" + kStaticSensorBody + "}\n";
const std::string kInputX = "inputs { name: \"x\" taxels: 4 channels: 3 kind: REAL_VALUES }\n";
const std::string kInputJoints = "inputs { name: \"joints\" features: 2 kind: REAL_VALUES }\n";
const std::string kHconvWeight =
    "    weight { shape: [4, 3] inline { values: [0.5, -0.25, 1, 0.125, -1, 2, 0.75, 0.25, -0.5, 1.5, 0, -2] } }\n";
const std::string kHconvBias = "    bias { shape: [4] inline { values: [0.1, -0.2, 0.3, 0] } }\n";
const std::string kHconv =
    "layers {\n"
    "  name: \"hconv\"\n"
    "  input: \"x\"\n"
    "  hypergraph_conv {\n"
    "    hypergraph: \"H\" in_channels: 3 out_channels: 4 normalization: SYMMETRIC\n" +
    kHconvWeight + kHconvBias +
    "  }\n"
    "}\n";
const std::string kRelu = "layers { name: \"relu\" input: \"hconv\" relu {} }\n";
const std::string kPool = "layers { name: \"pool\" input: \"relu\" feature_max_pool { ratio: 2 } }\n";
const std::string kFlat = "layers { name: \"flat\" input: \"pool\" flatten {} }\n";
const std::string kCat = "layers { name: \"cat\" inputs: [\"flat\", \"joints\"] concat {} }\n";
const std::string kFcWeight =
    "    weight { shape: [2, 10] inline { values: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7, -0.8, 0.9, -1,\n"
    "      -0.05, 0.15, -0.25, 0.35, -0.45, 0.55, -0.65, 0.75, -0.85, 0.95] } }\n";
const std::string kFc =
    "layers {\n"
    "  name: \"fc\"\n"
    "  input: \"cat\"\n"
    "  linear {\n"
    "    in_features: 10 out_features: 2\n" +
    kFcWeight +
    "    bias { shape: [2] inline { values: [0.05, -0.05] } }\n"
    "  }\n"
    "}\n";
const std::string kProb = "layers { name: \"prob\" input: \"fc\" sigmoid {} }\n";
const std::string kStaticOutput = "output: \"prob\"\n";

std::string StaticModelText() {
  return kStaticHeader + kStaticSensor + kInputX + kInputJoints + kHconv + kRelu + kPool + kFlat + kCat + kFc +
         kProb + kStaticOutput;
}
std::string StaticModelWith(const std::vector<Edit>& edits) { return ApplyEdits(StaticModelText(), edits); }
Edit AppendStaticLayer(const std::string& layer) { return {kStaticOutput, layer + kStaticOutput}; }

ir::Model ImportStatic(const std::string& text, const std::string& path = kStaticPath) {
  auto model = ir::ImportModelText(text, path);
  EXPECT_TRUE(model.ok()) << model.status().message();
  return model.ok() ? std::move(model).value() : ir::Model{};
}

void ExpectMessageHas(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "expected \"" << part << "\" in: " << message;
  }
}

void ExpectShape(const ir::ValueShape& shape, std::vector<uint32_t> dims, const std::string& what) {
  EXPECT_EQ(shape.dims, dims) << what << ": " << shape.ToString();
  EXPECT_EQ(shape.time_steps, 0u) << what << ": " << shape.ToString();
  EXPECT_FALSE(shape.binary) << what << ": " << shape.ToString();
}

// ---------------------------------------------------------------------------------------------
// The valid model.

TEST(StaticValidate, TinyStaticModelValidatesWithHandWorkedShapes) {
  const ir::Model model = ImportStatic(StaticModelText());
  ASSERT_TRUE(model.is_static());
  ASSERT_EQ(model.inputs.size(), 2u);
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  // File order is already topological.
  EXPECT_EQ(analysis->order, (std::vector<size_t>{0, 1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(analysis->output, 6u);
  ASSERT_EQ(analysis->input_shapes.size(), 2u);
  ExpectShape(analysis->input_shapes[0], {4, 3}, "x");
  ExpectShape(analysis->input_shapes[1], {2}, "joints");
  ExpectShape(analysis->shapes[0], {4, 4}, "hconv: [4 taxels, 4 out_channels]");
  ExpectShape(analysis->shapes[1], {4, 4}, "relu");
  ExpectShape(analysis->shapes[2], {4, 2}, "pool: 4 / ratio 2");
  ExpectShape(analysis->shapes[3], {8}, "flat: 4 * 2");
  ExpectShape(analysis->shapes[4], {10}, "cat: 8 + 2");
  ExpectShape(analysis->shapes[5], {2}, "fc");
  ExpectShape(analysis->shapes[6], {2}, "prob");
}

TEST(StaticValidate, ImportReadsTheStaticFields) {
  const ir::Model model = ImportStatic(StaticModelText());
  EXPECT_EQ(model.ir_version, 2u);
  EXPECT_EQ(model.execution, ir::Execution::kStatic);
  EXPECT_EQ(model.inputs[1].name, "joints");
  EXPECT_EQ(model.inputs[1].features, 2u);
  EXPECT_EQ(model.inputs[1].taxels, 0u);
  ASSERT_EQ(model.sensor.patches.size(), 2u);
  EXPECT_EQ(model.sensor.patches[0].taxels, (std::vector<uint32_t>{0, 1}));
  EXPECT_EQ(model.sensor.patches[0].rows, 1u);
  EXPECT_EQ(model.sensor.patches[0].cols, 2u);
  EXPECT_EQ(model.sensor.patches[1].rows, 0u);
  ASSERT_EQ(model.sensor.hypergraphs.size(), 1u);
  const ir::Hypergraph& h = model.sensor.hypergraphs[0];
  EXPECT_TRUE(h.hyperedge_per_patch);
  ASSERT_EQ(h.hyperedges.size(), 1u);
  EXPECT_EQ(h.hyperedges[0].taxels, (std::vector<uint32_t>{1, 2}));
  EXPECT_EQ(h.hyperedges[0].weight, 0.5f);
  EXPECT_FALSE(h.patches_resolved());
  const ir::Layer& cat = model.layers[4];
  EXPECT_EQ(cat.inputs, (std::vector<std::string>{"flat", "joints"}));
  const auto& conv = std::get<ir::HypergraphConv>(model.layers[0].kind);
  EXPECT_EQ(conv.hypergraph, "H");
  EXPECT_EQ(conv.normalization, ir::HypergraphNormalization::kSymmetric);
}

TEST(StaticValidate, HyperedgeWeightDefaultsToOne) {
  const ir::Model model = ImportStatic(StaticModelWith({{" weight: 0.5 }", " }"}}));
  EXPECT_EQ(model.sensor.hypergraphs[0].hyperedges[0].weight, 1.f);
  EXPECT_TRUE(ir::ValidateModel(model).ok());
}

// ---------------------------------------------------------------------------------------------
// Rejections: every rule, with the file, the place and the field, expected and found.

struct StaticCase {
  std::string name;
  std::vector<Edit> edits;
  std::vector<std::string> expected;  // substrings of the message (which must start with the path)
};
void PrintTo(const StaticCase& c, std::ostream* os) { *os << c.name; }

std::vector<StaticCase> PatchCases() {
  const std::string s = "sensor, field ";
  return {
      {"patch_taxel_out_of_range", {{"taxels: [2, 3] }", "taxels: [2, 4] }"}},
       {s + "'patches[1] 'p1'.taxels[1]': expected a taxel index below 4, found 4"}},
      {"patch_taxel_twice", {{"taxels: [2, 3] }", "taxels: [2, 2] }"}},
       {s + "'patches[1] 'p1'.taxels[1]': expected each taxel once, found taxel 2 twice"}},
      {"patch_rows_cols_mismatch", {{"rows: 1 cols: 2", "rows: 2 cols: 2"}},
       {s + "'patches[0] 'p0'.rows x cols': expected 2 (its taxels), found 4"}},
      {"patch_only_rows", {{"rows: 1 cols: 2", "rows: 2"}},
       {s + "'patches[0] 'p0'.rows x cols': expected 2 (its taxels), found 0"}},
      {"patch_without_taxels", {{"taxels: [2, 3] }", "}"}},
       {s + "'patches[1] 'p1'': expected at least one taxel, found none"}},
      {"patch_name_empty", {{"name: \"p1\"", "name: \"\""}},
       {s + "'patches[1].name': expected a patch name, found an empty name"}},
      {"patch_name_duplicate", {{"name: \"p1\"", "name: \"p0\""}},
       {s + "'patches[1].name': expected a unique patch name, found 'p0' used twice"}},
  };
}

std::vector<StaticCase> HypergraphCases() {
  const std::string he = "sensor, field 'hypergraph 'H', hyperedges[0] 'bridge'";
  const std::string second_h = "  hypergraphs { name: \"H\" hyperedges { taxels: [0] } }\n";
  return {
      {"hyperedge_absent_taxel", {{"taxels: [1, 2] weight", "taxels: [1, 7] weight"}},
       {he + ".taxels[1]': expected a taxel index below 4, found 7 (no such taxel)"}},
      {"hyperedge_taxel_twice", {{"taxels: [1, 2] weight", "taxels: [1, 2, 1] weight"}},
       {he + ".taxels[2]': expected each taxel once, found taxel 1 twice"}},
      {"hyperedge_patch_twice", {{"taxels: [1, 2] weight", "taxels: [1, 2] patches: [\"p0\", \"p0\"] weight"}},
       {he + ".patches': expected each patch once, found 'p0' twice"}},
      {"hyperedge_name_duplicate", {{kBridge, kBridge + kBridge}},
       {"sensor, field 'hypergraph 'H', hyperedges[1].name': expected a unique hyperedge name (or none), other "
        "than the patches', found 'bridge' used twice"}},
      {"hyperedge_named_as_a_patch", {{"name: \"bridge\"", "name: \"p1\""}},
       {"sensor, field 'hypergraph 'H', hyperedges[0].name': expected a unique hyperedge name (or none), other "
        "than the patches', found 'p1' used twice"}},
      {"hyperedge_empty", {{"taxels: [1, 2] weight", "weight"}},
       {he + "': expected at least one taxel or patch, found an empty hyperedge"}},
      {"hyperedge_unknown_patch", {{"taxels: [1, 2] weight", "taxels: [1, 2] patches: [\"p0\", \"p9\"] weight"}},
       {he + ".patches': expected the name of one of the sensor's patches, found 'p9'"}},
      {"hyperedge_weight_zero", {{"weight: 0.5", "weight: 0"}},
       {he + ".weight': expected a finite weight > 0, found 0"}},
      {"hyperedge_weight_negative", {{"weight: 0.5", "weight: -2"}},
       {he + ".weight': expected a finite weight > 0, found -2"}},
      {"hyperedge_weight_nan", {{"weight: 0.5", "weight: nan"}},
       {he + ".weight': expected a finite weight > 0, found ", "nan"}},
      {"hyperedge_weight_infinite", {{"weight: 0.5", "weight: inf"}},
       {he + ".weight': expected a finite weight > 0, found inf"}},
      {"hypergraph_name_duplicate", {{kHypergraph, kHypergraph + second_h}},
       {"sensor, field 'hypergraphs[1].name': expected a unique hypergraph name, found 'H' used twice"}},
      {"hypergraph_name_empty", {{"name: \"H\"", "name: \"\""}},
       {"sensor, field 'hypergraphs[0].name': expected a hypergraph name, found an empty name"}},
      {"hyperedge_per_patch_without_patches", {RemoveText(kPatch0), RemoveText(kPatch1)},
       {"sensor, field 'hypergraph 'H'.hyperedge_per_patch': expected a sensor with patches, found no patches"}},
      {"hypergraph_without_hyperedges", {RemoveText("    hyperedge_per_patch: true\n"), RemoveText(kBridge)},
       {"sensor, field 'hypergraph 'H'.hyperedges': expected at least one hyperedge, found none"}},
  };
}

std::vector<StaticCase> InputCases() {
  std::string many_fields;
  for (int i = 0; i < 17; ++i) many_fields += " fields: \"f" + std::to_string(i) + "\"";
  return {
      {"input_field_empty", {{"channels: 3 kind: REAL_VALUES", "channels: 3 kind: REAL_VALUES fields: \"\""}},
       {"inputs[0] 'x', field 'fields[0]': expected a non-empty field name used once, found ''"}},
      {"input_field_twice",
       {{"channels: 3 kind: REAL_VALUES", "channels: 3 kind: REAL_VALUES fields: \"tactile\" fields: \"tactile\""}},
       {"inputs[0] 'x', field 'fields[1]': expected a non-empty field name used once, found 'tactile'"}},
      {"input_too_many_fields", {{"channels: 3 kind: REAL_VALUES", "channels: 3 kind: REAL_VALUES" + many_fields}},
       {"inputs[0] 'x', field 'fields': expected at most 16 data fields, found 17"}},
      {"input_taxels_not_sensor", {{"taxels: 4 channels: 3", "taxels: 5 channels: 3"}},
       {"inputs[0] 'x', field 'taxels': expected 4 (sensor.num_taxels), found 5"}},
      {"time_bins_on_static_input", {{"channels: 3 kind", "channels: 3 time_bins: 5 kind"}},
       {"inputs[0] 'x', field 'time_bins': expected none (a static model takes one frame per sample), found 5"}},
      {"time_bins_on_feature_input", {{"features: 2 kind", "features: 2 time_bins: 1 kind"}},
       {"inputs[1] 'joints', field 'time_bins': expected none (a static model takes one frame per sample), "
        "found 1"}},
      {"features_on_per_taxel_input", {{"channels: 3 kind", "channels: 3 features: 2 kind"}},
       {"inputs[0] 'x', field 'features': expected none for a per-taxel input (taxels, channels), found 2"}},
      {"input_name_duplicate", {{"name: \"joints\"", "name: \"x\""}},
       {"inputs[1] 'x', field 'name': expected a unique input name, found 'x' used twice"}},
      {"input_kind_missing", {{"features: 2 kind: REAL_VALUES", "features: 2"}},
       {"inputs[1] 'joints', field 'kind': expected BINARY_SPIKES or REAL_VALUES, found none"}},
      {"input_no_layer_reads", {{"inputs: [\"flat\", \"joints\"]", "inputs: [\"flat\"]"}},
       {"input 'joints': expected a layer to read it, found none"}},
  };
}

std::vector<StaticCase> LayerGraphCases() {
  return {
      {"cycle", {{"input: \"x\"\n", "input: \"relu\"\n"}},
       {"layer 'hconv', field 'input': expected a path back to a model input, found a cycle through 'relu'"}},
      {"second_output", {AppendStaticLayer("layers { name: \"extra\" input: \"relu\" sigmoid {} }\n")},
       {"layer 'extra': expected every layer to lead to the output 'prob', found a second output "
        "(nothing reads this layer)"}},
      {"dangling_input", {{"input: \"cat\"", "input: \"cats\""}},
       {"layer 'fc', field 'input': expected a model input ('x', 'joints') or a layer name, found 'cats', "
        "which is neither (dangling input)"}},
      {"two_inputs_on_non_concat", {{"input: \"hconv\" relu", "inputs: [\"hconv\", \"joints\"] relu"}},
       {"layer 'relu', field 'inputs': expected one input (only concat takes several), found 2 inputs"}},
      {"layer_without_input", {{"input: \"hconv\" relu", "relu"}},
       {"layer 'relu', field 'input': expected a model input ('x', 'joints') or a layer name, found '', "
        "which is neither (dangling input)"}},
      {"output_not_a_vector",
       {RemoveText(kInputJoints), RemoveText(kFlat), RemoveText(kCat), RemoveText(kFc), RemoveText(kProb),
        {kStaticOutput, "output: \"pool\"\n"}},
       {"layer 'pool': expected the model output to be a vector of scores (flatten first), found [4, 2]"}},
      {"num_classes_mismatch", {{"num_classes: 2\n", "num_classes: 5\n"}},
       {"field 'num_classes': expected 2 (the output's size), found 5"}},
      {"spiking_layer_in_static_model",
       {{"relu {}", "lif { decay: 0.5 threshold: 1 reset: TO_ZERO }"}},
       {"layer 'relu' (lif): expected a layer a static model runs (execution: STATIC takes one frame per "
        "sample), found a spiking-model layer"}},
      {"spike_rate_in_static_model", {{"sigmoid {}", "spike_rate {}"}},
       {"layer 'prob' (spike_rate): expected a layer a static model runs"}},
  };
}

std::vector<StaticCase> LayerCases() {
  const std::string hc = "layer 'hconv' (hypergraph_conv), field ";
  return {
      {"unknown_hypergraph", {{"hypergraph: \"H\"", "hypergraph: \"Z\""}},
       {hc + "'hypergraph': expected one of the sensor's hypergraphs (H), found 'Z'"}},
      {"missing_normalization", {RemoveText(" normalization: SYMMETRIC")},
       {hc + "'normalization': expected SYMMETRIC or PYG, found none"}},
      {"in_channels_mismatch", {{"in_channels: 3 out", "in_channels: 2 out"}},
       {hc + "'in_channels': expected 3 (the input's channels), found 2"}},
      {"out_channels_zero", {{"out_channels: 4", "out_channels: 0"}},
       {hc + "'out_channels': expected 1..16384, found 0"}},
      {"weight_shape_mismatch", {{"weight { shape: [4, 3]", "weight { shape: [3, 4]"}},
       {hc + "'weight': expected shape [4, 3], found [3, 4] (inline)"}},
      {"weight_missing", {RemoveText(kHconvWeight)}, {hc + "'weight': expected a tensor of shape [4, 3], found none"}},
      {"bias_shape_mismatch",
       {{"bias { shape: [4] inline { values: [0.1, -0.2, 0.3, 0] } }",
         "bias { shape: [3] inline { values: [0.1, -0.2, 0.3] } }"}},
       {hc + "'bias': expected shape [4], found [3] (inline)"}},
      // The conv reads the joint angles, x goes to the concat: both inputs are read, the conv is
      // refused for its input.
      {"conv_on_feature_input",
       {{"input: \"x\"\n", "input: \"joints\"\n"}, {"inputs: [\"flat\", \"joints\"]", "inputs: [\"flat\", \"x\"]"}},
       {hc + "'input': expected per-taxel features [4, channels], found [2]"}},
      {"concat_mismatched_shapes",
       {RemoveText(kFlat), {"inputs: [\"flat\", \"joints\"]", "inputs: [\"pool\", \"joints\"]"}},
       {"layer 'cat' (concat), field 'inputs[1]': expected the leading axes of inputs[0] [4, 2] (concat joins "
        "the last axis), found [2]"}},
      {"pool_ratio_not_dividing", {{"ratio: 2", "ratio: 3"}},
       {"layer 'pool' (feature_max_pool), field 'ratio': expected a divisor of the last axis of [4, 4], found 3"}},
      {"pool_ratio_zero", {{"ratio: 2", "ratio: 0"}},
       {"layer 'pool' (feature_max_pool), field 'ratio': expected >= 1, found 0"}},
      {"linear_on_matrix", {RemoveText(kFlat), RemoveText(kCat), {"input: \"cat\"", "input: \"pool\""},
                            RemoveText(kInputJoints)},
       {"layer 'fc' (linear), field 'input': expected a feature vector (flatten first), found [4, 2]"}},
      {"linear_in_features_mismatch", {{"in_features: 10", "in_features: 8"}},
       {"layer 'fc' (linear), field 'in_features': expected 10 (the input's features), found 8"}},
      {"gcn_conv_without_graph",
       {{"hypergraph_conv {\n    hypergraph: \"H\" in_channels: 3 out_channels: 4 normalization: SYMMETRIC\n",
         "gcn_conv {\n    in_channels: 3 out_channels: 4\n"}},
       {"sensor, field 'graph': expected one of edges, knn or mst (a tag_conv or gcn_conv layer uses it), "
        "found none"}},
  };
}

std::vector<StaticCase> AllStaticCases() {
  std::vector<StaticCase> all;
  for (auto part : {PatchCases(), HypergraphCases(), InputCases(), LayerGraphCases(), LayerCases()}) {
    all.insert(all.end(), part.begin(), part.end());
  }
  return all;
}

class StaticValidateRejects : public ::testing::TestWithParam<StaticCase> {};

TEST_P(StaticValidateRejects, NamesFileFieldExpectedAndFound) {
  const StaticCase& c = GetParam();
  auto model = ir::ImportModelText(StaticModelWith(c.edits), kStaticPath);
  ASSERT_TRUE(model.ok()) << "the mutation must import (it tests validation): " << model.status().message();
  auto analysis = ir::ValidateModel(*model);
  ASSERT_FALSE(analysis.ok()) << "accepted a model that breaks the rule";
  const std::string& message = analysis.status().message();
  EXPECT_EQ(message.rfind(kStaticPath + ": ", 0), 0u) << "message does not start with the path: " << message;
  ExpectMessageHas(message, c.expected);
}

INSTANTIATE_TEST_SUITE_P(Rules, StaticValidateRejects, ::testing::ValuesIn(AllStaticCases()),
                         [](const auto& info) { return info.param.name; });

// A static layer in a spiking model (the tiny spiking model of tiny_model.h, its flatten a relu).
// A static graph conv's output per frame is bounded like a spiking layer's per step: 5e6 taxels
// x 3 input channels (1.5e7) fit 2^24 values, the hypergraph conv's 4 outputs (2e7) do not.
// In memory: validation must refuse it before anything of that size exists.
TEST(StaticValidate, GraphConvOutputPerFrameIsBounded) {
  ir::Model model = ImportStatic(StaticModelText());
  model.sensor.num_taxels = 5000000;
  model.inputs[0].taxels = 5000000;
  auto analysis = ir::ValidateModel(model);
  ASSERT_FALSE(analysis.ok());
  ExpectMessageHas(analysis.status().message(),
                   {"layer 'hconv' (hypergraph_conv), field 'out_channels': expected at most 16777216 output values "
                    "per time step or frame (taxels x channels), found 20000000 (5000000 x 4)"});
}

TEST(StaticValidate, StaticLayerInSpikingModelIsRejected) {
  for (const std::string& kind : {std::string("relu {}"), std::string("sigmoid {}")}) {
    auto model = ir::ImportModelText(testing::TinyModelWith({{"flatten {}", kind}}), testing::kTinyPath);
    ASSERT_TRUE(model.ok()) << model.status().message();
    auto analysis = ir::ValidateModel(*model);
    ASSERT_FALSE(analysis.ok()) << kind;
    ExpectMessageHas(analysis.status().message(),
                     {testing::kTinyPath + ": layer 'flat' (" + kind.substr(0, kind.find(' ')) +
                          "): expected a layer a spiking model runs, found a static-model layer"});
  }
}

// A spiking model refuses features on its input and more than one input.
TEST(StaticValidate, SpikingModelInputRules) {
  auto two = ir::ImportModelText(
      testing::TinyModelWith({{testing::kInput,
                               "inputs { name: \"events\" taxels: 4 channels: 2 time_bins: 10 kind: BINARY_SPIKES }\n"
                               "inputs { name: \"more\" taxels: 4 channels: 2 time_bins: 10 kind: BINARY_SPIKES }\n"}}),
      testing::kTinyPath);
  ASSERT_TRUE(two.ok()) << two.status().message();
  auto analysis = ir::ValidateModel(*two);
  ASSERT_FALSE(analysis.ok());
  ExpectMessageHas(analysis.status().message(),
                   {testing::kTinyPath + ": field 'inputs': expected one input for a spiking model, found 2"});
}

// A cycle through the second input of a concat: the message names the input on the cycle
// (cat -> fc2 -> cat), not the concat's first input.
TEST(StaticValidate, CycleThroughASecondInputNamesThatInput) {
  auto model = ir::ImportModelText(
      StaticModelWith({{"inputs: [\"flat\", \"joints\"]", "inputs: [\"flat\", \"fc2\"]"},
                       AppendStaticLayer("layers { name: \"fc2\" input: \"cat\" linear { in_features: 10 "
                                         "out_features: 2 weight { shape: [2, 10] inline { values: [0, 0, 0, 0, 0, "
                                         "0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0] } } } }\n")}),
      kStaticPath);
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto analysis = ir::ValidateModel(*model);
  ASSERT_FALSE(analysis.ok());
  ExpectMessageHas(analysis.status().message(),
                   {kStaticPath + ": layer 'cat', field 'input': expected a path back to a model input, found a "
                                  "cycle through 'fc2'"});
}

// ---------------------------------------------------------------------------------------------
// Rules checked while importing.

class StaticImportRejects : public ::testing::TestWithParam<StaticCase> {};

TEST_P(StaticImportRejects, NamesFileLayerAndFields) {
  const StaticCase& c = GetParam();
  auto model = ir::ImportModelText(StaticModelWith(c.edits), kStaticPath);
  ASSERT_FALSE(model.ok()) << "imported a model that breaks the rule";
  const std::string& message = model.status().message();
  EXPECT_EQ(message.rfind(kStaticPath + ": ", 0), 0u) << message;
  ExpectMessageHas(message, c.expected);
}

INSTANTIATE_TEST_SUITE_P(
    Rules, StaticImportRejects,
    ::testing::Values(
        StaticCase{"input_and_inputs_on_one_layer",
                   {{"inputs: [\"flat\", \"joints\"]", "input: \"flat\" inputs: [\"flat\", \"joints\"]"}},
                   {"layer 4 'cat', fields 'input' and 'inputs': expected one of them, found both"}},
        StaticCase{"sensor_and_sensor_file", {{kStaticSensor, kStaticSensor + "sensor_file: \"hand.sensor.pbtxt\"\n"}},
                   {"fields 'sensor' and 'sensor_file': expected one of them, found both"}},
        StaticCase{"model_input_and_inputs",
                   {{kInputX, kInputX + "input { name: \"y\" taxels: 4 channels: 3 kind: REAL_VALUES }\n"}},
                   {"fields 'input' and 'inputs': expected one of them, found both"}},
        StaticCase{"unknown_execution", {{"execution: STATIC", "execution: 7"}},
                   {"field 'execution': expected one of EXECUTION_UNSPECIFIED, SPIKING, STATIC, found enum value 7"}}),
    [](const auto& info) { return info.param.name; });

// ---------------------------------------------------------------------------------------------
// sensor_file: a sensor shared by several models, read relative to the model file.

// The static model with its sensor in a file `sensor_file` names.
std::string ModelWithSensorFile(const std::string& sensor_file) {
  return StaticModelWith({{kStaticSensor, "sensor_file: \"" + sensor_file + "\"\n"}});
}

void WriteText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

TEST(StaticImport, SensorFileIsReadRelativeToTheModelFile) {
  TempDir dir;
  // The model in models/, the sensor in sensors/ beside it: found through the model's folder,
  // not the working directory.
  WriteText(dir.file("sensors/hand.sensor.pbtxt"), kStaticSensorBody);
  const std::string model_path = dir.file("models/static.pbtxt");
  WriteText(model_path, ModelWithSensorFile("../sensors/hand.sensor.pbtxt"));
  ASSERT_NE(std::filesystem::current_path(), dir.path() / "models");
  auto model = ir::ImportModelFile(model_path);
  ASSERT_TRUE(model.ok()) << model.status().message();
  const ir::Sensor& s = model->sensor;
  EXPECT_EQ(s.name, "two_patches");
  EXPECT_EQ(s.num_taxels, 4u);
  ASSERT_EQ(s.patches.size(), 2u);
  EXPECT_EQ(s.patches[1].name, "p1");
  EXPECT_EQ(s.patches[1].taxels, (std::vector<uint32_t>{2, 3}));
  ASSERT_EQ(s.hypergraphs.size(), 1u);
  EXPECT_EQ(s.hypergraphs[0].hyperedges[0].name, "bridge");
  EXPECT_EQ(s.hypergraphs[0].hyperedges[0].weight, 0.5f);
  auto analysis = ir::ValidateModel(*model);
  EXPECT_TRUE(analysis.ok()) << analysis.status().message();

  // The same sensor by an absolute path.
  WriteText(model_path, ModelWithSensorFile(dir.file("sensors/hand.sensor.pbtxt")));
  auto absolute = ir::ImportModelFile(model_path);
  ASSERT_TRUE(absolute.ok()) << absolute.status().message();
  EXPECT_EQ(absolute->sensor.hypergraphs.size(), 1u);
}

TEST(StaticImport, MissingSensorFileIsNamed) {
  TempDir dir;
  const std::string model_path = dir.file("static.pbtxt");
  WriteText(model_path, ModelWithSensorFile("no_such.sensor.pbtxt"));
  auto model = ir::ImportModelFile(model_path);
  ASSERT_FALSE(model.ok());
  const std::string& message = model.status().message();
  EXPECT_EQ(message.rfind(model_path + ": ", 0), 0u) << message;
  ExpectMessageHas(message, {"field 'sensor_file'", dir.file("no_such.sensor.pbtxt"), "cannot open"});
}

TEST(StaticImport, SensorFileSyntaxErrorIsNamedWithLine) {
  TempDir dir;
  WriteText(dir.file("bad.sensor.pbtxt"), "name: \"s\"\nnum_taxels: four\n");
  const std::string model_path = dir.file("static.pbtxt");
  WriteText(model_path, ModelWithSensorFile("bad.sensor.pbtxt"));
  auto model = ir::ImportModelFile(model_path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {model_path + ": ", "field 'sensor_file': " + dir.file("bad.sensor.pbtxt") + ": line 2"});
}

// ---------------------------------------------------------------------------------------------
// Export -> import keeps every static field.

void ExpectSameTensor(const ir::Tensor& a, const ir::Tensor& b, const std::string& what) {
  EXPECT_EQ(a.present, b.present) << what;
  EXPECT_EQ(a.shape, b.shape) << what;
  EXPECT_EQ(a.values, b.values) << what;
}

void ExpectSameStaticModel(const ir::Model& a, const ir::Model& b) {
  EXPECT_EQ(a.ir_version, b.ir_version);
  EXPECT_EQ(a.execution, b.execution);
  EXPECT_EQ(a.producer, b.producer);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.output, b.output);
  EXPECT_EQ(a.num_classes, b.num_classes);
  EXPECT_EQ(a.sensor.name, b.sensor.name);
  EXPECT_EQ(a.sensor.num_taxels, b.sensor.num_taxels);
  ASSERT_EQ(a.sensor.patches.size(), b.sensor.patches.size());
  for (size_t p = 0; p < a.sensor.patches.size(); ++p) {
    EXPECT_EQ(a.sensor.patches[p].name, b.sensor.patches[p].name) << "patch " << p;
    EXPECT_EQ(a.sensor.patches[p].taxels, b.sensor.patches[p].taxels) << "patch " << p;
    EXPECT_EQ(a.sensor.patches[p].rows, b.sensor.patches[p].rows) << "patch " << p;
    EXPECT_EQ(a.sensor.patches[p].cols, b.sensor.patches[p].cols) << "patch " << p;
  }
  ASSERT_EQ(a.sensor.hypergraphs.size(), b.sensor.hypergraphs.size());
  for (size_t g = 0; g < a.sensor.hypergraphs.size(); ++g) {
    const ir::Hypergraph& ha = a.sensor.hypergraphs[g];
    const ir::Hypergraph& hb = b.sensor.hypergraphs[g];
    EXPECT_EQ(ha.name, hb.name);
    EXPECT_EQ(ha.description, hb.description);
    EXPECT_EQ(ha.hyperedge_per_patch, hb.hyperedge_per_patch);
    ASSERT_EQ(ha.hyperedges.size(), hb.hyperedges.size()) << ha.name;
    for (size_t e = 0; e < ha.hyperedges.size(); ++e) {
      const std::string what = ha.name + " hyperedge " + std::to_string(e);
      EXPECT_EQ(ha.hyperedges[e].name, hb.hyperedges[e].name) << what;
      EXPECT_EQ(ha.hyperedges[e].description, hb.hyperedges[e].description) << what;
      EXPECT_EQ(ha.hyperedges[e].taxels, hb.hyperedges[e].taxels) << what;
      EXPECT_EQ(ha.hyperedges[e].patches, hb.hyperedges[e].patches) << what;
      EXPECT_EQ(ha.hyperedges[e].weight, hb.hyperedges[e].weight) << what;
    }
  }
  ASSERT_EQ(a.inputs.size(), b.inputs.size());
  for (size_t i = 0; i < a.inputs.size(); ++i) {
    EXPECT_EQ(a.inputs[i].name, b.inputs[i].name) << "input " << i;
    EXPECT_EQ(a.inputs[i].taxels, b.inputs[i].taxels) << "input " << i;
    EXPECT_EQ(a.inputs[i].channels, b.inputs[i].channels) << "input " << i;
    EXPECT_EQ(a.inputs[i].time_bins, b.inputs[i].time_bins) << "input " << i;
    EXPECT_EQ(a.inputs[i].features, b.inputs[i].features) << "input " << i;
    EXPECT_EQ(a.inputs[i].binary, b.inputs[i].binary) << "input " << i;
    EXPECT_EQ(a.inputs[i].kind_specified, b.inputs[i].kind_specified) << "input " << i;
  }
  ASSERT_EQ(a.layers.size(), b.layers.size());
  for (size_t i = 0; i < a.layers.size(); ++i) {
    const ir::Layer& la = a.layers[i];
    const ir::Layer& lb = b.layers[i];
    const std::string what = "layer '" + la.name + "'";
    EXPECT_EQ(la.name, lb.name) << what;
    EXPECT_EQ(la.inputs, lb.inputs) << what;
    ASSERT_EQ(la.kind.index(), lb.kind.index()) << what << ": " << ir::LayerKindName(lb.kind);
    if (const auto* h = std::get_if<ir::HypergraphConv>(&la.kind)) {
      const auto& k = std::get<ir::HypergraphConv>(lb.kind);
      EXPECT_EQ(h->hypergraph, k.hypergraph) << what;
      EXPECT_EQ(h->in_channels, k.in_channels) << what;
      EXPECT_EQ(h->out_channels, k.out_channels) << what;
      EXPECT_EQ(h->normalization, k.normalization) << what;
      ExpectSameTensor(h->weight, k.weight, what + " weight");
      ExpectSameTensor(h->bias, k.bias, what + " bias");
    } else if (const auto* g = std::get_if<ir::GcnConv>(&la.kind)) {
      const auto& k = std::get<ir::GcnConv>(lb.kind);
      EXPECT_EQ(g->in_channels, k.in_channels) << what;
      EXPECT_EQ(g->out_channels, k.out_channels) << what;
      EXPECT_EQ(g->self_loops, k.self_loops) << what;
      ExpectSameTensor(g->weight, k.weight, what + " weight");
      ExpectSameTensor(g->bias, k.bias, what + " bias");
    } else if (const auto* p = std::get_if<ir::FeatureMaxPool>(&la.kind)) {
      EXPECT_EQ(p->ratio, std::get<ir::FeatureMaxPool>(lb.kind).ratio) << what;
    } else if (const auto* l = std::get_if<ir::Linear>(&la.kind)) {
      const auto& k = std::get<ir::Linear>(lb.kind);
      EXPECT_EQ(l->in_features, k.in_features) << what;
      EXPECT_EQ(l->out_features, k.out_features) << what;
      ExpectSameTensor(l->weight, k.weight, what + " weight");
      ExpectSameTensor(l->bias, k.bias, what + " bias");
    }
  }
}

TEST(StaticExport, RoundTripKeepsEveryField) {
  // The tiny model plus: a PYG hypergraph conv, a GCN branch with no self loops
  // (so the sensor needs a graph), a hyperedge naming patches, a weight-1 hyperedge, a second
  // hypergraph without hyperedge_per_patch, and a three-way concat.
  const std::string gcn_branch =
      "layers { name: \"hconv2\" input: \"x\" hypergraph_conv { hypergraph: \"K\" in_channels: 3 out_channels: 1\n"
      "  normalization: PYG weight { shape: [1, 3] inline { values: [1, 2, 3] } }\n"
      "  bias { shape: [1] inline { values: [-1] } } } }\n"
      "layers { name: \"gconv\" input: \"hconv2\" gcn_conv { in_channels: 1 out_channels: 1 no_self_loops: true\n"
      "  weight { shape: [1, 1] inline { values: [-0.5] } } bias { shape: [1] inline { values: [0.25] } } } }\n"
      "layers { name: \"flat2\" input: \"gconv\" flatten {} }\n";
  const std::string second_hypergraph =
      "  hypergraphs { name: \"K\" description: \"by patches\"\n"
      "    hyperedges { name: \"both\" patches: [\"p0\", \"p1\"] }\n"
      "    hyperedges { taxels: [3, 0] weight: 3.5 }\n"
      "  }\n"
      "  edges { source: [0, 1, 2] target: [1, 2, 3] }\n";
  const ir::Model original = ImportStatic(StaticModelWith(
      {{kHypergraph, kHypergraph + second_hypergraph},
       {"inputs: [\"flat\", \"joints\"]", "inputs: [\"flat\", \"flat2\", \"joints\"]"},
       {"in_features: 10 out_features: 2\n" + kFcWeight,
        "in_features: 14 out_features: 2\n"
        "    weight { shape: [2, 14] inline { values: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7, -0.8, 0.9, -1,\n"
        "      -0.05, 0.15, -0.25, 0.35, -0.45, 0.55, -0.65, 0.75, -0.85, 0.95, 1, 2, 3, 4, 5, 6, 7, 8] } }\n"},
       AppendStaticLayer(gcn_branch),
       {"channels: 3 kind: REAL_VALUES", "channels: 3 kind: REAL_VALUES fields: [\"tactile\", \"positions\"]"}}));
  auto analysis = ir::ValidateModel(original);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();

  TempDir dir;
  const Status exported = ir::ExportModel(original, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_TRUE(exported.ok()) << exported.message();
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"out.pbtxt", "out.safetensors"}));
  auto again = ir::ImportModelFile(dir.file("out.pbtxt"));
  ASSERT_TRUE(again.ok()) << again.status().message();
  ExpectSameStaticModel(original, *again);
  auto revalidated = ir::ValidateModel(*again);
  ASSERT_TRUE(revalidated.ok()) << revalidated.status().message();
  EXPECT_EQ(revalidated->order, analysis->order);

  // Spot checks against the text, not only against the first import.
  EXPECT_EQ(again->ir_version, 2u);
  EXPECT_EQ(again->execution, ir::Execution::kStatic);
  const ir::Layer* cat = nullptr;
  for (const ir::Layer& l : again->layers) if (l.name == "cat") cat = &l;
  ASSERT_NE(cat, nullptr);
  EXPECT_EQ(cat->inputs, (std::vector<std::string>{"flat", "flat2", "joints"}));
  ASSERT_EQ(again->sensor.hypergraphs.size(), 2u);
  EXPECT_TRUE(again->sensor.hypergraphs[0].hyperedge_per_patch);
  EXPECT_EQ(again->sensor.hypergraphs[0].hyperedges[0].weight, 0.5f);
  EXPECT_EQ(again->sensor.hypergraphs[1].hyperedges[0].patches, (std::vector<std::string>{"p0", "p1"}));
  EXPECT_EQ(again->sensor.hypergraphs[1].hyperedges[0].weight, 1.f);
  EXPECT_EQ(again->sensor.hypergraphs[1].hyperedges[1].taxels, (std::vector<uint32_t>{3, 0}));
  EXPECT_EQ(again->sensor.hypergraphs[1].hyperedges[1].weight, 3.5f);
  EXPECT_EQ(std::get<ir::HypergraphConv>(again->layers[7].kind).normalization, ir::HypergraphNormalization::kPyg);
  EXPECT_EQ(std::get<ir::HypergraphConv>(again->layers[7].kind).bias.values, (std::vector<float>{-1}));
  EXPECT_FALSE(std::get<ir::GcnConv>(again->layers[8].kind).self_loops);
  EXPECT_EQ(again->inputs[1].features, 2u);
  EXPECT_EQ(again->inputs[1].taxels, 0u);
  EXPECT_EQ(again->inputs[0].fields, (std::vector<std::string>{"tactile", "positions"}));
  EXPECT_TRUE(again->inputs[1].fields.empty());

  // Tensors are named as the PyTorch state_dicts name them (GCNConv's Theta is lin.weight).
  auto weights = SafetensorsFile::Open(dir.file("out.safetensors"));
  ASSERT_TRUE(weights.ok()) << weights.status().message();
  EXPECT_EQ(weights->names(), (std::vector<std::string>{"fc.bias", "fc.weight", "gconv.bias", "gconv.lin.weight",
                                                        "hconv.bias", "hconv.weight", "hconv2.bias",
                                                        "hconv2.weight"}));
}

// A hypergraph_conv or gcn_conv without a bias exports with no bias field, and imports back.
TEST(StaticExport, BiasFreeGraphConvsRoundTrip) {
  const std::string gcn_header =
      "hypergraph_conv {\n    hypergraph: \"H\" in_channels: 3 out_channels: 4 normalization: SYMMETRIC\n";
  const std::vector<std::pair<std::string, std::vector<Edit>>> variants = {
      {"hypergraph_conv without bias", {RemoveText(kHconvBias)}},
      {"gcn_conv without bias",
       {RemoveText(kHconvBias), {gcn_header, "gcn_conv {\n    in_channels: 3 out_channels: 4\n"},
        {"  num_taxels: 4\n", "  num_taxels: 4\n  edges { source: [0, 1] target: [1, 0] }\n"}}},
  };
  for (const auto& [label, edits] : variants) {
    const ir::Model original = ImportStatic(StaticModelWith(edits));
    ASSERT_TRUE(ir::ValidateModel(original).ok()) << label;
    TempDir dir;
    const Status exported = ir::ExportModel(original, dir.file("out.pbtxt"), "out.safetensors");
    ASSERT_TRUE(exported.ok()) << label << ": " << exported.message();
    auto again = ir::ImportModelFile(dir.file("out.pbtxt"));
    if (!again.ok()) {
      ADD_FAILURE() << label << ": " << again.status().message();
      continue;
    }
    ExpectSameStaticModel(original, *again);
  }
}

// Layers the compiler has changed are refused, not written without what the compiler added.
TEST(StaticExport, HypergraphConvWithEpilogueIsRefused) {
  ir::Model model = ImportStatic(StaticModelText());
  std::get<ir::HypergraphConv>(model.layers[0].kind).epilogue.activation = ir::Activation::kRelu;
  TempDir dir;
  const Status exported = ir::ExportModel(model, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(exported.ok());
  ExpectMessageHas(exported.message(), {"layer 'hconv': compiled layers cannot be exported as a model file"});
  EXPECT_TRUE(dir.entries().empty());
}

// A compiled linear with a fused sigmoid is refused by export (exporting it as a plain linear
// would silently drop the sigmoid).
TEST(StaticExport, LinearWithEpilogueIsRefused) {
  ir::Model model = ImportStatic(StaticModelText());
  auto& fc = std::get<ir::Linear>(model.layers[5].kind);
  fc.epilogue.activation = ir::Activation::kSigmoid;
  fc.epilogue.fused_layers = {"prob"};
  model.layers.pop_back();  // 'prob', as fuse_epilogue leaves it
  model.output = "fc";
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  TempDir dir;
  const Status exported = ir::ExportModel(model, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(exported.ok()) << "exported a fused linear layer as an unfused one";
  ExpectMessageHas(exported.message(), {"layer 'fc': compiled layers cannot be exported as a model file"});
}

// A sensor read from sensor_file is written inline: the exported model stands alone.
TEST(StaticExport, SensorFromSensorFileIsExportedInline) {
  TempDir dir;
  WriteText(dir.file("in/hand.sensor.pbtxt"), kStaticSensorBody);
  WriteText(dir.file("in/static.pbtxt"), ModelWithSensorFile("hand.sensor.pbtxt"));
  auto model = ir::ImportModelFile(dir.file("in/static.pbtxt"));
  ASSERT_TRUE(model.ok()) << model.status().message();
  std::filesystem::create_directories(dir.path() / "out");
  const Status exported = ir::ExportModel(*model, dir.file("out/static.pbtxt"), "static.safetensors");
  ASSERT_TRUE(exported.ok()) << exported.message();
  auto text = ReadFileToString(dir.file("out/static.pbtxt"));
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->find("sensor_file"), std::string::npos) << *text;
  auto again = ir::ImportModelFile(dir.file("out/static.pbtxt"));
  ASSERT_TRUE(again.ok()) << again.status().message();
  ExpectSameStaticModel(*model, *again);
}

}  // namespace
}  // namespace taxel
