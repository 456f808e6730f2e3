// LintModel: warnings for legal models that are almost surely mistakes, each checked on the tiny
// model with one edit (and none on the model as it is).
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

}  // namespace
}  // namespace taxel
