// Training static models: the backward pass of every static layer against central differences
// of the loss, the training forward against the compiled executor, the losses and metrics by
// hand, thread-count and resume determinism, learning a separable task, and the refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/compiler/static_builder.h"
#include "tests/temp_dir.h"
#include "tests/test_models.h"
#include "train/network.h"
#include "train/static_network.h"
#include "train/init.h"
#include "train/static_trainer.h"

namespace taxel {
namespace {

using static_test::Edge;
using static_test::StaticBuilder;

constexpr uint32_t kTaxels = 8;
constexpr uint32_t kJoints = 3;

// Two patches of 4 taxels; hypergraph "P" has one hyperedge per patch plus one across them.
StaticBuilder Sensor(uint32_t channels, uint32_t seed) {
  StaticBuilder b(kTaxels, channels, kJoints, seed);
  b.Hypergraph("P", {Edge({0, 1, 2, 3}), Edge({4, 5, 6, 7}), Edge({2, 3, 4, 5}, 1.5f)});
  ir::EdgeList edges;
  for (uint32_t i = 0; i + 1 < kTaxels; ++i) {
    edges.source.push_back(i), edges.target.push_back(i + 1);
    edges.source.push_back(i + 1), edges.target.push_back(i);
  }
  b.Edges(edges);
  return b;
}

// conv(2 -> 6) relu pool2 conv(3 -> 4) relu flatten concat(joints) fc(35 -> 6) relu pool2 fc(3 -> 2) sigmoid
ir::Model GraphModel(bool gcn, ir::HypergraphNormalization norm, uint32_t seed) {
  StaticBuilder b = Sensor(2, seed);
  if (gcn) {
    b.Gcn("c1", "x", 2, 6).Add("r1", {"c1"}, ir::Relu{}).Add("p1", {"r1"}, ir::FeatureMaxPool{2});
    b.Gcn("c2", "p1", 3, 4);
  } else {
    b.HConv("c1", "x", "P", 2, 6, norm).Add("r1", {"c1"}, ir::Relu{}).Add("p1", {"r1"}, ir::FeatureMaxPool{2});
    b.HConv("c2", "p1", "P", 3, 4, norm);
  }
  b.Add("r2", {"c2"}, ir::Relu{}).Add("flat", {"r2"}, ir::Flatten{}).Add("cat", {"flat", "joints"}, ir::Concat{});
  b.Fc("f1", "cat", kTaxels * 4 + kJoints, 6).Add("r3", {"f1"}, ir::Relu{}).Add("p3", {"r3"}, ir::FeatureMaxPool{2});
  b.Fc("f2", "p3", 3, 2).Add("out", {"f2"}, ir::Sigmoid{}).Output("out");
  return b.Build();
}

// The feed-forward baseline: flatten, concat, two fully connected layers.
ir::Model FeedForwardModel(uint32_t seed) {
  StaticBuilder b = Sensor(2, seed);
  b.Add("flat", {"x"}, ir::Flatten{}).Add("cat", {"flat", "joints"}, ir::Concat{});
  b.Fc("f1", "cat", kTaxels * 2 + kJoints, 8).Add("r1", {"f1"}, ir::Relu{});
  b.Fc("f2", "r1", 8, 2).Add("out", {"f2"}, ir::Sigmoid{}).Output("out");
  return b.Build();
}

// A per-taxel concat ([8, 6] and [8, 2] into [8, 8]) joins each taxel's rows, as the plan's
// concat does: the training forward and the executor must agree on that layout.
ir::Model PerTaxelConcatModel(uint32_t seed) {
  StaticBuilder b = Sensor(2, seed);
  b.HConv("c1", "x", "P", 2, 6, ir::HypergraphNormalization::kSymmetric).Add("r1", {"c1"}, ir::Relu{});
  b.Add("cat", {"r1", "x"}, ir::Concat{}).Add("flat", {"cat"}, ir::Flatten{});
  b.Add("cat2", {"flat", "joints"}, ir::Concat{});
  b.Fc("f1", "cat2", kTaxels * 8 + kJoints, 2).Add("out", {"f1"}, ir::Sigmoid{}).Output("out");
  return b.Build();
}

// TAGConv in a static model (one frame per sample): tag(2 -> 5, K=2) relu tag(5 -> 3, K=1)
// flatten concat(joints) fc(27 -> 2) sigmoid.
ir::Model TagConvModel(uint32_t seed) {
  StaticBuilder b = Sensor(2, seed);
  b.Tag("t1", "x", 2, 2, 5).Add("r1", {"t1"}, ir::Relu{}).Tag("t2", "r1", 1, 5, 3);
  b.Add("flat", {"t2"}, ir::Flatten{}).Add("cat", {"flat", "joints"}, ir::Concat{});
  b.Fc("f1", "cat", kTaxels * 3 + kJoints, 2).Add("out", {"f1"}, ir::Sigmoid{}).Output("out");
  return b.Build();
}

// ChebConv in a static model: cheb(2 -> 5, K=3) relu cheb(5 -> 3, K=2) flatten concat(joints)
// fc(27 -> 2) sigmoid.
ir::Model ChebConvModel(uint32_t seed) {
  StaticBuilder b = Sensor(2, seed);
  std::mt19937 rng(seed);
  b.Add("c1", {"x"}, testing::RandomChebConv(3, 2, 5, rng)).Add("r1", {"c1"}, ir::Relu{});
  b.Add("c2", {"r1"}, testing::RandomChebConv(2, 5, 3, rng));
  b.Add("flat", {"c2"}, ir::Flatten{}).Add("cat", {"flat", "joints"}, ir::Concat{});
  b.Fc("f1", "cat", kTaxels * 3 + kJoints, 2).Add("out", {"f1"}, ir::Sigmoid{}).Output("out");
  return b.Build();
}

struct Frames {
  std::vector<float> x, joints, targets;
  size_t count = 0;
  train::LabeledFrames View() const { return {{x.data(), joints.data()}, targets.data(), count}; }
};

Frames RandomFrames(size_t count, uint32_t channels, uint32_t seed) {
  std::mt19937 rng(seed);
  Frames f;
  f.count = count;
  f.x = testing::RandomValues(count * kTaxels * channels, rng, -1.f, 1.f);
  f.joints = testing::RandomValues(count * kJoints, rng, -1.f, 1.f);
  for (size_t i = 0; i < count * 2; ++i) f.targets.push_back(static_cast<float>((i * 7 + i / 3) % 2));
  return f;
}

double Loss(train::StaticNetwork& net, const Frames& f, train::StaticLoss loss, float* grad) {
  const train::Activation& out = net.Forward({f.x.data(), f.joints.data()}, static_cast<uint32_t>(f.count),
                                             train::Mode::kTrain);
  if (loss == train::StaticLoss::kBinaryCrossEntropy) {
    return train::BinaryCrossEntropyWithLogits(net.logits()->values.data(), f.targets.data(), f.count, 2, grad) /
           static_cast<double>(f.count);
  }
  return train::MeanSquaredError(out.values.data(), f.targets.data(), f.count, 2, grad) / static_cast<double>(f.count);
}

struct GradientCase {
  const char* name;
  ir::Model model;
  train::StaticLoss loss;
};
void PrintTo(const GradientCase& c, std::ostream* os) { *os << c.name; }

class StaticFiniteDifferences : public ::testing::TestWithParam<GradientCase> {};

TEST_P(StaticFiniteDifferences, AnalyticGradientsMatchCentralDifferences) {
  const GradientCase& c = GetParam();
  train::StaticNetworkOptions options;
  options.input_gradients = true;
  auto net = testing::Must(train::StaticNetwork::Build(c.model, options), "build");
  Frames frames = RandomFrames(3, 2, 4);
  std::vector<float> grad(3 * 2);
  Loss(*net, frames, c.loss, grad.data());
  net->Backward(grad.data(), c.loss == train::StaticLoss::kBinaryCrossEntropy);

  const double step = 3e-3;
  const double center = Loss(*net, frames, c.loss, nullptr);
  size_t checked = 0, kinks = 0;
  auto check = [&](const std::string& what, std::vector<float>& values, const std::vector<float>& analytic) {
    double largest = 0;
    for (float g : analytic) largest = std::max(largest, double{std::fabs(g)});
    EXPECT_GT(largest, 0.0) << what << " has no gradient at all";
    const size_t stride = std::max<size_t>(1, values.size() / 12);
    for (size_t i = 0; i < values.size(); i += stride) {
      const float saved = values[i];
      values[i] = static_cast<float>(saved + step);
      const double up = Loss(*net, frames, c.loss, nullptr);
      values[i] = static_cast<float>(saved - step);
      const double down = Loss(*net, frames, c.loss, nullptr);
      values[i] = saved;
      const double tolerance = 3e-3 * largest + 3e-5;
      // A ReLU or max-pool switch inside the step makes the one-sided slopes disagree: the loss
      // is not differentiable there, so the entry says nothing about the backward pass.
      if (std::fabs((up - center) - (center - down)) / step > tolerance) {
        ++kinks;
        continue;
      }
      EXPECT_NEAR(analytic[i], (up - down) / (2 * step), tolerance)
          << what << "[" << i << "] (largest |grad| " << largest << ")";
      ++checked;
    }
  };
  for (train::Parameter* p : net->parameters()) check(p->name, p->value, p->grad);
  const std::vector<float> grad_x = net->input_gradient(0), grad_joints = net->input_gradient(1);
  check("d loss / d x", frames.x, grad_x);
  check("d loss / d joints", frames.joints, grad_joints);
  EXPECT_GE(checked, 50u);
  EXPECT_LE(kinks, checked / 10) << "too many entries at a kink to trust the check";
}

INSTANTIATE_TEST_SUITE_P(
    SmallModels, StaticFiniteDifferences,
    ::testing::Values(
        GradientCase{"hgcn_symmetric_bce", GraphModel(false, ir::HypergraphNormalization::kSymmetric, 3),
                     train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"hgcn_pyg_bce", GraphModel(false, ir::HypergraphNormalization::kPyg, 5),
                     train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"hgcn_symmetric_mse", GraphModel(false, ir::HypergraphNormalization::kSymmetric, 7),
                     train::StaticLoss::kMeanSquaredError},
        GradientCase{"gcn_bce", GraphModel(true, ir::HypergraphNormalization::kSymmetric, 9),
                     train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"fnn_bce", FeedForwardModel(11), train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"per_taxel_concat_bce", PerTaxelConcatModel(13), train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"tag_conv_bce", TagConvModel(15), train::StaticLoss::kBinaryCrossEntropy},
        GradientCase{"cheb_conv_bce", ChebConvModel(17), train::StaticLoss::kBinaryCrossEntropy}),
    [](const auto& info) { return std::string(info.param.name); });

// The training forward of `model` against its compiled plan on the same random frames.
void ExpectForwardMatchesExecutor(const ir::Model& model, uint32_t count) {
  auto net = testing::Must(train::StaticNetwork::Build(model), "build");
  const Frames frames = RandomFrames(count, 2, 8);
  const train::Activation& out = net->Forward({frames.x.data(), frames.joints.data()}, count, train::Mode::kEval);
  const executor::Executor exec = testing::MakeExecutor(model);
  auto run = exec.RunStatic({{frames.x.data(), {count, kTaxels, 2}}, {frames.joints.data(), {count, kJoints}}});
  ASSERT_TRUE(run.ok()) << run.status().message();
  ASSERT_EQ(run->scores.size(), out.values.size());
  for (size_t i = 0; i < out.values.size(); ++i) EXPECT_NEAR(out.values[i], run->scores[i], 2e-6) << i;
}

// The training forward computes what the compiled plan computes (fused epilogues, chosen
// propagation forms): the same model, the same frames.
TEST(StaticTrainingForward, MatchesTheCompiledExecutor) {
  for (bool gcn : {false, true}) {
    ExpectForwardMatchesExecutor(GraphModel(gcn, ir::HypergraphNormalization::kSymmetric, 21), 5);
  }
}

TEST(StaticTrainingForward, PerTaxelConcatMatchesTheCompiledExecutor) {
  ExpectForwardMatchesExecutor(PerTaxelConcatModel(23), 3);
}

TEST(StaticTrainingForward, ChebConvMatchesTheCompiledExecutor) { ExpectForwardMatchesExecutor(ChebConvModel(29), 4); }

TEST(StaticTrainingForward, TagConvMatchesTheCompiledExecutor) {
  ExpectForwardMatchesExecutor(TagConvModel(25), 4);
  // Each evaluation order the compiler may choose for a frame.
  for (ir::ConvOrder order : {ir::ConvOrder::kHopsOnInputs, ir::ConvOrder::kHopsOnOutputs}) {
    const ir::Model model = TagConvModel(27);
    auto net = testing::Must(train::StaticNetwork::Build(model), "build");
    const Frames frames = RandomFrames(3, 2, 9);
    const train::Activation& out = net->Forward({frames.x.data(), frames.joints.data()}, 3, train::Mode::kEval);
    compiler::CompileOptions options;
    options.force_conv_order = order;
    const executor::Executor exec = testing::MakeExecutor(model, options);
    auto run = exec.RunStatic({{frames.x.data(), {3, kTaxels, 2}}, {frames.joints.data(), {3, kJoints}}});
    ASSERT_TRUE(run.ok()) << run.status().message();
    for (size_t i = 0; i < out.values.size(); ++i) EXPECT_NEAR(out.values[i], run->scores[i], 2e-6) << ir::ConvOrderName(order);
  }
}

TEST(StaticLosses, BinaryCrossEntropyAndMseByHand) {
  // BCE(z, t) = log(1 + e^z) - t z; mean over the 2 outputs per frame.
  const float logits[] = {0.f, 2.f, -3.f, 50.f};
  const float targets[] = {1.f, 0.f, 0.f, 1.f};
  float grad[4];
  const double loss = train::BinaryCrossEntropyWithLogits(logits, targets, 2, 2, grad);
  const double want = (std::log(2.0) + (std::log1p(std::exp(2.0))) + std::log1p(std::exp(-3.0)) +
                       std::log1p(std::exp(-50.0))) / 2;
  EXPECT_NEAR(loss, want, 1e-12);
  EXPECT_NEAR(grad[0], (0.5 - 1) / 4, 1e-7);
  EXPECT_NEAR(grad[1], (1 / (1 + std::exp(-2.0))) / 4, 1e-7);
  EXPECT_NEAR(grad[3], 0.0, 1e-7);  // exact where the probability rounds to 1
  const float p[] = {0.25f, 1.f};
  const float t[] = {1.f, 1.f};
  float g[2];
  EXPECT_NEAR(train::MeanSquaredError(p, t, 1, 2, g), 0.5625 / 2, 1e-12);
  EXPECT_NEAR(g[0], 2 * -0.75 / 2, 1e-7);
}

TEST(StaticMetrics, ExactMatchDetectionRateAndPerPropertyAccuracy) {
  train::MultiLabelTally tally(3);
  // frame 0: all right; frame 1: misses property 0 (present), property 2 right;
  // frame 2: false alarm on property 1.
  const float probabilities[] = {0.9f, 0.1f, 0.7f, 0.2f, 0.3f, 0.6f, 0.1f, 0.8f, 0.4f};
  const float targets[] = {1, 0, 1, 1, 0, 1, 0, 0, 0};
  tally.Add(probabilities, targets, 3, 1.5);
  const train::MultiLabelMetrics m = tally.Result();
  EXPECT_DOUBLE_EQ(m.exact_match, 1.0 / 3);
  EXPECT_DOUBLE_EQ(m.detection_rate, 3.0 / 4);  // 4 present, 3 detected
  ASSERT_EQ(m.property_accuracy.size(), 3u);
  EXPECT_DOUBLE_EQ(m.property_accuracy[0], 2.0 / 3);
  EXPECT_DOUBLE_EQ(m.property_accuracy[1], 2.0 / 3);
  EXPECT_DOUBLE_EQ(m.property_accuracy[2], 1.0);
  EXPECT_DOUBLE_EQ(m.mean_accuracy, (2.0 / 3 + 2.0 / 3 + 1.0) / 3);
  EXPECT_DOUBLE_EQ(m.loss, 0.5);
}

train::StaticTrainOptions SmallOptions(unsigned threads) {
  train::StaticTrainOptions o;
  o.epochs = 3;
  o.batch_size = 4;
  o.learning_rate = 1e-2;
  o.seed = 3;
  o.threads = threads;
  return o;
}

std::vector<float> AllParameters(train::StaticTrainer& t) {
  std::vector<float> all;
  for (train::Parameter* p : t.network().parameters()) all.insert(all.end(), p->value.begin(), p->value.end());
  return all;
}

TEST(StaticTrainerDeterminism, OneAndTwoThreadsGiveTheSameBits) {
  const ir::Model model = GraphModel(false, ir::HypergraphNormalization::kSymmetric, 31);
  const Frames train_frames = RandomFrames(18, 2, 1), test_frames = RandomFrames(6, 2, 2);
  auto one = testing::Must(train::StaticTrainer::Create(model, SmallOptions(1)), "create");
  auto two = testing::Must(train::StaticTrainer::Create(model, SmallOptions(2)), "create");
  for (int e = 0; e < 2; ++e) {
    const auto a = one->RunEpoch(train_frames.View(), test_frames.View());
    const auto b = two->RunEpoch(train_frames.View(), test_frames.View());
    EXPECT_EQ(a.train.loss, b.train.loss);
    EXPECT_EQ(a.test.loss, b.test.loss);
  }
  EXPECT_EQ(AllParameters(*one), AllParameters(*two));
}

TEST(StaticTrainerDeterminism, ResumingFromTheStateGivesTheSameBits) {
  const ir::Model model = GraphModel(true, ir::HypergraphNormalization::kSymmetric, 41);
  const Frames train_frames = RandomFrames(18, 2, 1), test_frames = RandomFrames(6, 2, 2);
  auto straight = testing::Must(train::StaticTrainer::Create(model, SmallOptions(1)), "create");
  for (int e = 0; e < 3; ++e) straight->RunEpoch(train_frames.View(), test_frames.View());

  testing::TempDir dir;
  const std::string state = (dir.path() / "state.safetensors").string();
  {
    auto first = testing::Must(train::StaticTrainer::Create(model, SmallOptions(1)), "create");
    first->RunEpoch(train_frames.View(), test_frames.View());
    ASSERT_TRUE(first->SaveState(state).ok());
  }
  auto resumed = testing::Must(train::StaticTrainer::Create(model, SmallOptions(1)), "create");
  const Status loaded = resumed->LoadState(state);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  EXPECT_EQ(resumed->epochs_done(), 1u);
  for (int e = 0; e < 2; ++e) resumed->RunEpoch(train_frames.View(), test_frames.View());
  EXPECT_EQ(AllParameters(*resumed), AllParameters(*straight));
  ASSERT_EQ(resumed->history().size(), 3u);
  EXPECT_EQ(resumed->history()[2].test.loss, straight->history()[2].test.loss);
  EXPECT_FLOAT_EQ(static_cast<float>(resumed->history()[0].test.exact_match),
                  static_cast<float>(straight->history()[0].test.exact_match));
}

// Property 0: is the first patch pressed harder than the second (a sum over taxels, which the
// graph convs must gather); property 1: is joint 0 positive. An HGCN with joints learns both.
TEST(StaticTrainer, LearnsASeparableMultiLabelTask) {
  // Weights drawn as `taxel init` draws them (the builder's are for numerical checks).
  ir::Model model = GraphModel(false, ir::HypergraphNormalization::kSymmetric, 51);
  train::InitializeParameters(model, 2);
  auto make = [](size_t count, uint32_t seed) {
    Frames f = RandomFrames(count, 2, seed);
    for (size_t s = 0; s < count; ++s) {
      double first = 0, second = 0;
      for (uint32_t t = 0; t < kTaxels; ++t) (t < 4 ? first : second) += f.x[(s * kTaxels + t) * 2];
      f.targets[s * 2] = first > second ? 1.f : 0.f;
      f.targets[s * 2 + 1] = f.joints[s * kJoints] > 0 ? 1.f : 0.f;
    }
    return f;
  };
  const Frames train_frames = make(400, 1), test_frames = make(200, 2);
  train::StaticTrainOptions options = SmallOptions(1);
  options.batch_size = 16;
  auto trainer = testing::Must(train::StaticTrainer::Create(model, options), "create");
  const double before = trainer->Evaluate(test_frames.View()).mean_accuracy;
  train::StaticEpochMetrics last;
  for (int e = 0; e < 30; ++e) last = trainer->RunEpoch(train_frames.View(), test_frames.View());
  EXPECT_GT(last.test.mean_accuracy, 0.9) << "from " << before << "; per property "
                                          << last.test.property_accuracy[0] << ", " << last.test.property_accuracy[1];
  EXPECT_LT(last.train.loss, trainer->history().front().train.loss);
}

TEST(StaticTrainerRefuses, BadTargetsInputCountsLossesAndModels) {
  const ir::Model model = FeedForwardModel(61);
  auto trainer = testing::Must(train::StaticTrainer::Create(model, SmallOptions(1)), "create");
  Frames frames = RandomFrames(4, 2, 1);
  frames.targets[5] = 0.5f;
  Status s = train::CheckLabeledFrames(frames.View(), trainer->network(), "training data");
  EXPECT_NE(s.message().find("frame 2 has target 0.5"), std::string::npos) << s.message();
  frames.targets[5] = NAN;
  EXPECT_FALSE(train::CheckLabeledFrames(frames.View(), trainer->network(), "training data").ok());
  frames.targets[5] = 1.f;
  // A NaN feature would make every weight NaN; it is refused as `taxel run` refuses it.
  train::LabeledFrames nan_input = frames.View();
  const uint32_t width = trainer->network().input_width(1);
  std::vector<float> poisoned(nan_input.inputs[1], nan_input.inputs[1] + size_t{4} * width);
  poisoned[width] = NAN;  // the first value of frame 1
  nan_input.inputs[1] = poisoned.data();
  s = train::CheckLabeledFrames(nan_input, trainer->network(), "training data");
  EXPECT_EQ(s.message(), "training data: input 1 of frame 1 has the value nan, expected a finite number");
  train::LabeledFrames one_input = frames.View();
  one_input.inputs.pop_back();
  s = train::CheckLabeledFrames(one_input, trainer->network(), "training data");
  EXPECT_NE(s.message().find("1 input arrays, the model has 2 inputs"), std::string::npos) << s.message();
  train::LabeledFrames empty = frames.View();
  empty.count = 0;
  EXPECT_NE(train::CheckLabeledFrames(empty, trainer->network(), "test data").message().find("no frames"),
            std::string::npos);

  // BCE needs a sigmoid output.
  ir::Model no_sigmoid = model;
  no_sigmoid.layers.pop_back();
  no_sigmoid.output = "f2";
  auto refused = train::StaticTrainer::Create(no_sigmoid, SmallOptions(1));
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("sigmoid"), std::string::npos) << refused.status().message();
  train::StaticTrainOptions mse = SmallOptions(1);
  mse.loss = train::StaticLoss::kMeanSquaredError;
  EXPECT_TRUE(train::StaticTrainer::Create(no_sigmoid, mse).ok());

  // A compiled model (epilogue fused) and a spiking model.
  ir::Model fused = model;
  std::get<ir::Linear>(fused.layers[2].kind).epilogue.fused_layers = {"r1"};
  auto fused_refused = train::StaticNetwork::Build(fused);
  ASSERT_FALSE(fused_refused.ok());
  EXPECT_NE(fused_refused.status().message().find("compiled"), std::string::npos);
  ir::Model spiking = model;
  spiking.execution = ir::Execution::kSpiking;
  EXPECT_FALSE(train::StaticNetwork::Build(spiking).ok());
}

}  // namespace
}  // namespace taxel
