// Parity of the static (HGCN family) path with the PyTorch reference cases: HGCN over the 22
// patch hyperedges, the GCN baseline (PyG GCNConv) and PyG's HypergraphConv with weighted,
// overlapping hyperedges. Output within 1e-5 and every stored intermediate within rtol 1e-4,
// through model file -> compile -> plan file -> executor, for every operator form, Theta order
// and fusion setting, in batch mode (1 and 2 threads, over several blocks) and one frame at a time.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <unistd.h>

#include "ir/model_import.h"
#include "plan/plan_io.h"
#include "tests/golden_case.h"
#include "tests/static_golden_models.h"

namespace taxel {
namespace {

using static_golden::GcnModel;
using static_golden::HgcnModel;
using static_golden::ReadConfig;
using static_golden::Weights;

struct Variant {
  std::string label;
  compiler::CompileOptions options;
};
void PrintTo(const Variant& v, std::ostream* os) { *os << v.label; }

std::vector<Variant> Variants() {
  std::vector<Variant> out;
  for (auto [form_label, form] : {std::pair<const char*, std::optional<ir::PropagationForm>>{"auto", std::nullopt},
                                  {"factored", ir::PropagationForm::kFactored},
                                  {"sparse", ir::PropagationForm::kSparse},
                                  {"dense", ir::PropagationForm::kDense}}) {
    for (auto [theta_label, theta] : {std::pair<const char*, std::optional<bool>>{"", std::nullopt},
                                      {"_theta_first", true},
                                      {"_theta_after", false}}) {
      for (bool fuse : {true, false}) {
        compiler::CompileOptions o;
        o.force_propagation = form;
        o.force_theta_first = theta;
        o.fuse_epilogue = fuse;
        out.push_back({std::string(form_label) + theta_label + (fuse ? "" : "_unfused"), o});
      }
    }
  }
  return out;
}

FloatTensor MustRead(const std::string& path) {
  auto t = ReadNpy(path);
  EXPECT_TRUE(t.ok()) << t.status().message();
  return t.ok() ? std::move(t).value() : FloatTensor{};
}

// |found - expected| <= atol + rtol |expected| everywhere; reports the worst entry.
void ExpectClose(const float* found, const std::vector<float>& expected, double atol, double rtol,
                 const std::string& what) {
  size_t worst = 0;
  double worst_excess = -1;
  for (size_t i = 0; i < expected.size(); ++i) {
    const double diff = std::fabs(double{found[i]} - expected[i]);
    const double excess = diff - (atol + rtol * std::fabs(expected[i]));
    if (excess > worst_excess) worst_excess = excess, worst = i;
  }
  EXPECT_LE(worst_excess, 0.0) << what << ": at flat index " << worst << " found " << found[worst] << ", expected "
                               << expected[worst];
}

// One static golden case: how to build its model, which stored tensors to compare at which step.
struct StaticCase {
  std::string golden;
  std::function<Expected<ir::Model>()> model;
  // expected tensor -> (step when fused, step when not); "" = not observable in that setting.
  std::vector<std::tuple<std::string, std::string, std::string>> intermediates;
  bool has_joints = true;
};
void PrintTo(const StaticCase& c, std::ostream* os) { *os << c.golden; }

// PyG HypergraphConv x2 over the reference's 30 weighted hyperedges, written as a model file.
Expected<ir::Model> PygModel() {
  const nlohmann::json config = ReadConfig("hgcn_pyg_hypergraphconv_weighted");
  const auto& lists = config["hypergraph"]["hyperedge_node_lists"];
  const auto& weights = config["hypergraph"]["hyperedge_weight"];
  std::string text = "ir_version: 2 name: \"pyg\" execution: STATIC\n"
                     "sensor { name: \"hand\" num_taxels: 384 hypergraphs { name: \"w\"\n";
  for (size_t e = 0; e < lists.size(); ++e) {
    text += " hyperedges { taxels: [";
    for (size_t i = 0; i < lists[e].size(); ++i) text += (i ? ", " : "") + std::to_string(lists[e][i].get<int>());
    char w[64];
    std::snprintf(w, sizeof w, "%.9g", weights[e].get<double>());
    text += std::string("] weight: ") + w + " }\n";
  }
  text += "} }\ninputs { name: \"x\" taxels: 384 channels: 6 kind: REAL_VALUES }\n"
          "layers { name: \"hconv1\" input: \"x\" hypergraph_conv { hypergraph: \"w\" in_channels: 6 out_channels: 16"
          " normalization: PYG weight { external { key: \"hconv1.lin.weight\" } } bias { external { key: \"hconv1.bias\" } } } }\n"
          "layers { name: \"relu1\" input: \"hconv1\" relu {} }\n"
          "layers { name: \"hconv2\" input: \"relu1\" hypergraph_conv { hypergraph: \"w\" in_channels: 16 out_channels: 8"
          " normalization: PYG weight { external { key: \"hconv2.lin.weight\" } } bias { external { key: \"hconv2.bias\" } } } }\n"
          "layers { name: \"flat\" input: \"hconv2\" flatten {} }\n"
          "layers { name: \"fc\" input: \"flat\" linear { in_features: 3072 out_features: 5"
          " weight { external { key: \"fc.weight\" } } bias { external { key: \"fc.bias\" } } } }\n"
          "layers { name: \"out\" input: \"fc\" sigmoid {} }\n";
  return ir::ImportModelText(text, testing::GoldenDir("hgcn_pyg_hypergraphconv_weighted") + "/model.pbtxt",
                             {Weights("hgcn_pyg_hypergraphconv_weighted")});
}

std::vector<StaticCase> Cases() {
  return {
      {"hgcn_22patches", HgcnModel,
       {{"hconv1_out", "hconv1", "relu1"},
        {"hconv3_pooled_sample0", "hconv3", "pool3"},
        {"hconv5_pooled", "hconv5", "pool5"},
        {"fc1_out", "fc1", "pool6"},
        {"logits", "", "fc4"}}},
      {"gcn_allegro_patchgrid", GcnModel,
       {{"gconv1_out", "gconv1", "relu1"},
        {"gconv2_out_sample0", "gconv2", "relu2"},
        {"gconv3_pooled_sample0", "gconv3", "pool3"},
        {"gconv4_pooled_sample0", "gconv4", "pool4"},
        {"gconv5_pooled", "gconv5", "pool5"},
        {"fc_in", "cat", "cat"},
        {"fc1_out", "fc1", "pool6"},
        {"fc2_out", "fc2", "pool7"},
        {"fc3_out", "fc3", "pool8"},
        {"logits", "", "fc4"}}},
      {"hgcn_pyg_hypergraphconv_weighted", PygModel,
       {{"hconv1_out", "", "hconv1"}, {"hconv2_out", "hconv2", "hconv2"}, {"logits", "", "fc"}},
       false},
  };
}

// The step whose name is `layer` or starts with "layer+" (a flatten appends its name).
int64_t StepNamed(const plan::Plan& plan, const std::string& layer) {
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const std::string& n = plan.steps[i].name;
    if (n == layer || n.rfind(layer + "+", 0) == 0) return static_cast<int64_t>(i);
  }
  return -1;
}

class StaticGolden : public ::testing::TestWithParam<std::tuple<StaticCase, Variant>> {};

TEST_P(StaticGolden, MatchesPyTorch) {
  const auto& [c, variant] = GetParam();
  const std::string dir = testing::GoldenDir(c.golden);
  TAXEL_SKIP_UNLESS_EXISTS(dir + "/expected.safetensors");
  auto model = c.model();
  ASSERT_TRUE(model.ok()) << model.status().message();
  if (variant.options.force_propagation == ir::PropagationForm::kFactored && c.golden == "gcn_allegro_patchgrid") {
    // A GCN operator has no factored form; the compiler says so.
    auto refused = compiler::CompileModel(*model, variant.options);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.status().message().find("the factored form needs a hypergraph operator"), std::string::npos);
    return;
  }
  auto compiled = compiler::CompileModel(std::move(model).value(), variant.options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  // The executor sees only the plan file.
  const std::string path = ::testing::TempDir() + "/static_golden_" + std::to_string(::getpid()) + ".plan";
  ASSERT_TRUE(plan::WritePlanFile(compiled->plan, path).ok());
  auto exec = executor::Executor::Load(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(exec.ok()) << exec.status().message();

  const FloatTensor x = MustRead(dir + "/input_x.npy");
  const FloatTensor expected_out = MustRead(dir + "/expected_output.npy");
  FloatTensor joints;
  if (c.has_joints) joints = MustRead(dir + "/input_joints.npy");
  auto expected = SafetensorsFile::Open(dir + "/expected.safetensors");
  ASSERT_TRUE(expected.ok()) << expected.status().message();
  const size_t batch = static_cast<size_t>(x.shape[0]);
  std::vector<executor::InputView> inputs = {{x.data.data(), x.shape}};
  if (c.has_joints) inputs.push_back({joints.data.data(), joints.shape});

  // Batch mode with every intermediate kept.
  executor::BatchOptions traced;
  traced.trace = true;
  auto result = exec->RunStatic(inputs, traced);
  ASSERT_TRUE(result.ok()) << result.status().message();
  ExpectClose(result->scores.data(), expected_out.data, 1e-5, 0, "output");
  const bool fused = variant.options.fuse_epilogue;
  for (const auto& [tensor, fused_step, unfused_step] : c.intermediates) {
    const std::string& step_name = fused ? fused_step : unfused_step;
    if (step_name.empty()) continue;
    const int64_t step = StepNamed(exec->plan(), step_name);
    ASSERT_GE(step, 0) << "no step " << step_name;
    const FloatTensor want = testing::MustGet(*expected, tensor);
    const std::vector<float>& got = result->trace[static_cast<size_t>(step)].first_output;
    ASSERT_GE(got.size(), want.data.size()) << tensor;  // *_sample0 tensors are sample 0 only
    ExpectClose(got.data(), want.data, 1e-6, 1e-4, tensor + " at step " + step_name);
  }

  // Several blocks of samples over 1 and 2 threads: the golden samples repeated.
  const size_t copies = 10, big = batch * copies;
  std::vector<float> xs, js;
  for (size_t k = 0; k < copies; ++k) {
    xs.insert(xs.end(), x.data.begin(), x.data.end());
    js.insert(js.end(), joints.data.begin(), joints.data.end());
  }
  std::vector<executor::InputView> many = {{xs.data(), {static_cast<int64_t>(big), x.shape[1], x.shape[2]}}};
  if (c.has_joints) many.push_back({js.data(), {static_cast<int64_t>(big), joints.shape[1]}});
  std::vector<float> one_thread;
  for (int threads : {1, 2}) {
    executor::BatchOptions o;
    o.threads = threads;
    auto r = exec->RunStatic(many, o);
    ASSERT_TRUE(r.ok()) << r.status().message();
    for (size_t k = 0; k < copies; ++k) {
      ExpectClose(r->scores.data() + k * expected_out.data.size(), expected_out.data, 1e-5, 0,
                  "output, copy " + std::to_string(k) + ", " + std::to_string(threads) + " threads");
    }
    if (threads == 1) one_thread = r->scores;
    else EXPECT_EQ(r->scores, one_thread) << "results depend on the thread count";
  }

  // One frame at a time through a session of capacity 1, as a control loop runs it.
  auto session = exec->NewStaticSession(1);
  ASSERT_TRUE(session.ok()) << session.status().message();
  const size_t outputs = expected_out.data.size() / batch;
  std::vector<float> scores(outputs);
  for (size_t b = 0; b < batch; ++b) {
    const float* frame[2] = {x.data.data() + b * x.data.size() / batch,
                             c.has_joints ? joints.data.data() + b * joints.data.size() / batch : nullptr};
    ASSERT_TRUE(session->Run(frame, c.has_joints ? 2 : 1, 1, scores.data()).ok());
    ExpectClose(scores.data(), std::vector<float>(expected_out.data.begin() + b * outputs,
                                                  expected_out.data.begin() + (b + 1) * outputs),
                1e-5, 0, "single frame " + std::to_string(b));
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, StaticGolden, ::testing::Combine(::testing::ValuesIn(Cases()), ::testing::ValuesIn(Variants())),
                         [](const auto& info) {
                           return std::get<0>(info.param).golden + "_" + std::get<1>(info.param).label;
                         });

}  // namespace
}  // namespace taxel
