// ChebConv against torch_geometric.nn.ChebConv's procedure, written out here in double: drop
// self loops; the symmetric Laplacian with degrees counted at the edge's source
// (get_laplacian); scaled by 2 / lambda_max = 1; self loops of weight -1 added; then
// Z_0 = X, Z_1 = L X, Z_k = 2 L Z_{k-1} - Z_{k-2}, out = sum_k Z_k Theta_k^T + bias. The graph
// has a taxel without edges and a self loop, which PyG treats specially. Then the op's own
// rules, its file form, `taxel init`'s draws, and training through it.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "compiler/pipeline.h"
#include "ir/defined_op.h"
#include "ir/model_export.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "tests/compiler/static_builder.h"
#include "tests/train/train_test_util.h"
#include "train/init.h"
#include "train/static_network.h"

namespace taxel {
namespace {

using Matrix = std::vector<std::vector<double>>;  // [taxel][channel]

// A path 0-1-2-3-4 both ways, a chord 1-4, a self loop on 2, and taxel 5 without edges.
ir::EdgeList TestGraph() {
  ir::EdgeList e;
  for (auto [s, t] : std::vector<std::pair<uint32_t, uint32_t>>{{0, 1}, {1, 2}, {2, 3}, {3, 4}, {1, 4}}) {
    e.source.push_back(s), e.target.push_back(t);
    e.source.push_back(t), e.target.push_back(s);
  }
  e.source.push_back(2), e.target.push_back(2);
  return e;
}
constexpr uint32_t kTaxels = 6;

// PyG's scaled Laplacian applied to x: out[target] += w(source, target) x[source].
Matrix ApplyLaplacian(const ir::EdgeList& edges, const Matrix& x) {
  std::vector<uint32_t> source, target;
  for (size_t e = 0; e < edges.source.size(); ++e) {
    if (edges.source[e] == edges.target[e]) continue;  // remove_self_loops
    source.push_back(edges.source[e]), target.push_back(edges.target[e]);
  }
  std::vector<double> degree(x.size(), 0.0);
  for (uint32_t s : source) degree[s] += 1.0;  // get_laplacian: scatter over row = source
  Matrix out(x.size(), std::vector<double>(x[0].size(), 0.0));
  for (size_t e = 0; e < source.size(); ++e) {
    const double w = -1.0 / std::sqrt(degree[source[e]] * degree[target[e]]);  // * 2 / lambda_max = 1
    for (size_t c = 0; c < x[0].size(); ++c) out[target[e]][c] += w * x[source[e]][c];
  }
  // The Laplacian's self loops (1, times 2 / lambda_max) and add_self_loops(fill_value=-1) cancel
  // on every taxel, the one without edges included.
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t c = 0; c < x[0].size(); ++c) out[i][c] += (1.0 - 1.0) * x[i][c];
  }
  return out;
}

Matrix PygChebConv(const ir::EdgeList& edges, const Matrix& x, const ir::DefinedOp& op) {
  const std::vector<ir::Tensor>& lins = op.tensors_of("lins");
  const std::vector<ir::Tensor>& bias = op.tensors_of("bias");
  const size_t in = x[0].size(), out_channels = lins[0].shape[0];
  Matrix out(x.size(), std::vector<double>(out_channels, 0.0));
  Matrix previous, current = x;
  for (size_t k = 0; k < lins.size(); ++k) {
    if (k == 1) {
      previous = current;
      current = ApplyLaplacian(edges, current);
    } else if (k > 1) {
      Matrix next = ApplyLaplacian(edges, current);
      for (size_t i = 0; i < x.size(); ++i) {
        for (size_t c = 0; c < in; ++c) next[i][c] = 2.0 * next[i][c] - previous[i][c];
      }
      previous = current;
      current = next;
    }
    for (size_t i = 0; i < x.size(); ++i) {
      for (size_t o = 0; o < out_channels; ++o) {
        for (size_t c = 0; c < in; ++c) out[i][o] += current[i][c] * lins[k].values[o * in + c];
      }
    }
  }
  for (size_t i = 0; i < x.size(); ++i) {
    for (size_t o = 0; o < out_channels && !bias.empty(); ++o) out[i][o] += bias[0].values[o];
  }
  return out;
}

ir::Model StaticChebModel(uint32_t k, uint32_t in, uint32_t out, uint32_t seed) {
  static_test::StaticBuilder b(kTaxels, in, 0, seed);
  b.Edges(TestGraph());
  ir::Model model = b.Build();
  std::mt19937 rng(seed);
  model.layers = {{"cheb", {"x"}, testing::RandomChebConv(k, in, out, rng)}, {"flat", {"cheb"}, ir::Flatten{}}};
  model.output = "flat";
  model.ir_version = 3;
  return model;
}

const ir::DefinedOp& OpOf(const ir::Model& model, size_t layer) {
  return std::get<ir::DefinedLayer>(model.layers[layer].kind).op();
}

TEST(ChebConv, StaticFramesMatchPygForEveryNumberOfTerms) {
  constexpr uint32_t kIn = 3, kOut = 4, kFrames = 3;
  for (uint32_t k = 1; k <= 6; ++k) {
    const ir::Model model = StaticChebModel(k, kIn, kOut, 40 + k);
    std::mt19937 rng(k);
    const std::vector<float> x = testing::RandomValues(kFrames * kTaxels * kIn, rng, -1.f, 1.f);
    for (ir::ConvOrder order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs}) {
      compiler::CompileOptions options;
      options.force_conv_order = order;
      const executor::Executor exec = testing::MakeExecutor(model, options);
      const auto run = testing::Must(exec.RunStatic({{x.data(), {kFrames, kTaxels, kIn}}}));
      ASSERT_EQ(run.scores.size(), size_t{kFrames} * kTaxels * kOut);
      for (uint32_t f = 0; f < kFrames; ++f) {
        Matrix frame(kTaxels, std::vector<double>(kIn));
        for (uint32_t i = 0; i < kTaxels; ++i) {
          for (uint32_t c = 0; c < kIn; ++c) frame[i][c] = x[(f * kTaxels + i) * kIn + c];
        }
        const Matrix want = PygChebConv(TestGraph(), frame, OpOf(model, 0));
        for (uint32_t i = 0; i < kTaxels; ++i) {
          for (uint32_t o = 0; o < kOut; ++o) {
            EXPECT_NEAR(run.scores[(f * kTaxels + i) * kOut + o], want[i][o], 1e-5)
                << "K=" << k << " " << ir::ConvOrderName(order) << " frame " << f << " taxel " << i;
          }
        }
      }
    }
  }
}

// In a spiking model the conv's output at each bin is the convolution of that bin's events.
TEST(ChebConv, EachSpikingBinMatchesPyg) {
  constexpr uint32_t kIn = 2, kOut = 3, kBins = 8;
  testing::ModelBuilder b(kTaxels, kIn, kBins, true, 12);
  b.Graph(TestGraph()).Cheb("cheb", 3, kOut).Lif("spike").Flatten("flat").SpikeRate("rate");
  ir::Model model = b.Build();
  model.ir_version = 3;
  std::mt19937 rng(3);
  const std::vector<float> events = testing::RandomBinary(kTaxels * kIn * kBins, rng, 0.4);  // [taxel][channel][bin]
  // Every order the compiler may choose on binary input, the event-driven one included.
  for (ir::ConvOrder order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs, ir::ConvOrder::kEventColumns}) {
    compiler::CompileOptions options;
    options.force_conv_order = order;
    const executor::Executor exec = testing::MakeExecutor(model, options);
    executor::Stream stream = exec.NewStream();
    for (uint32_t t = 0; t < kBins; ++t) {
      std::vector<float> bin(kTaxels * kIn);
      for (uint32_t i = 0; i < kTaxels * kIn; ++i) bin[i] = events[i * kBins + t];
      ASSERT_TRUE(stream.Push(bin.data(), bin.size()).ok());
      Matrix x(kTaxels, std::vector<double>(kIn));
      for (uint32_t i = 0; i < kTaxels; ++i) {
        for (uint32_t c = 0; c < kIn; ++c) x[i][c] = bin[i * kIn + c];
      }
      const Matrix want = PygChebConv(TestGraph(), x, OpOf(model, 0));
      const std::vector<float>& out = stream.step_output(0);
      for (uint32_t i = 0; i < kTaxels; ++i) {
        for (uint32_t o = 0; o < kOut; ++o) {
          EXPECT_NEAR(out[i * kOut + o], want[i][o], 1e-5) << ir::ConvOrderName(order) << " bin " << t << " taxel " << i;
        }
      }
    }
  }
}

Status Validate(const ir::Model& model) { return ir::ValidateModel(model).status(); }

TEST(ChebConvRejects, TermsTensorsChannelsAndGraphs) {
  const auto message = [](const ir::Model& model) { return Validate(model).message(); };
  {
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    EXPECT_TRUE(Validate(model).ok()) << Validate(model).message();
  }
  for (uint32_t k : {0u, 7u}) {
    std::mt19937 rng(1);
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    model.layers[0].kind = testing::RandomChebConv(k, 2, 4, rng);
    EXPECT_NE(message(model).find("layer 'cheb' (cheb_conv), field 'k': expected 1..6 Chebyshev terms, found " +
                                  std::to_string(k)),
              std::string::npos)
        << message(model);
  }
  {
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    std::get<ir::DefinedLayer>(model.layers[0].kind).op().tensors_of("lins").pop_back();
    EXPECT_NE(message(model).find("field 'lins': expected 3 tensors, found 2"), std::string::npos) << message(model);
  }
  {
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    std::get<ir::DefinedLayer>(model.layers[0].kind).op().tensors_of("lins")[1].shape = {4, 3};
    EXPECT_NE(message(model).find("field 'lins[1]': expected shape [4, 2], found [4, 3]"), std::string::npos)
        << message(model);
  }
  {
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    std::get<ir::DefinedLayer>(model.layers[0].kind).op().tensors_of("bias")[0].shape = {5};
    EXPECT_NE(message(model).find("field 'bias': expected shape [4], found [5]"), std::string::npos) << message(model);
  }
  {  // the input has 2 channels
    std::mt19937 rng(1);
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    model.layers[0].kind = testing::RandomChebConv(3, 3, 4, rng);
    EXPECT_NE(message(model).find("(cheb_conv), field 'in_channels': expected 2 (the input's channels), found 3"),
              std::string::npos)
        << message(model);
  }
  {
    std::mt19937 rng(1);
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    model.layers[0].kind = testing::RandomChebConv(3, 2, 4, rng, "knn6");
    EXPECT_NE(message(model).find("field 'graph': expected one of the sensor's graphs (it names none), found 'knn6'"),
              std::string::npos)
        << message(model);
  }
  {  // a model whose only graph reader is a ChebConv still needs the sensor's graph
    ir::Model model = StaticChebModel(3, 2, 4, 1);
    model.sensor.graph = std::monostate{};
    EXPECT_FALSE(Validate(model).ok());
    EXPECT_NE(message(model).find("graph"), std::string::npos) << message(model);
  }
}

// The file form: PyG's state_dict keys, and a round trip that keeps every value.
TEST(ChebConvFile, ExportsPygKeysAndReadsBack) {
  const ir::Model model = StaticChebModel(3, 2, 4, 5);
  std::map<std::string, FloatTensor> tensors;
  const std::string text = testing::Must(ir::ModelToText(model, "cheb.safetensors", &tensors));
  EXPECT_NE(text.find("cheb_conv {"), std::string::npos) << text;
  EXPECT_NE(text.find("ir_version: 3"), std::string::npos) << text;
  for (const char* key : {"cheb.lins.0.weight", "cheb.lins.1.weight", "cheb.lins.2.weight", "cheb.bias"}) {
    EXPECT_EQ(tensors.count(key), 1u) << key;
  }
  EXPECT_EQ(tensors.size(), 4u);
  const std::vector<float>& lin1 = tensors.at("cheb.lins.1.weight").data;
  EXPECT_EQ(lin1, OpOf(model, 0).tensors_of("lins")[1].values);

  // Back in, architecture only (the weights file is not written here).
  ir::Model architecture = testing::Must(ir::ImportModelText(text, "cheb.pbtxt", ir::ImportOptions{"", true}));
  const ir::DefinedOp& op = OpOf(architecture, 0);
  EXPECT_STREQ(op.kind(), "cheb_conv");
  ASSERT_EQ(op.tensors_of("lins").size(), 3u);
  EXPECT_EQ(op.tensors_of("lins")[2].origin, "cheb.safetensors:cheb.lins.2.weight");
  EXPECT_EQ(op.tensors_of("lins")[2].shape, (std::vector<int64_t>{4, 2}));
  EXPECT_EQ(op.tensors_of("bias")[0].origin, "cheb.safetensors:cheb.bias");
  const std::string again = testing::Must(ir::ModelToText(architecture, "cheb.safetensors", nullptr));
  EXPECT_EQ(again, text);
}

TEST(ChebConvFile, AnUnknownFieldOrKindIsAnError) {
  const ir::Model model = StaticChebModel(2, 2, 4, 5);
  std::string text = testing::Must(ir::ModelToText(model, "cheb.safetensors", nullptr));
  std::string bad = text;
  bad.replace(bad.find("in_channels"), 11, "in_channelz");
  auto refused = ir::ImportModelText(bad, "cheb.pbtxt", ir::ImportOptions{"", true});
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("cheb.pbtxt"), std::string::npos) << refused.status().message();
  EXPECT_NE(refused.status().message().find("in_channelz"), std::string::npos) << refused.status().message();
}

// taxel init: Theta_k Glorot-uniform as PyG's lins (bound sqrt(6 / (in + out))), the bias 0.
TEST(ChebConvInit, DrawsGlorotWeightsAndAZeroBias) {
  ir::Model model = StaticChebModel(4, 3, 5, 6);
  train::InitializeParameters(model, 11);
  const ir::DefinedOp& op = OpOf(model, 0);
  const double bound = std::sqrt(6.0 / (3 + 5));
  double largest = 0;
  ASSERT_EQ(op.tensors_of("lins").size(), 4u);
  for (const ir::Tensor& t : op.tensors_of("lins")) {
    ASSERT_EQ(t.shape, (std::vector<int64_t>{5, 3}));
    for (float v : t.values) {
      EXPECT_LE(std::fabs(v), bound);
      largest = std::max(largest, double{std::fabs(v)});
    }
  }
  EXPECT_GT(largest, 0.7 * bound);  // the draws fill the range
  for (float v : op.tensors_of("bias")[0].values) EXPECT_EQ(v, 0.f);
  EXPECT_NE(op.tensors_of("lins")[0].values, op.tensors_of("lins")[1].values);
}

// Training trains Theta_k themselves: the gradients of the loss in them match central
// differences, and the trained values are written back into the op (not into a TAGConv).
TEST(ChebConvTraining, SpikingGradientsAreThoseOfItsOwnWeights) {
  testing::ModelBuilder b(kTaxels, 2, 12, true, 21);
  b.Graph(TestGraph()).Cheb("cheb", 3, 4).Lif("spike1").Flatten("flat").Linear("fc", 6).Lif("spike2");
  b.SpikeRate("rate");
  ir::Model model = b.Build();
  model.ir_version = 3;
  train::NetworkOptions options;
  options.spike.kind = train::SpikeFunction::kSmooth;
  options.spike.smooth_width = 0.25f;
  auto net = testing::MustBuild(model, options);
  std::vector<std::string> names;
  for (train::Parameter* p : net->parameters()) names.push_back(p->name);
  EXPECT_EQ(names.front(), "cheb.lins");
  std::mt19937 rng(4);
  const std::vector<float> samples = testing::RandomBinary(3 * kTaxels * 2 * 12, rng, 0.4);
  const std::vector<int32_t> labels = {0, 3, 5};
  testing::LossAndGradients(*net, samples, labels);
  EXPECT_GT(testing::ExpectGradientsMatchCentralDifferences(*net, samples, labels, 16), 30u);

  // Written back: the model's Theta_k move by what the parameter holds.
  for (train::Parameter* p : net->parameters()) {
    if (p->name == "cheb.lins") p->value[1] += 0.25f;
  }
  ir::Model trained = model;
  ASSERT_TRUE(net->WriteBack(trained).ok());
  const ir::DefinedOp& before = OpOf(model, 0);
  const ir::DefinedOp& after = OpOf(trained, 0);
  // Parameter layout [term][in][out]: entry 1 is Theta_0[out 1][in 0].
  EXPECT_FLOAT_EQ(after.tensors_of("lins")[0].values[2], before.tensors_of("lins")[0].values[2] + 0.25f);
  EXPECT_EQ(after.tensors_of("lins")[1].values, before.tensors_of("lins")[1].values);
  EXPECT_EQ(after.tensors_of("bias")[0].values, before.tensors_of("bias")[0].values);
}

TEST(ChebConvTraining, StaticForwardMatchesTheCompiledPlan) {
  ir::Model model = StaticChebModel(4, 3, 2, 8);
  auto net = testing::Must(train::StaticNetwork::Build(model), "build");
  std::mt19937 rng(9);
  const std::vector<float> x = testing::RandomValues(4 * kTaxels * 3, rng, -1.f, 1.f);
  const train::Activation& out = net->Forward({x.data()}, 4, train::Mode::kEval);
  const executor::Executor exec = testing::MakeExecutor(model);
  const auto run = testing::Must(exec.RunStatic({{x.data(), {4, kTaxels, 3}}}));
  ASSERT_EQ(run.scores.size(), out.values.size());
  for (size_t i = 0; i < out.values.size(); ++i) EXPECT_NEAR(out.values[i], run.scores[i], 2e-6) << i;
}

}  // namespace
}  // namespace taxel
