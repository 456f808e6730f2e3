// LintModel: warnings for legal models that are almost surely mistakes, each checked on the tiny
// model with one edit (and none on the model as it is); and values the compiler computes.
#include <gtest/gtest.h>

#include "compiler/pipeline.h"
#include "tests/ir/tiny_model.h"

namespace taxel {
namespace {

using testing::Edit;
using testing::TinyModelWith;

std::vector<std::string> WarningsOf(const std::vector<Edit>& edits) {
  auto model = ir::ImportModelText(TinyModelWith(edits), testing::kTinyPath);
  EXPECT_TRUE(model.ok()) << model.status().message();
  if (!model.ok()) return {"<import failed>"};
  auto compiled = compiler::CompileModel(std::move(model).value(), compiler::CompileOptions{});
  EXPECT_TRUE(compiled.ok()) << compiled.status().message();
  return compiled.ok() ? compiled->warnings : std::vector<std::string>{"<compile failed>"};
}

TEST(LintModel, TheTinyModelHasNoWarnings) { EXPECT_EQ(WarningsOf({}), std::vector<std::string>{}); }

TEST(LintModel, HopsOfZero) {
  const std::vector<Edit> k0 = {
      {"k: 1 in_channels", "k: 0 in_channels"},
      {"    hop_weights { shape: [3, 2] inline { values: [0.75, 0.25, -0.5, 1.5, 0, -2] } }\n", ""}};
  EXPECT_EQ(WarningsOf(k0), (std::vector<std::string>{
                                testing::kTinyPath +
                                ": layer 'conv': K = 0, so the graph conv uses no neighbours (a per-taxel linear map)"}));
}

TEST(LintModel, NoEdges) {
  EXPECT_EQ(WarningsOf({{testing::kEdges, "edges { }\n"}}),
            (std::vector<std::string>{testing::kTinyPath +
                                      ": sensor: the graph has no edges, so every graph conv sees each taxel alone"}));
}

TEST(LintModel, PoolStrideLongerThanItsInput) {
  std::vector<Edit> edits = testing::WithPool(
      "layers { name: \"pool\" input: \"events\" temporal_max_pool { window: 3 stride: 11 } }\n");
  EXPECT_EQ(WarningsOf(edits), (std::vector<std::string>{
                                   testing::kTinyPath +
                                   ": layer 'pool': stride 11 is larger than the 10 time steps it pools, so it emits "
                                   "one step"}));
}

// Extreme but finite batch-norm constants fold into an infinite scale; the compiled plan is
// checked like a plan read from a file, so the compile fails instead of producing it.
TEST(CompiledValues, BatchNormFoldingThatOverflowsIsRefused) {
  std::vector<Edit> edits = testing::WithBatchNorm();
  edits.push_back({"gamma { shape: [3] inline { values: [1, 0.5, 2] } }", "gamma { shape: [3] inline { values: [1, 3e38, 2] } }"});
  edits.push_back({"eps: 1e-5", "eps: 1e-30"});
  edits.push_back({"running_var { shape: [3] inline { values: [1, 2, 0.5] } }",
                   "running_var { shape: [3] inline { values: [1, 0, 0.5] } }"});
  auto model = ir::ImportModelText(TinyModelWith(edits), testing::kTinyPath);
  ASSERT_TRUE(model.ok()) << model.status().message();
  auto compiled = compiler::CompileModel(std::move(model).value(), compiler::CompileOptions{});
  ASSERT_FALSE(compiled.ok());
  EXPECT_NE(compiled.status().message().find("step 0 'conv' (graph_conv), bias[1]: expected a finite number, found -inf"), std::string::npos)
      << compiled.status().message();
  // Unfolded, the same constants are a batch-norm step whose scale is just as infinite.
  auto unfolded_model = ir::ImportModelText(TinyModelWith(edits), testing::kTinyPath);
  compiler::CompileOptions no_fold;
  no_fold.fold_batch_norm = false;
  auto unfolded = compiler::CompileModel(std::move(unfolded_model).value(), no_fold);
  ASSERT_FALSE(unfolded.ok());
  EXPECT_NE(unfolded.status().message().find("expected a finite number"), std::string::npos) << unfolded.status().message();
}

}  // namespace
}  // namespace taxel
