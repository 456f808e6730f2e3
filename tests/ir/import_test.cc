// Model import (text and binary, inline and external tensors), the project's real models, and
// export round trips.
#include "ir/defined_op.h"
#include "ir/model_import.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <array>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "ir/model_export.h"
#include "ir/validate.h"
#include "support/tensor_io.h"
#include "tests/ir/tiny_model.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

using testing::Edit;
using testing::kTinyPath;
using testing::RemoveText;
using testing::TempDir;
using testing::TinyModelWith;

void ExpectMessageHas(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "expected \"" << part << "\" in: " << message;
  }
}

struct TextPosition {
  size_t line = 0, column = 0;  // 1-based
  std::string ToString() const {
    return "line " + std::to_string(line) + ", column " + std::to_string(column);
  }
};

TextPosition PositionAt(const std::string& text, size_t at) {
  const size_t line_start = text.rfind('\n', at) == std::string::npos ? 0 : text.rfind('\n', at) + 1;
  return {1 + static_cast<size_t>(std::count(text.begin(), text.begin() + at, '\n')), at - line_start + 1};
}

// Where the parser may point for an error at `token` (unique in `text`): the token itself or,
// as protobuf does once it has read a name it cannot place, the token right after it.
std::vector<std::string> AcceptedPositions(const std::string& text, const std::string& token) {
  EXPECT_EQ(testing::CountOccurrences(text, token), 1u) << token;
  const size_t at = text.find(token);
  size_t next = at;
  while (next < text.size() && (std::isalnum(static_cast<unsigned char>(text[next])) ||
                                text[next] == '_' || text[next] == '-')) {
    ++next;
  }
  while (next < text.size() && std::isspace(static_cast<unsigned char>(text[next]))) ++next;
  return {PositionAt(text, at).ToString(), PositionAt(text, next).ToString()};
}

// ---------------------------------------------------------------------------------------------
// Text format errors: reported with the line and column of the offending token.

struct SyntaxCase {
  std::string name;
  std::vector<Edit> edits;
  std::string at;  // where the parser must point (unique in the edited text)
  std::vector<std::string> expected;
};

void PrintTo(const SyntaxCase& c, std::ostream* os) { *os << c.name; }

class ImportRejectsText : public ::testing::TestWithParam<SyntaxCase> {};

TEST_P(ImportRejectsText, WithLineAndColumn) {
  const SyntaxCase& c = GetParam();
  const std::string text = TinyModelWith(c.edits);
  auto model = ir::ImportModelText(text, kTinyPath);
  ASSERT_FALSE(model.ok());
  const std::string& message = model.status().message();
  bool points_at_token = false;
  for (const std::string& position : AcceptedPositions(text, c.at)) {
    points_at_token = points_at_token || message.rfind(kTinyPath + ": " + position + ": ", 0) == 0;
  }
  EXPECT_TRUE(points_at_token) << "expected " << AcceptedPositions(text, c.at)[0] << " (or the next token): "
                               << message;
  ExpectMessageHas(message, c.expected);
}

INSTANTIATE_TEST_SUITE_P(
    Syntax, ImportRejectsText,
    ::testing::Values(
        SyntaxCase{"not_a_number", {{"num_taxels: 4", "num_taxels: four"}}, "four", {"four"}},
        SyntaxCase{"unknown_field", {{"num_taxels: 4", "num_taxels: 4 pitch_mm: 2"}}, "pitch_mm",
                   {"no field named \"pitch_mm\""}},
        SyntaxCase{"unknown_layer_kind", {{"flatten {}", "dropout {}"}}, "dropout",
                   {"no field named \"dropout\""}},
        SyntaxCase{"unknown_enum_value", {{"kind: BINARY_SPIKES", "kind: SPIKES"}}, "SPIKES }",
                   {"SPIKES"}},
        SyntaxCase{"negative_unsigned", {{"channels: 2 time", "channels: -2 time"}}, "-2 ", {}},
        SyntaxCase{"two_layer_kinds", {{"flatten {}", "flatten {} spike_rate {} "}},
                   "spike_rate {}  }", {"oneof"}}),
    [](const auto& info) { return info.param.name; });

// ---------------------------------------------------------------------------------------------
// Rules checked while importing: versions and tensors.

struct ImportCase {
  std::string name;
  std::vector<Edit> edits;
  std::vector<std::string> expected;  // after "<path>: "
};

void PrintTo(const ImportCase& c, std::ostream* os) { *os << c.name; }

class ImportRejects : public ::testing::TestWithParam<ImportCase> {};

TEST_P(ImportRejects, NamesFileLayerAndField) {
  const ImportCase& c = GetParam();
  auto model = ir::ImportModelText(TinyModelWith(c.edits), kTinyPath);
  ASSERT_FALSE(model.ok()) << "imported a model that breaks the rule";
  const std::string& message = model.status().message();
  EXPECT_EQ(message.rfind(kTinyPath + ": ", 0), 0u) << message;
  ExpectMessageHas(message, c.expected);
}

const std::string kConvBias = "bias { shape: [3] inline { values: [0.1, 0.2, 0.3] } }";

INSTANTIATE_TEST_SUITE_P(
    Rules, ImportRejects,
    ::testing::Values(
        ImportCase{"ir_version_missing", {RemoveText("ir_version: 1\n")},
                   {"field 'ir_version': expected a version (1..3), found none"}},
        ImportCase{"ir_version_newer", {{"ir_version: 1", "ir_version: 7"}},
                   {"field 'ir_version': file is version 7, this taxel reads up to version 3"}},
        ImportCase{"inline_too_few_values", {{"values: [0.1, 0.2, 0.3]", "values: [0.1, 0.2]"}},
                   {"layer 0 'conv': field 'bias': inline tensor declares shape [3] (3 values), "
                    "found 2 values"}},
        ImportCase{"inline_too_many_values", {{"weight { shape: [2, 12]", "weight { shape: [2, 11]"}},
                   {"layer 3 'fc': field 'weight': inline tensor declares shape [2, 11] (22 values), "
                    "found 24 values"}},
        ImportCase{"inline_shape_overflowing",
                   {{kConvBias, "bias { shape: [65536, 65536, 65536, 65536] inline {} }"}},
                   {"layer 0 'conv': field 'bias': inline tensor declares shape [65536, 65536, 65536, "
                    "65536]"}},
        ImportCase{"infinite_value", {{"values: [0.1, 0.2, 0.3]", "values: [0.1, inf, 0.3]"}},
                   {"layer 0 'conv': field 'bias': tensor 'inline' holds a non-finite value at flat "
                    "index 1"}},
        ImportCase{"nan_value",
                   {{"values: [0.75, 0.25, -0.5, 1.5, 0, -2]", "values: [0.75, 0.25, -0.5, 1.5, nan, -2]"}},
                   {"layer 0 'conv': field 'hop_weights[1]': tensor 'inline' holds a non-finite value "
                    "at flat index 4"}},
        ImportCase{"negative_infinite_value", {{"1.25, 1.375]", "1.25, -inf]"}},
                   {"layer 3 'fc': field 'weight': tensor 'inline' holds a non-finite value at flat "
                    "index 23"}},
        ImportCase{"tensor_without_data", {{kConvBias, "bias { shape: [3] }"}},
                   {"layer 0 'conv': field 'bias': tensor has neither inline values nor an external "
                    "reference"}},
        ImportCase{"external_without_weights_file",
                   {{kConvBias, "bias { shape: [3] external { key: \"conv.bias\" } }"}},
                   {"layer 0 'conv': field 'bias': external tensor 'conv.bias' names no file and the "
                    "model has no weights_file"}},
        ImportCase{"external_without_key", {{kConvBias, "bias { external { file: \"w.safetensors\" } }"}},
                   {"layer 0 'conv': field 'bias': external tensor in 'w.safetensors' has an empty key"}},
        // Open proto3 enums take any number; each must name one of the enum's values.
        ImportCase{"unknown_input_kind", {{"kind: BINARY_SPIKES", "kind: 3"}},
                   {"field 'input.kind': expected one of KIND_UNSPECIFIED, BINARY_SPIKES, REAL_VALUES, found "
                    "enum value 3"}},
        ImportCase{"unknown_normalization", {{"normalization: SYMMETRIC", "normalization: 7"}},
                   {"field 'layers[0].tag_conv.normalization': expected one of", "found enum value 7"}},
        ImportCase{"unknown_lif_reset", {{"reset: TO_ZERO", "reset: 9"}},
                   {"field 'layers[1].lif.reset': expected one of", "TO_ZERO", "found enum value 9"}}),
    [](const auto& info) { return info.param.name; });

TEST(ImportModel, ReadsEveryField) {
  auto model = ir::ImportModelText(TinyModelWith(testing::WithBatchNorm()), kTinyPath);
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_EQ(model->source_path, kTinyPath);
  EXPECT_EQ(model->ir_version, 1u);
  EXPECT_EQ(model->producer, "test");
  EXPECT_EQ(model->name, "tiny");
  EXPECT_EQ(model->num_classes, 2u);
  EXPECT_EQ(model->output, "rate");
  EXPECT_EQ(model->sensor.name, "square");
  EXPECT_EQ(model->sensor.num_taxels, 4u);
  EXPECT_EQ(model->sensor.position_dims, 2);
  EXPECT_EQ(model->sensor.positions,
            (std::vector<std::array<double, 3>>{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}));
  const auto* edges = std::get_if<ir::EdgeList>(&model->sensor.graph);
  ASSERT_NE(edges, nullptr);
  EXPECT_EQ(edges->source, (std::vector<uint32_t>{0, 1, 0, 2, 1, 3, 2, 3}));
  EXPECT_EQ(edges->target, (std::vector<uint32_t>{1, 0, 2, 0, 3, 1, 3, 2}));
  EXPECT_EQ(model->inputs[0].name, "events");
  EXPECT_EQ(model->inputs[0].taxels, 4u);
  EXPECT_EQ(model->inputs[0].channels, 2u);
  EXPECT_EQ(model->inputs[0].time_bins, 10u);
  EXPECT_TRUE(model->inputs[0].binary);
  EXPECT_TRUE(model->inputs[0].kind_specified);

  ASSERT_EQ(model->layers.size(), 7u);
  const auto& conv = std::get<ir::TagConv>(model->layers[0].kind);
  EXPECT_EQ(model->layers[0].inputs[0], "events");
  EXPECT_EQ(conv.k, 1u);
  EXPECT_TRUE(conv.symmetric_normalization);
  EXPECT_TRUE(conv.normalization_specified);
  EXPECT_FALSE(conv.add_self_loops);
  ASSERT_EQ(conv.hop_weights.size(), 2u);
  EXPECT_EQ(conv.hop_weights[0].shape, (std::vector<int64_t>{3, 2}));
  EXPECT_EQ(conv.hop_weights[0].values, (std::vector<float>{0.5f, -0.25f, 1, 0.125f, -1, 2}));
  EXPECT_EQ(conv.hop_weights[1].values, (std::vector<float>{0.75f, 0.25f, -0.5f, 1.5f, 0, -2}));
  EXPECT_EQ(conv.hop_weights[0].origin, "inline");
  EXPECT_TRUE(conv.bias.present);
  EXPECT_EQ(conv.bias.values, (std::vector<float>{0.1f, 0.2f, 0.3f}));
  EXPECT_FALSE(conv.propagation.has_value());
  EXPECT_EQ(conv.order, ir::ConvOrder::kUnchosen);

  const auto& lif1 = std::get<ir::Lif>(model->layers[1].kind);
  EXPECT_EQ(lif1.decay, 0.5f);
  EXPECT_EQ(lif1.threshold, 1.f);
  EXPECT_EQ(lif1.reset, ir::LifReset::kToZero);
  EXPECT_EQ(std::get<ir::Lif>(model->layers[4].kind).reset, ir::LifReset::kSubtract);
  EXPECT_TRUE(std::holds_alternative<ir::Flatten>(model->layers[2].kind));
  EXPECT_TRUE(std::holds_alternative<ir::SpikeRate>(model->layers[5].kind));

  const auto& fc = std::get<ir::Linear>(model->layers[3].kind);
  EXPECT_EQ(fc.weight.shape, (std::vector<int64_t>{2, 12}));
  ASSERT_EQ(fc.weight.values.size(), 24u);
  for (size_t i = 0; i < 24; ++i) EXPECT_EQ(fc.weight.values[i], -1.5f + 0.125f * i) << i;
  EXPECT_EQ(fc.bias.values, (std::vector<float>{0.05f, -0.05f}));

  const auto& bn = std::get<ir::BatchNorm>(model->layers[6].kind);
  EXPECT_EQ(bn.channels, 3u);
  EXPECT_EQ(bn.eps, 1e-5f);
  EXPECT_EQ(bn.alpha, 1.f);
  EXPECT_EQ(bn.v_th, 0.5f);
  EXPECT_EQ(bn.gamma.values, (std::vector<float>{1, 0.5f, 2}));
  EXPECT_EQ(bn.running_var.values, (std::vector<float>{1, 2, 0.5f}));
}

TEST(ImportModel, GraphRulesAndThreeDimensionalPositions) {
  auto knn = ir::ImportModelText(TinyModelWith({{testing::kEdges, "knn { k: 2 }\n"}}), kTinyPath);
  ASSERT_TRUE(knn.ok()) << knn.status().message();
  ASSERT_TRUE(std::holds_alternative<ir::KnnRule>(knn->sensor.graph));
  EXPECT_EQ(std::get<ir::KnnRule>(knn->sensor.graph).k, 2u);

  auto mst = ir::ImportModelText(
      TinyModelWith({{testing::kEdges, "mst { root: 3 radius: 1.25 }\n"},
                     {testing::kPositions,
                      "positions { x: 0 y: 0 z: 1 } positions { x: 1 y: 0 z: 2 } "
                      "positions { x: 0 y: 1 z: 3 } positions { x: 1 y: 1 z: 4 }\n"}}),
      kTinyPath);
  ASSERT_TRUE(mst.ok()) << mst.status().message();
  const auto& rule = std::get<ir::MstRule>(mst->sensor.graph);
  EXPECT_EQ(rule.root, 3u);
  EXPECT_EQ(rule.radius, 1.25);
  EXPECT_EQ(mst->sensor.position_dims, 3);
  EXPECT_EQ(mst->sensor.positions[3], (std::array<double, 3>{1, 1, 4}));
}

TEST(ImportModel, MissingFileIsNamed) {
  TempDir dir;
  auto model = ir::ImportModelFile(dir.file("absent.pbtxt"));
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(), {dir.file("absent.pbtxt"), "cannot open"});
}

TEST(ImportModel, BinaryFormat) {
  TempDir dir;
  // Field 1 (ir_version), varint 4: a binary model of a version this build does not read.
  ASSERT_TRUE(WriteFileAtomically(dir.file("newer.pb"), std::string("\x08\x04", 2)).ok());
  auto newer = ir::ImportModelFile(dir.file("newer.pb"));
  ASSERT_FALSE(newer.ok());
  ExpectMessageHas(newer.status().message(),
                   {dir.file("newer.pb") + ": field 'ir_version': file is version 4", "up to version 3"});

  // Field 7 (layers), length 5, but only one byte follows.
  ASSERT_TRUE(WriteFileAtomically(dir.file("cut.pb"), std::string("\x3a\x05\x0a", 3)).ok());
  auto cut = ir::ImportModelFile(dir.file("cut.pb"));
  ASSERT_FALSE(cut.ok());
  ExpectMessageHas(cut.status().message(), {dir.file("cut.pb") + ": not a binary taxel model"});
}

// ---------------------------------------------------------------------------------------------
// External tensors in safetensors files, resolved relative to the model file.

FloatTensor Ramp(std::vector<int64_t> shape, float start) {
  FloatTensor t{std::move(shape), {}};
  for (int64_t i = 0; i < t.num_elements(); ++i) t.data.push_back(start + 0.25f * static_cast<float>(i));
  return t;
}

class ExternalTensors : public ::testing::Test {
 protected:
  void SetUp() override {
    std::filesystem::create_directories(dir_.path() / "models");
    std::filesystem::create_directories(dir_.path() / "weights");
    tensors_ = {{"conv.lins.0.weight", Ramp({3, 2}, -1)}, {"conv.lins.1.weight", Ramp({3, 2}, 1)},
                {"conv.bias", Ramp({3}, 0.5f)},          {"fc.weight", Ramp({2, 12}, -3)},
                {"fc.bias", Ramp({2}, 0)}};
    ASSERT_TRUE(WriteSafetensors(dir_.file("weights/w.safetensors"), tensors_).ok());
  }

  // The tiny model with every tensor external (shapes declared), plus `edits` on that text.
  std::string ExternalModelText(const std::vector<Edit>& edits) const {
    auto external = [](const std::string& field, const std::string& shape, const std::string& key) {
      return field + " { shape: " + shape + " external { key: \"" + key + "\" } }";
    };
    std::vector<Edit> all = {
        {"ir_version: 1\n", "ir_version: 1\nweights_file: \"../weights/w.safetensors\"\n"},
        {"hop_weights { shape: [3, 2] inline { values: [0.5, -0.25, 1, 0.125, -1, 2] } }",
         external("hop_weights", "[3, 2]", "conv.lins.0.weight")},
        {"hop_weights { shape: [3, 2] inline { values: [0.75, 0.25, -0.5, 1.5, 0, -2] } }",
         external("hop_weights", "[3, 2]", "conv.lins.1.weight")},
        {"bias { shape: [3] inline { values: [0.1, 0.2, 0.3] } }", external("bias", "[3]", "conv.bias")},
        {testing::kFcWeight, "    " + external("weight", "[2, 12]", "fc.weight") + "\n"},
        {"bias { shape: [2] inline { values: [0.05, -0.05] } }", external("bias", "[2]", "fc.bias")}};
    all.insert(all.end(), edits.begin(), edits.end());
    return TinyModelWith(all);
  }

  std::string WriteModel(const std::vector<Edit>& edits = {}) {
    const std::string path = dir_.file("models/tiny.pbtxt");
    EXPECT_TRUE(WriteFileAtomically(path, ExternalModelText(edits)).ok());
    return path;
  }

  TempDir dir_;
  std::map<std::string, FloatTensor> tensors_;
};

TEST_F(ExternalTensors, LoadRelativeToTheModelFile) {
  auto model = ir::ImportModelFile(WriteModel());
  ASSERT_TRUE(model.ok()) << model.status().message();
  const auto& conv = std::get<ir::TagConv>(model->layers[0].kind);
  EXPECT_EQ(conv.hop_weights[0].values, tensors_["conv.lins.0.weight"].data);
  EXPECT_EQ(conv.hop_weights[1].values, tensors_["conv.lins.1.weight"].data);
  EXPECT_EQ(conv.bias.values, tensors_["conv.bias"].data);
  EXPECT_EQ(conv.bias.origin, "../weights/w.safetensors:conv.bias");
  const auto& fc = std::get<ir::Linear>(model->layers[3].kind);
  EXPECT_EQ(fc.weight.shape, (std::vector<int64_t>{2, 12}));
  EXPECT_EQ(fc.weight.values, tensors_["fc.weight"].data);
  EXPECT_TRUE(ir::ValidateModel(*model).ok());
}

TEST_F(ExternalTensors, ShapeMayBeLeftToTheFile) {
  auto model = ir::ImportModelFile(WriteModel({{"bias { shape: [3] external", "bias { external"}}));
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_EQ(std::get<ir::TagConv>(model->layers[0].kind).bias.shape, (std::vector<int64_t>{3}));
}

TEST_F(ExternalTensors, PerTensorFileOverridesWeightsFile) {
  ASSERT_TRUE(WriteSafetensors(dir_.file("models/other.safetensors"), {{"b", Ramp({3}, 7)}}).ok());
  auto model = ir::ImportModelFile(WriteModel(
      {{"external { key: \"conv.bias\" }", "external { file: \"other.safetensors\" key: \"b\" }"}}));
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_EQ(std::get<ir::TagConv>(model->layers[0].kind).bias.values, (std::vector<float>{7, 7.25f, 7.5f}));
}

TEST_F(ExternalTensors, WeightsFileOverride) {
  std::map<std::string, FloatTensor> other = tensors_;
  other["fc.bias"] = FloatTensor{{2}, {-8, 9}};
  ASSERT_TRUE(WriteSafetensors(dir_.file("retrained.safetensors"), other).ok());
  auto model = ir::ImportModelFile(WriteModel(), ir::ImportOptions{dir_.file("retrained.safetensors")});
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_EQ(std::get<ir::Linear>(model->layers[3].kind).bias.values, (std::vector<float>{-8, 9}));
}

TEST_F(ExternalTensors, MissingFile) {
  const std::string path = WriteModel({{"../weights/w.safetensors", "../weights/absent.safetensors"}});
  auto model = ir::ImportModelFile(path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {path + ": layer 0 'conv': field 'hop_weights[0]': ",
                    (dir_.path() / "weights/absent.safetensors").string(), "cannot open"});
}

TEST_F(ExternalTensors, MissingKey) {
  const std::string path = WriteModel({{"key: \"fc.bias\"", "key: \"fc.bais\""}});
  auto model = ir::ImportModelFile(path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {path + ": layer 3 'fc': field 'bias': ", "no tensor named 'fc.bais'", "fc.bias"});
}

TEST_F(ExternalTensors, DeclaredShapeDiffersFromFile) {
  const std::string path = WriteModel({{"shape: [2, 12] external", "shape: [12, 2] external"}});
  auto model = ir::ImportModelFile(path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {path + ": layer 3 'fc': field 'weight': ",
                    "tensor '../weights/w.safetensors:fc.weight' declared with shape [12, 2], file "
                    "holds [2, 12]"});
}

TEST_F(ExternalTensors, NonFiniteValueInFile) {
  tensors_["conv.bias"].data[2] = std::numeric_limits<float>::quiet_NaN();
  ASSERT_TRUE(WriteSafetensors(dir_.file("weights/w.safetensors"), tensors_).ok());
  const std::string path = WriteModel();
  auto model = ir::ImportModelFile(path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {path + ": layer 0 'conv': field 'bias': ",
                    "tensor '../weights/w.safetensors:conv.bias' holds a non-finite value at flat index 2"});
}

TEST_F(ExternalTensors, NoWeightsFile) {
  const std::string path = WriteModel({RemoveText("weights_file: \"../weights/w.safetensors\"\n")});
  auto model = ir::ImportModelFile(path);
  ASSERT_FALSE(model.ok());
  ExpectMessageHas(model.status().message(),
                   {path + ": layer 0 'conv': field 'hop_weights[0]': external tensor "
                           "'conv.lins.0.weight' names no file and the model has no weights_file"});
}

// ---------------------------------------------------------------------------------------------
// The project's own models, with the reference weights from the shared folder.

struct RealModel {
  const char* file;
  const char* golden_case;
  uint32_t conv_steps;  // T after the optional compression pool
};

void PrintTo(const RealModel& c, std::ostream* os) { *os << c.file; }

class RealModels : public ::testing::TestWithParam<RealModel> {};

TEST_P(RealModels, ImportAndValidate) {
  const RealModel& c = GetParam();
  const std::string weights = testing::GoldenDir(c.golden_case) + "/weights.safetensors";
  TAXEL_SKIP_UNLESS_EXISTS(weights);
  auto model = ir::ImportModelFile(testing::ModelPath(c.file), ir::ImportOptions{weights});
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto analysis = ir::ValidateModel(*model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  const ir::ValueShape& out = analysis->shapes[analysis->order.back()];
  EXPECT_EQ(out.dims, (std::vector<uint32_t>{36}));
  EXPECT_FALSE(out.has_time());
  EXPECT_EQ(model->num_classes, 36u);
  ExpectMessageHas(analysis->input_shape.ToString(), {"[39, 2] x 250 steps binary"});
  for (size_t i = 0; i < model->layers.size(); ++i) {
    if (model->layers[i].name == "conv1") {
      EXPECT_EQ(analysis->shapes[i].dims, (std::vector<uint32_t>{39, 64}));
      EXPECT_EQ(analysis->shapes[i].time_steps, c.conv_steps);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Models, RealModels,
                         ::testing::Values(RealModel{"tactile_sgnet_objects.pbtxt", "sgnet_objects_mst_k3", 250},
                                           RealModel{"sgcn_objects.pbtxt",
                                                     "sgcn_objects_mst_k3_w5s2_tdbn", 123}),
                         [](const auto& info) {
                           return std::string(info.param.golden_case);
                         });

// ---------------------------------------------------------------------------------------------
// Export: back to text format plus one safetensors file, and in again unchanged.

void ExpectSameTensor(const ir::Tensor& a, const ir::Tensor& b, const std::string& what) {
  EXPECT_EQ(a.present, b.present) << what;
  EXPECT_EQ(a.shape, b.shape) << what;
  EXPECT_EQ(a.values, b.values) << what;
}

// Compares one layer kind field by field (the compiler-filled fields are not exported).
template <class T>
constexpr bool IsStaticLayerType = std::is_same_v<T, ir::HypergraphConv> || std::is_same_v<T, ir::GcnConv> ||
                                   std::is_same_v<T, ir::Relu> || std::is_same_v<T, ir::Sigmoid> ||
                                   std::is_same_v<T, ir::FeatureMaxPool> || std::is_same_v<T, ir::Concat>;

struct SameKind {
  const ir::LayerKind& other;
  std::string what;

  template <class T>
  const T* Other() const {
    const T* b = std::get_if<T>(&other);
    EXPECT_NE(b, nullptr) << what << ": kind changed to " << ir::LayerKindName(other);
    return b;
  }
  void operator()(const std::monostate&) const { ADD_FAILURE() << what << ": no kind"; }
  // Static layers: the same alternative here; the static export test compares their text.
  template <class T, std::enable_if_t<IsStaticLayerType<T>, int> = 0>
  void operator()(const T&) const { Other<T>(); }
  // A defined op: the same kind, fields (through its export) and tensors.
  void operator()(const ir::DefinedLayer& a) const {
    const auto* b = Other<ir::DefinedLayer>();
    if (!b) return;
    EXPECT_STREQ(a.op().kind(), b->op().kind()) << what;
    ASSERT_EQ(a.op().tensors().size(), b->op().tensors().size()) << what;
    for (size_t i = 0; i < a.op().tensors().size(); ++i) {
      ASSERT_EQ(a.op().tensors()[i].size(), b->op().tensors()[i].size()) << what;
      for (size_t t = 0; t < a.op().tensors()[i].size(); ++t) {
        ExpectSameTensor(a.op().tensors()[i][t], b->op().tensors()[i][t], what + " tensor " + std::to_string(i));
      }
    }
  }
  void operator()(const ir::TemporalMaxPool& a) const {
    if (const auto* b = Other<ir::TemporalMaxPool>()) {
      EXPECT_EQ(a.window, b->window) << what;
      EXPECT_EQ(a.stride, b->stride) << what;
    }
  }
  void operator()(const ir::TagConv& a) const {
    const auto* b = Other<ir::TagConv>();
    if (!b) return;
    EXPECT_EQ(a.k, b->k) << what;
    EXPECT_EQ(a.in_channels, b->in_channels) << what;
    EXPECT_EQ(a.out_channels, b->out_channels) << what;
    EXPECT_EQ(a.symmetric_normalization, b->symmetric_normalization) << what;
    EXPECT_EQ(a.normalization_specified, b->normalization_specified) << what;
    EXPECT_EQ(a.add_self_loops, b->add_self_loops) << what;
    ASSERT_EQ(a.hop_weights.size(), b->hop_weights.size()) << what;
    for (size_t h = 0; h < a.hop_weights.size(); ++h) {
      ExpectSameTensor(a.hop_weights[h], b->hop_weights[h], what + " hop " + std::to_string(h));
    }
    ExpectSameTensor(a.bias, b->bias, what + " bias");
  }
  void operator()(const ir::BatchNorm& a) const {
    const auto* b = Other<ir::BatchNorm>();
    if (!b) return;
    EXPECT_EQ(a.channels, b->channels) << what;
    EXPECT_EQ(a.eps, b->eps) << what;
    EXPECT_EQ(a.alpha, b->alpha) << what;
    EXPECT_EQ(a.v_th, b->v_th) << what;
    ExpectSameTensor(a.gamma, b->gamma, what + " gamma");
    ExpectSameTensor(a.beta, b->beta, what + " beta");
    ExpectSameTensor(a.running_mean, b->running_mean, what + " running_mean");
    ExpectSameTensor(a.running_var, b->running_var, what + " running_var");
  }
  void operator()(const ir::Lif& a) const {
    if (const auto* b = Other<ir::Lif>()) {
      EXPECT_EQ(a.decay, b->decay) << what;
      EXPECT_EQ(a.threshold, b->threshold) << what;
      EXPECT_EQ(a.reset, b->reset) << what;
    }
  }
  void operator()(const ir::Linear& a) const {
    const auto* b = Other<ir::Linear>();
    if (!b) return;
    EXPECT_EQ(a.in_features, b->in_features) << what;
    EXPECT_EQ(a.out_features, b->out_features) << what;
    ExpectSameTensor(a.weight, b->weight, what + " weight");
    ExpectSameTensor(a.bias, b->bias, what + " bias");
  }
  void operator()(const ir::Flatten&) const { Other<ir::Flatten>(); }
  void operator()(const ir::SpikeRate&) const { Other<ir::SpikeRate>(); }
  void operator()(const ir::Voting& a) const {
    if (const auto* b = Other<ir::Voting>()) {
      EXPECT_EQ(a.num_classes, b->num_classes) << what;
      EXPECT_EQ(a.group_size, b->group_size) << what;
    }
  }
};

void ExpectSameGraph(const ir::GraphSpec& a, const ir::GraphSpec& b) {
  ASSERT_EQ(a.index(), b.index());
  if (const auto* e = std::get_if<ir::EdgeList>(&a)) {
    EXPECT_EQ(e->source, std::get<ir::EdgeList>(b).source);
    EXPECT_EQ(e->target, std::get<ir::EdgeList>(b).target);
  } else if (const auto* k = std::get_if<ir::KnnRule>(&a)) {
    EXPECT_EQ(k->k, std::get<ir::KnnRule>(b).k);
  } else if (const auto* m = std::get_if<ir::MstRule>(&a)) {
    EXPECT_EQ(m->root, std::get<ir::MstRule>(b).root);
    EXPECT_EQ(m->radius, std::get<ir::MstRule>(b).radius);
  }
}

void ExpectSameModel(const ir::Model& a, const ir::Model& b) {
  EXPECT_EQ(a.ir_version, b.ir_version);
  EXPECT_EQ(a.producer, b.producer);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.output, b.output);
  EXPECT_EQ(a.num_classes, b.num_classes);
  EXPECT_EQ(a.sensor.name, b.sensor.name);
  EXPECT_EQ(a.sensor.num_taxels, b.sensor.num_taxels);
  EXPECT_EQ(a.sensor.position_dims, b.sensor.position_dims);
  EXPECT_EQ(a.sensor.positions, b.sensor.positions);
  ExpectSameGraph(a.sensor.graph, b.sensor.graph);
  EXPECT_EQ(a.inputs[0].name, b.inputs[0].name);
  EXPECT_EQ(a.inputs[0].taxels, b.inputs[0].taxels);
  EXPECT_EQ(a.inputs[0].channels, b.inputs[0].channels);
  EXPECT_EQ(a.inputs[0].time_bins, b.inputs[0].time_bins);
  EXPECT_EQ(a.inputs[0].binary, b.inputs[0].binary);
  EXPECT_EQ(a.inputs[0].kind_specified, b.inputs[0].kind_specified);
  ASSERT_EQ(a.layers.size(), b.layers.size());
  for (size_t i = 0; i < a.layers.size(); ++i) {
    const std::string what = "layer " + std::to_string(i) + " '" + a.layers[i].name + "'";
    EXPECT_EQ(a.layers[i].name, b.layers[i].name) << what;
    EXPECT_EQ(a.layers[i].inputs[0], b.layers[i].inputs[0]) << what;
    std::visit(SameKind{b.layers[i].kind, what}, a.layers[i].kind);
  }
}

ir::Model Import(const std::string& text) {
  auto model = ir::ImportModelText(text, kTinyPath);
  EXPECT_TRUE(model.ok()) << model.status().message();
  return model.ok() ? std::move(model).value() : ir::Model{};
}

TEST(ExportModel, RoundTripOfEveryLayerKind) {
  const ir::Model original = Import(TinyModelWith(testing::Concat(
      testing::Concat(testing::WithPool(), testing::WithBatchNorm()), testing::WithVote())));
  ASSERT_TRUE(ir::ValidateModel(original).ok());
  TempDir dir;
  const Status exported = ir::ExportModel(original, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_TRUE(exported.ok()) << exported.message();
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"out.pbtxt", "out.safetensors"}));

  auto again = ir::ImportModelFile(dir.file("out.pbtxt"));
  ASSERT_TRUE(again.ok()) << again.status().message();
  ExpectSameModel(original, *again);
  EXPECT_TRUE(ir::ValidateModel(*again).ok());

  // Tensors are named as a PyTorch state_dict names them.
  auto weights = SafetensorsFile::Open(dir.file("out.safetensors"));
  ASSERT_TRUE(weights.ok()) << weights.status().message();
  EXPECT_EQ(weights->names(),
            (std::vector<std::string>{"bn.bias", "bn.running_mean", "bn.running_var", "bn.weight",
                                      "conv.bias", "conv.lins.0.weight", "conv.lins.1.weight",
                                      "fc.bias", "fc.weight"}));
  EXPECT_EQ(weights->Get("conv.lins.1.weight")->data,
            (std::vector<float>{0.75f, 0.25f, -0.5f, 1.5f, 0, -2}));
}

TEST(ExportModel, RoundTripOfGraphRulesAndRealInput) {
  const std::vector<std::vector<Edit>> variants = {
      {{testing::kEdges, "mst { root: 2 radius: 0.7071067811865476 }\n"},
       {testing::kPositions,
        "positions { x: 0.1 y: 0 z: -1e-9 } positions { x: 1 y: 0 z: 1 } "
        "positions { x: 0 y: 1 z: 3.25 } positions { x: 1 y: 1 z: 4 }\n"}},
      {{testing::kEdges, "knn { k: 3 }\n"},
       {"kind: BINARY_SPIKES", "kind: REAL_VALUES"},
       RemoveText("    bias { shape: [3] inline { values: [0.1, 0.2, 0.3] } }\n"),
       {" normalization: SYMMETRIC", " normalization: NONE add_self_loops: true"}},
  };
  for (size_t v = 0; v < variants.size(); ++v) {
    SCOPED_TRACE("variant " + std::to_string(v));
    const ir::Model original = Import(TinyModelWith(variants[v]));
    ASSERT_TRUE(ir::ValidateModel(original).ok());
    TempDir dir;
    ASSERT_TRUE(ir::ExportModel(original, dir.file("m.pbtxt"), "m.safetensors").ok());
    auto again = ir::ImportModelFile(dir.file("m.pbtxt"));
    ASSERT_TRUE(again.ok()) << again.status().message();
    ExpectSameModel(original, *again);
  }
}

TEST(ExportModel, CompiledLayerIsRefusedAndNothingIsWritten) {
  ir::Model model = Import(testing::TinyModelText());
  std::get<ir::TagConv>(model.layers[0].kind).propagation = ir::SparseMatrix{};
  TempDir dir;
  const Status status = ir::ExportModel(model, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(status.ok());
  ExpectMessageHas(status.message(), {dir.file("out.pbtxt"), "layer 'conv'", "compiled"});
  EXPECT_TRUE(dir.entries().empty());
}

TEST(ExportModel, LayerWithoutKindIsRefusedAndNothingIsWritten) {
  ir::Model model = Import(testing::TinyModelText());
  model.layers[2].kind = std::monostate{};
  TempDir dir;
  const Status status = ir::ExportModel(model, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(status.ok());
  ExpectMessageHas(status.message(), {"layer 'flat' has no kind"});
  EXPECT_TRUE(dir.entries().empty());
}

TEST(ExportModel, MissingDirectoryFailsWithoutCreatingFiles) {
  const ir::Model model = Import(testing::TinyModelText());
  TempDir dir;
  const Status status = ir::ExportModel(model, dir.file("missing/out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(status.ok());
  EXPECT_TRUE(dir.entries().empty());
}

// The weights are written first; if the model file then cannot be written, they are removed too.
TEST(ExportModel, FailedModelWriteLeavesNoWeights) {
  const ir::Model model = Import(testing::TinyModelText());
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "out.pbtxt");  // a directory where the file goes
  const Status status = ir::ExportModel(model, dir.file("out.pbtxt"), "out.safetensors");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"out.pbtxt"}));
}

}  // namespace
}  // namespace taxel
