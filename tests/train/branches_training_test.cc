// Training spiking models with branches: the backward pass against finite differences where a
// value is read by two branches (its gradient is the sum of theirs) and where branches join; the
// fast paths and threads give the same bits as the plain single-threaded computation; the
// trained network runs in the executor as it runs in training.
#include <cmath>
#include <cstring>

#include "tests/train/train_test_util.h"

namespace taxel {
namespace {

// TAGConv -> LIF, read by two fully connected branches (so the conv's spikes get two
// gradients), joined, then fc -> LIF -> rate.
ir::Model SharedTrunk() {
  testing::ModelBuilder b(6, 2, 10, true, 25);
  b.Conv("conv", 2, 3).Lif("conv_spike").Flatten("flat");
  b.From("flat", 3, 18).Linear("left_fc", 5).Lif("left_spike");
  b.From("flat", 3, 18).Linear("right_fc", 4).Lif("right_spike");
  b.Concat("join", {"left_spike", "right_spike"}, 0, 9).Linear("fc_out", 3).Lif("out_spike").SpikeRate("rate");
  return b.Build();
}

ir::Model TwoBranch(bool pool) {
  testing::TwoBranchNetwork net;
  net.pool = pool;
  return net.Build();
}

struct BranchCase {
  const char* name;
  ir::Model (*build)();
};
void PrintTo(const BranchCase& c, std::ostream* os) { *os << c.name; }

class BranchGradients : public ::testing::TestWithParam<BranchCase> {};

TEST_P(BranchGradients, AnalyticGradientsMatchCentralDifferences) {
  const ir::Model model = GetParam().build();
  train::NetworkOptions options;
  options.spike.kind = train::SpikeFunction::kSmooth;
  options.spike.smooth_width = 0.25f;
  auto net = testing::MustBuild(model, options);
  const testing::RandomBatch batch = testing::MakeRandomBatch(model, true, 3, net->outputs(), 5);
  testing::LossAndGradients(*net, batch.samples, batch.labels);
  EXPECT_GT(testing::ExpectGradientsMatchCentralDifferences(*net, batch.samples, batch.labels, 10), 40u);
}

INSTANTIATE_TEST_SUITE_P(Models, BranchGradients,
                         ::testing::Values(BranchCase{"shared_trunk", SharedTrunk},
                                           BranchCase{"two_branch", [] { return TwoBranch(false); }},
                                           BranchCase{"two_branch_pooled", [] { return TwoBranch(true); }}),
                         [](const auto& info) { return std::string(info.param.name); });

uint32_t Bits(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return bits;
}

std::vector<std::vector<float>> Gradients(const ir::Model& model, const train::NetworkOptions& options,
                                          const testing::RandomBatch& batch) {
  auto net = testing::MustBuild(model, options);
  testing::LossAndGradients(*net, batch.samples, batch.labels);
  testing::LossAndGradients(*net, batch.samples, batch.labels);  // state kept between calls too
  std::vector<std::vector<float>> grads;
  for (train::Parameter* p : net->parameters()) grads.push_back(p->grad);
  return grads;
}

TEST(BranchTraining, FastPathsAndThreadsGiveThePlainBits) {
  for (const ir::Model& model : {SharedTrunk(), TwoBranch(false), TwoBranch(true)}) {
    const testing::RandomBatch batch = testing::MakeRandomBatch(model, true, 4, 4, 9);
    train::NetworkOptions fast;
    const auto reference = Gradients(model, train::WithoutFastPaths(fast), batch);
    train::NetworkOptions threaded = fast;
    threaded.threads = 2;
    size_t nonzero = 0;
    for (const auto& grads : {Gradients(model, fast, batch), Gradients(model, threaded, batch)}) {
      ASSERT_EQ(grads.size(), reference.size());
      for (size_t k = 0; k < grads.size(); ++k) {
        ASSERT_EQ(grads[k].size(), reference[k].size());
        for (size_t i = 0; i < grads[k].size(); ++i) {
          ASSERT_EQ(Bits(grads[k][i]), Bits(reference[k][i])) << model.layers.size() << " layers, parameter " << k;
          nonzero += grads[k][i] != 0.f;
        }
      }
    }
    EXPECT_GT(nonzero, 0u);
  }
}

// The compiled plan's rates on `batch` against the training forward's.
void ExpectExecutorRates(const ir::Model& model, const testing::RandomBatch& batch, const train::Activation& rates) {
  const executor::Executor exec = testing::MakeExecutor(model);
  const ir::Input& in = model.inputs[0];
  const executor::BatchResult result = testing::Must(exec.RunBatch(
      batch.samples.data(), {static_cast<int64_t>(batch.labels.size()), static_cast<int64_t>(in.taxels),
                             static_cast<int64_t>(in.channels), static_cast<int64_t>(in.time_bins)}));
  ASSERT_EQ(result.scores.size(), rates.values.size());
  size_t differ = 0;
  double total = 0;
  for (size_t i = 0; i < rates.values.size(); ++i) {
    // The trainer may contract multiply-adds: a membrane at the threshold may land either side.
    differ += std::fabs(result.scores[i] - rates.values[i]) > 1e-6f;
    total += rates.values[i];
  }
  EXPECT_LE(differ, 1u) << model.layers.size() << " layers";
  EXPECT_GT(total, 0.0) << model.layers.size() << " layers: nothing spiked, the comparison says nothing";
}

// The training forward (eval mode) and the compiled plan give the same rates: the trainer
// trains the network the executor runs.
TEST(BranchTraining, TheExecutorRunsWhatTheTrainerComputes) {
  for (const ir::Model& model : {SharedTrunk(), TwoBranch(false), TwoBranch(true)}) {
    const testing::RandomBatch batch = testing::MakeRandomBatch(model, true, 6, 4, 13);
    auto net = testing::MustBuild(model);
    const train::Activation& rates = net->Forward(batch.samples.data(), 6, train::Mode::kEval);
    ExpectExecutorRates(model, batch, rates);
  }
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// Hypergraph and GCN convolutions in a spiking model: a GCN branch and a hypergraph branch over
// two patches, each LIF -> flatten -> fc -> LIF, joined, fc -> LIF -> rate.
ir::Model GraphConvBranches() {
  testing::ModelBuilder b(6, 2, 10, true, 41);
  ir::Model model = b.Build();
  std::mt19937 rng(43);
  model.sensor.hypergraphs.push_back(ir::Hypergraph{"patches", "", false,
                                                    {ir::Hyperedge{"a", "", {0, 1, 2}, {}, 1.f},
                                                     ir::Hyperedge{"b", "", {3, 4, 5}, {}, 1.f},
                                                     ir::Hyperedge{"across", "", {2, 3}, {}, 2.f}}});
  ir::GcnConv gcn;
  gcn.in_channels = 2, gcn.out_channels = 3, gcn.self_loops = true;
  gcn.weight = testing::RandomTensor({3, 2}, rng, 1.5f);
  gcn.bias = testing::RandomTensor({3}, rng, 0.5f);
  ir::HypergraphConv hconv;
  hconv.hypergraph = "patches", hconv.in_channels = 2, hconv.out_channels = 4;
  hconv.normalization = ir::HypergraphNormalization::kSymmetric;
  hconv.weight = testing::RandomTensor({4, 2}, rng, 1.5f);
  hconv.bias = testing::RandomTensor({4}, rng, 0.5f);
  const auto linear = [&](uint32_t in, uint32_t out) {
    const float scale = 2.f / std::sqrt(static_cast<float>(in));
    return ir::Linear{in, out, testing::RandomTensor({out, in}, rng, scale), testing::RandomTensor({out}, rng, 0.5f), {}};
  };
  model.layers = {
      {"gcn", {"events"}, gcn},
      {"gcn_spike", {"gcn"}, ir::Lif{0.2f, 0.5f, ir::LifReset::kToZero}},
      {"gcn_flat", {"gcn_spike"}, ir::Flatten{}},
      {"gcn_fc", {"gcn_flat"}, linear(18, 6)},
      {"gcn_fc_spike", {"gcn_fc"}, ir::Lif{0.2f, 0.5f, ir::LifReset::kToZero}},
      {"hconv", {"events"}, hconv},
      {"hconv_spike", {"hconv"}, ir::Lif{0.2f, 0.5f, ir::LifReset::kToZero}},
      {"hconv_flat", {"hconv_spike"}, ir::Flatten{}},
      {"hconv_fc", {"hconv_flat"}, linear(24, 5)},
      {"hconv_fc_spike", {"hconv_fc"}, ir::Lif{0.2f, 0.5f, ir::LifReset::kToZero}},
      {"join", {"gcn_fc_spike", "hconv_fc_spike"}, ir::Concat{}},
      {"fc_out", {"join"}, linear(11, 3)},
      {"out_spike", {"fc_out"}, ir::Lif{0.2f, 0.5f, ir::LifReset::kToZero}},
      {"rate", {"out_spike"}, ir::SpikeRate{}},
  };
  model.output = "rate";
  return model;
}

TEST(SpikingGraphConvs, AnalyticGradientsMatchCentralDifferences) {
  const ir::Model model = GraphConvBranches();
  train::NetworkOptions options;
  options.spike.kind = train::SpikeFunction::kSmooth;
  options.spike.smooth_width = 0.25f;
  auto net = testing::MustBuild(model, options);
  const testing::RandomBatch batch = testing::MakeRandomBatch(model, true, 3, 3, 7);
  testing::LossAndGradients(*net, batch.samples, batch.labels);
  EXPECT_GT(testing::ExpectGradientsMatchCentralDifferences(*net, batch.samples, batch.labels, 10), 40u);
}

TEST(SpikingGraphConvs, TheExecutorRunsWhatTheTrainerComputes) {
  const ir::Model model = GraphConvBranches();
  const testing::RandomBatch batch = testing::MakeRandomBatch(model, true, 6, 3, 17);
  auto net = testing::MustBuild(model);
  const train::Activation& rates = net->Forward(batch.samples.data(), 6, train::Mode::kEval);
  ExpectExecutorRates(model, batch, rates);
}

}  // namespace
}  // namespace taxel
