// The model files in models/: each imports, validates and compiles, with the shapes the paper's
// architecture has. The Ev-Containers files name weights that training will produce, so here
// they get random weights of the right shapes written beside a copy of the file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "compiler/pipeline.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "plan/plan_io.h"
#include "train/init.h"
#include "tests/temp_dir.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

struct Shipped {
  const char* file;
  uint32_t time_bins, classes;
  bool pooled;
};

// Random tensors under the state_dict keys of TactileSGNet / SGCN with `classes` outputs.
std::map<std::string, FloatTensor> RandomWeights(uint32_t classes, bool tdbn) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> dist(-0.1f, 0.1f);
  auto tensor = [&](std::vector<int64_t> shape) {
    FloatTensor t{shape, {}};
    t.data.resize(static_cast<size_t>(t.num_elements()));
    for (float& v : t.data) v = dist(rng);
    return t;
  };
  std::map<std::string, FloatTensor> w;
  for (int k = 0; k < 4; ++k) w["conv1.lins." + std::to_string(k) + ".weight"] = tensor({64, 2});
  w["conv1.bias"] = tensor({64});
  if (tdbn) {
    w["bn1.weight"] = tensor({64});
    w["bn1.bias"] = tensor({64});
    w["bn1.running_mean"] = tensor({64});
    w["bn1.running_var"] = FloatTensor{{64}, std::vector<float>(64, 1.f)};
  }
  const int64_t sizes[] = {2496, 128, 256, classes};
  for (int l = 0; l < 3; ++l) {
    w["fc" + std::to_string(l + 1) + ".weight"] = tensor({sizes[l + 1], sizes[l]});
    w["fc" + std::to_string(l + 1) + ".bias"] = tensor({sizes[l + 1]});
  }
  return w;
}

class ShippedModels : public ::testing::TestWithParam<Shipped> {};

TEST_P(ShippedModels, CompileWithTheirArchitecture) {
  const Shipped& m = GetParam();
  const std::string path = testing::ModelPath(m.file);
  testing::TempDir dir;
  const std::string weights = dir.file("weights.safetensors");
  ASSERT_TRUE(WriteSafetensors(weights, RandomWeights(m.classes, m.pooled)).ok());
  auto model = ir::ImportModelFile(path, {weights});
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_EQ(model->inputs[0].time_bins, m.time_bins);
  EXPECT_TRUE(std::holds_alternative<ir::EdgeList>(model->sensor.graph));
  auto analysis = ir::ValidateModel(*model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->shapes[analysis->order.back()].dims, std::vector<uint32_t>{m.classes});
  auto compiled = compiler::CompileModel(std::move(model).value(), {});
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  const auto& conv = std::get<plan::GraphConvOp>(compiled->plan.steps[0].op);
  EXPECT_EQ(conv.hops, 3u);
  EXPECT_EQ(conv.pool_window, m.pooled ? 5u : 1u);
  EXPECT_EQ(compiled->plan.steps[0].time_steps_out, m.pooled ? (m.time_bins - 5) / 2 + 1 : m.time_bins);
}

TEST_P(ShippedModels, MissingWeightsAreNamed) {
  const Shipped& m = GetParam();
  auto model = ir::ImportModelFile(testing::ModelPath(m.file), {"/nonexistent/weights.safetensors"});
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("/nonexistent/weights.safetensors"), std::string::npos)
      << model.status().message();
  EXPECT_NE(model.status().message().find("conv1"), std::string::npos) << model.status().message();
}

INSTANTIATE_TEST_SUITE_P(Models, ShippedModels,
                         ::testing::Values(Shipped{"tactile_sgnet_objects.pbtxt", 250, 36, false},
                                           Shipped{"tactile_sgnet_containers.pbtxt", 325, 20, false},
                                           Shipped{"sgcn_objects.pbtxt", 250, 36, true},
                                           Shipped{"sgcn_containers.pbtxt", 325, 20, true}),
                         [](const auto& info) {
                           std::string name = info.param.file;
                           return name.substr(0, name.find('.'));
                         });

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// Moving the linear weights into the plan (what `taxel compile` does) changes nothing in it.
TEST(MovedWeights, GiveTheSamePlanAndEmptyTheModelsMatrices) {
  for (const char* file : {"tactile_sgnet_objects.pbtxt", "hgcn_A_tacpos.pbtxt"}) {
    SCOPED_TRACE(file);
    ir::ImportOptions import;
    import.architecture_only = true;  // the hand models' weights are drawn, not shipped
    auto model = ir::ImportModelFile(testing::ModelPath(file), import);
    ASSERT_TRUE(model.ok()) << model.status().message();
    train::InitializeParameters(*model, 5);
    compiler::CompileOptions keep, move;
    move.keep_model_weights = false;
    auto kept = compiler::CompileModel(*model, keep);
    auto moved = compiler::CompileModel(*model, move);
    ASSERT_TRUE(kept.ok()) << kept.status().message();
    ASSERT_TRUE(moved.ok()) << moved.status().message();
    EXPECT_EQ(plan::SerializePlan(kept->plan), plan::SerializePlan(moved->plan));
    size_t emptied = 0;
    for (const ir::Layer& layer : moved->optimized.layers) {
      if (const auto* linear = std::get_if<ir::Linear>(&layer.kind)) {
        EXPECT_TRUE(linear->weight.values.empty()) << layer.name;
        ++emptied;
      }
    }
    EXPECT_GT(emptied, 0u);
  }
}

}  // namespace
}  // namespace taxel
