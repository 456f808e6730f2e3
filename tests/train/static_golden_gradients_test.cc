// The static training network on the PyTorch golden cases (HGCN over 22 patch hyperedges, the
// GCN baseline): its forward equals the reference output, and, opt-in, its gradients of the
// BCE loss equal a PyTorch autograd dump (bench/pytorch_hgcn_gradients.py, in float64).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "tests/golden_case.h"
#include "tests/static_golden_models.h"
#include "tests/test_models.h"
#include "train/network.h"
#include "train/static_network.h"
#include "train/static_trainer.h"

namespace taxel {
namespace {

struct GoldenInputs {
  FloatTensor x, joints, expected;
};

GoldenInputs ReadInputs(const std::string& golden) {
  GoldenInputs in;
  for (auto [name, into] : {std::pair<const char*, FloatTensor*>{"input_x.npy", &in.x},
                            {"input_joints.npy", &in.joints},
                            {"expected_output.npy", &in.expected}}) {
    auto t = ReadNpy(testing::GoldenDir(golden) + "/" + name);
    EXPECT_TRUE(t.ok()) << t.status().message();
    if (t.ok()) *into = std::move(t).value();
  }
  return in;
}

// The dump's targets: t[b][j] = (b + j) % 2.
std::vector<float> Targets(uint32_t batch, uint32_t outputs) {
  std::vector<float> t;
  for (uint32_t b = 0; b < batch; ++b) {
    for (uint32_t j = 0; j < outputs; ++j) t.push_back(static_cast<float>((b + j) % 2));
  }
  return t;
}

// The weights-file key a trained parameter came from ("<file>:<key>" is the tensor's origin).
std::string KeyOf(const ir::Model& model, const std::string& parameter) {
  const size_t dot = parameter.rfind('.');
  const std::string layer = parameter.substr(0, dot), field = parameter.substr(dot + 1);
  for (const ir::Layer& l : model.layers) {
    if (l.name != layer) continue;
    const ir::Tensor* t = nullptr;
    std::visit([&](const auto& kind) {
      using K = std::decay_t<decltype(kind)>;
      if constexpr (std::is_same_v<K, ir::HypergraphConv> || std::is_same_v<K, ir::GcnConv> ||
                    std::is_same_v<K, ir::Linear>) {
        t = field == "weight" ? &kind.weight : &kind.bias;
      }
    }, l.kind);
    if (t) return t->origin.substr(t->origin.rfind(':') + 1);
  }
  return parameter;
}

using ModelLoader = Expected<ir::Model> (*)();
struct Case {
  const char* golden;
  ModelLoader load;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.golden; }

class StaticGoldenTraining : public ::testing::TestWithParam<Case> {};

TEST_P(StaticGoldenTraining, ForwardMatchesTheReferenceOutput) {
  const Case& c = GetParam();
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(c.golden));
  const ir::Model model = testing::Must(c.load(), "model");
  const GoldenInputs in = ReadInputs(c.golden);
  auto net = testing::Must(train::StaticNetwork::Build(model), "network");
  const uint32_t batch = static_cast<uint32_t>(in.x.shape[0]);
  const train::Activation& out = net->Forward({in.x.data.data(), in.joints.data.data()}, batch, train::Mode::kTrain);
  ASSERT_EQ(out.values.size(), in.expected.data.size());
  for (size_t i = 0; i < out.values.size(); ++i) EXPECT_NEAR(out.values[i], in.expected.data[i], 1e-5) << i;
}

TEST_P(StaticGoldenTraining, GradientsMatchTorchAutogradDump) {
  const Case& c = GetParam();
  const char* dump = std::getenv("TAXEL_TORCH_STATIC_GRADIENTS");
  if (dump == nullptr || *dump == 0) {
    GTEST_SKIP() << "set TAXEL_TORCH_STATIC_GRADIENTS to the folder written by "
                    "bench/pytorch_hgcn_gradients.py --out FOLDER";
  }
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(c.golden));
  auto file = SafetensorsFile::Open(std::string(dump) + "/" + c.golden + ".safetensors");
  ASSERT_TRUE(file.ok()) << file.status().message();
  const ir::Model model = testing::Must(c.load(), "model");
  const GoldenInputs in = ReadInputs(c.golden);
  train::StaticNetworkOptions options;
  options.input_gradients = true;
  auto net = testing::Must(train::StaticNetwork::Build(model, options), "network");
  const uint32_t batch = static_cast<uint32_t>(in.x.shape[0]), outputs = net->outputs();
  net->Forward({in.x.data.data(), in.joints.data.data()}, batch, train::Mode::kTrain);
  const std::vector<float> targets = Targets(batch, outputs);
  std::vector<float> grad(targets.size());
  const double loss =
      train::BinaryCrossEntropyWithLogits(net->logits()->values.data(), targets.data(), batch, outputs, grad.data()) /
      batch;
  net->Backward(grad.data(), true);
  EXPECT_NEAR(loss, testing::Must(file->Get("loss"), "loss").data[0], 1e-6);

  auto compare = [&](const std::string& key, const std::vector<float>& got) {
    auto want = file->Get(key);
    ASSERT_TRUE(want.ok()) << want.status().message();
    ASSERT_EQ(want->data.size(), got.size()) << key;
    double largest = 0;
    for (float v : want->data) largest = std::max(largest, double{std::fabs(v)});
    for (size_t i = 0; i < got.size(); ++i) {
      ASSERT_NEAR(got[i], want->data[i], 1e-3 * largest + 1e-7) << key << "[" << i << "] (largest " << largest << ")";
    }
  };
  size_t compared = 0;
  for (train::Parameter* p : net->parameters()) {
    compare(KeyOf(model, p->name), p->grad);
    ++compared;
  }
  compare("grad_input.x", net->input_gradient(0));
  compare("grad_input.joints", net->input_gradient(1));
  EXPECT_GE(compared, 18u);
}

INSTANTIATE_TEST_SUITE_P(Cases, StaticGoldenTraining,
                         ::testing::Values(Case{"hgcn_22patches", static_golden::HgcnModel},
                                           Case{"gcn_allegro_patchgrid", static_golden::GcnModel}),
                         [](const auto& info) { return std::string(info.param.golden); });

}  // namespace
}  // namespace taxel
