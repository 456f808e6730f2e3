// Spiking models with branches: a value read by several layers and values joined by concat.
// The expectation is independent of the join: each branch compiled alone as a chain model, its
// rates side by side. Then the rules that keep branches runnable, in validation and in the plan
// checker.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "ir/model_import.h"
#include "tests/temp_dir.h"

#include "ir/model_export.h"
#include "plan/plan_io.h"
#include "tests/test_models.h"

namespace taxel {
namespace {

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// `model` with only the named layers (in order), read from `inputs`, ending in a spike-rate
// readout of the last one: one branch of a branched model, as a chain.
ir::Model Branch(const ir::Model& model, const std::vector<std::string>& names, bool flatten = false) {
  ir::Model chain = model;
  chain.layers.clear();
  for (const std::string& name : names) {
    for (const ir::Layer& layer : model.layers) {
      if (layer.name == name) chain.layers.push_back(layer);
    }
  }
  if (flatten) chain.layers.push_back(ir::Layer{"branch_flat", {names.back()}, ir::Flatten{}});
  chain.layers.push_back(ir::Layer{"branch_rate", {flatten ? "branch_flat" : names.back()}, ir::SpikeRate{}});
  chain.output = "branch_rate";
  chain.num_classes = 0;
  return chain;
}

// Scores of every sample by streaming, bin by bin.
std::vector<std::vector<float>> StreamScores(const executor::Executor& exec, const std::vector<float>& input,
                                             size_t samples) {
  const plan::InputSpec& in = exec.plan().inputs[0];
  std::vector<std::vector<float>> scores;
  executor::Stream stream = exec.NewStream();
  std::vector<float> bins(size_t{in.width()} * in.time_bins);
  for (size_t b = 0; b < samples; ++b) {
    executor::ToTimeMajor(input.data() + b * bins.size(), in.width(), in.time_bins, bins.data());
    stream.Reset();
    for (uint32_t t = 0; t < in.time_bins; ++t) stream.PushUnchecked(bins.data() + size_t{t} * in.width());
    scores.push_back(stream.scores());
  }
  return scores;
}

// A: TAGConv -> LIF -> flatten; B: flatten -> linear -> LIF; joined, then a spike-rate readout.
// `pools`: "shared" (one pool both read), "each" (each branch its own 3/2 pool, the conv's fused
// into it by the compiler) or "none".
ir::Model JoinedRates(const std::string& pools) {
  testing::ModelBuilder b(6, 2, 15, true, 3);
  std::string a_in = "events", b_in = "events";
  if (pools == "shared") {
    b.Pool("compress", 3, 2);
    a_in = b_in = "compress";
  }
  if (pools == "each") {
    b.Pool("a_pool", 3, 2).From("events", 2).Pool("b_pool", 3, 2);
    a_in = "a_pool", b_in = "b_pool";
  }
  b.From(a_in, 2).Conv("a_conv", 2, 3).Lif("a_spike").Flatten("a_flat");
  b.From(b_in, 2).Flatten("b_flat").Linear("b_fc", 5).Lif("b_spike");
  b.Concat("join", {"a_flat", "b_spike"}, 0, 23).SpikeRate("rate");
  ir::Model model = b.Build();
  model.num_classes = 0;
  return model;
}

std::vector<std::string> BranchA(const std::string& pools) {
  std::vector<std::string> names = {"a_conv", "a_spike", "a_flat"};
  if (pools == "shared") names.insert(names.begin(), "compress");
  if (pools == "each") names.insert(names.begin(), "a_pool");
  return names;
}
std::vector<std::string> BranchB(const std::string& pools) {
  std::vector<std::string> names = {"b_flat", "b_fc", "b_spike"};
  if (pools == "shared") names.insert(names.begin(), "compress");
  if (pools == "each") names.insert(names.begin(), "b_pool");
  return names;
}

class JoinedBranches : public ::testing::TestWithParam<std::string> {};

TEST_P(JoinedBranches, RatesAreEachBranchRunAloneSideBySide) {
  const std::string pools = GetParam();
  const ir::Model joined = JoinedRates(pools);
  const ir::Model a = Branch(joined, BranchA(pools)), b = Branch(joined, BranchB(pools));
  const executor::Executor exec = testing::MakeExecutor(joined);
  const executor::Executor exec_a = testing::MakeExecutor(a), exec_b = testing::MakeExecutor(b);
  if (pools == "each") {
    // The conv branch's pool is fused into the conv, the other stays a step: one clock still.
    bool fused = false;
    for (const plan::Step& step : exec.plan().steps) {
      const auto* conv = std::get_if<plan::GraphConvOp>(&step.op);
      fused = fused || (conv && conv->pool_window == 3 && conv->pool_stride == 2);
    }
    EXPECT_TRUE(fused) << "expected the conv branch's pool fused into its conv";
  }
  std::mt19937 rng(17);
  const size_t samples = 5;
  const std::vector<float> input = testing::RandomBinary(samples * 6 * 2 * 15, rng, 0.35);
  const auto joined_scores = StreamScores(exec, input, samples);
  const auto a_scores = StreamScores(exec_a, input, samples), b_scores = StreamScores(exec_b, input, samples);
  double spikes = 0;
  for (size_t s = 0; s < samples; ++s) {
    std::vector<float> expected = a_scores[s];
    expected.insert(expected.end(), b_scores[s].begin(), b_scores[s].end());
    ASSERT_EQ(joined_scores[s].size(), 23u);
    EXPECT_EQ(joined_scores[s], expected) << "sample " << s;
    for (float r : expected) spikes += r;
  }
  EXPECT_GT(spikes, 0.0) << "no branch spiked: the comparison says nothing";

  // The batch path and its threads give the stream's scores.
  const std::vector<int64_t> shape = {static_cast<int64_t>(samples), 6, 2, 15};
  for (int threads : {1, 2}) {
    executor::BatchOptions options;
    options.threads = threads;
    const executor::BatchResult result = testing::Must(exec.RunBatch(input.data(), shape, options));
    for (size_t s = 0; s < samples; ++s) {
      const std::vector<float> row(result.scores.begin() + static_cast<long>(s * 23),
                                   result.scores.begin() + static_cast<long>((s + 1) * 23));
      EXPECT_EQ(row, joined_scores[s]) << "sample " << s << ", " << threads << " threads";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Pools, JoinedBranches, ::testing::Values("none", "shared", "each"));

// A join of per-taxel values interleaves them taxel by taxel (the layout the next layer reads):
// [taxels, 3] and [taxels, 2] spikes make [taxels, 5], taxel t's row its 3 then its 2.
TEST(JoinedBranches, PerTaxelJoinInterleavesRowsOfEachTaxel) {
  testing::ModelBuilder builder(5, 2, 9, true, 8);
  builder.Conv("a_conv", 1, 3).Lif("a_spike").From("events", 2).Conv("b_conv", 2, 2).Lif("b_spike");
  builder.Concat("join", {"a_spike", "b_spike"}, 5).Flatten("flat").SpikeRate("rate");
  ir::Model joined = builder.Build();
  joined.num_classes = 0;
  const executor::Executor exec = testing::MakeExecutor(joined);
  const executor::Executor a = testing::MakeExecutor(Branch(joined, {"a_conv", "a_spike"}, true));
  const executor::Executor b = testing::MakeExecutor(Branch(joined, {"b_conv", "b_spike"}, true));
  std::mt19937 rng(4);
  const std::vector<float> input = testing::RandomBinary(3 * 5 * 2 * 9, rng, 0.4);
  const auto joined_scores = StreamScores(exec, input, 3);
  const auto a_scores = StreamScores(a, input, 3), b_scores = StreamScores(b, input, 3);
  for (size_t s = 0; s < 3; ++s) {
    std::vector<float> expected;
    for (uint32_t t = 0; t < 5; ++t) {
      expected.insert(expected.end(), a_scores[s].begin() + t * 3, a_scores[s].begin() + t * 3 + 3);
      expected.insert(expected.end(), b_scores[s].begin() + t * 2, b_scores[s].begin() + t * 2 + 2);
    }
    EXPECT_EQ(joined_scores[s], expected) << "sample " << s;
  }
}

// ---------------------------------------------------------------------------------------------
// What branches may not do.

std::string ValidationError(const ir::Model& model) {
  auto analysis = ir::ValidateModel(model);
  return analysis.ok() ? std::string("(valid)") : analysis.status().message();
}

TEST(BranchRules, JoinedBranchesMustArriveInTheSameTimeBins) {
  // Different windows: different numbers of time steps.
  testing::ModelBuilder steps(4, 2, 12, true);
  steps.Pool("slow", 4, 4).Flatten("slow_flat").From("events", 2).Pool("fast", 2, 2).Flatten("fast_flat");
  steps.Concat("join", {"slow_flat", "fast_flat"}, 0, 16).Lif("spike").SpikeRate("rate");
  ir::Model model = steps.Build();
  model.num_classes = 0;
  EXPECT_TRUE(Contains(ValidationError(model),
                       "layer 'join' (concat), field 'inputs[1]': expected values arriving in the time bins of "
                       "inputs[0] 'slow_flat' (temporal max-pool 4/4 (window/stride) before it), found 'fast_flat', "
                       "with temporal max-pool 2/2 (window/stride) before it"))
      << ValidationError(model);

  // The same number of steps (T = 8: 5/1 and 2/2 both give 4) but not the same bins.
  testing::ModelBuilder bins(4, 2, 8, true);
  bins.Pool("wide", 5, 1).From("events", 2).Pool("halves", 2, 2);
  bins.Concat("join", {"wide", "halves"}, 4).Flatten("flat").Linear("fc", 2).Lif("spike").SpikeRate("rate");
  EXPECT_TRUE(Contains(ValidationError(bins.Build()), "field 'inputs[1]': expected values arriving in the time bins"))
      << ValidationError(bins.Build());

  // Unpooled against pooled.
  testing::ModelBuilder mixed(4, 2, 8, true);
  mixed.Pool("pooled", 2, 2).From("events", 2).Concat("join", {"events", "pooled"}, 4);
  mixed.Flatten("flat").Linear("fc", 2).Lif("spike").SpikeRate("rate");
  EXPECT_TRUE(Contains(ValidationError(mixed.Build()),
                       "expected values arriving in the time bins of inputs[0] 'events' (every time bin (no temporal "
                       "pooling before it)), found 'pooled', with temporal max-pool 2/2"))
      << ValidationError(mixed.Build());
}

TEST(BranchRules, ASpikingValueIsNotJoinedWithARate) {
  testing::ModelBuilder b(4, 2, 8, true);
  b.Flatten("flat").Linear("fc", 3).Lif("spike").SpikeRate("rate_a");
  b.Concat("join", {"spike", "rate_a"}, 0, 6).SpikeRate("rate");
  ir::Model model = b.Build();
  model.num_classes = 0;
  EXPECT_TRUE(Contains(ValidationError(model),
                       "layer 'join' (concat), field 'inputs[1]': expected values over time (a spiking value; only "
                       "voting reads a readout's rates), found 'rate_a', [3] without time"))
      << ValidationError(model);
}

TEST(BranchRules, TheReadoutFeedsOnlyTheOutput) {
  // The rates read by voting and by a second readout branch: two outputs.
  testing::ModelBuilder b(4, 2, 8, true);
  b.Flatten("flat").Linear("fc", 4).Lif("spike").SpikeRate("rate").Voting("vote", 2, 2);
  ir::Model model = b.Build();
  model.layers.push_back(ir::Layer{"vote_again", {"rate"}, ir::Voting{2, 2}});
  model.output = "vote";
  EXPECT_TRUE(Contains(ValidationError(model), "layer 'vote_again': expected every layer to lead to the output 'vote', "
                                               "found a second output"))
      << ValidationError(model);
}

// Hand-built plans: a join of two pools on one input, checked as the executor would load them.
plan::Plan TwoPoolPlan(plan::TemporalMaxPoolOp first, plan::TemporalMaxPoolOp second, uint32_t steps_first,
                       uint32_t steps_second) {
  plan::Plan p;
  p.model_name = "two pools";
  p.inputs = {plan::InputSpec{"events", 2, 1, 8, true, 0, {}}};
  p.steps.push_back({"p1", first, 2, 2, true, steps_first, {0}, 0});
  p.steps.push_back({"p2", second, 2, 2, true, steps_second, {0}, 0});
  p.steps.push_back({"join", plan::ConcatOp{1}, 4, 4, true, steps_first, {1, 2}, 0});
  p.steps.push_back({"rate", plan::SpikeRateOp{}, 4, 4, true, 0, {3}, 0});
  p.output = 4;
  return p;
}

TEST(BranchRules, ThePlanCheckerRefusesJoinsOfTwoClocks) {
  const plan::Plan same = TwoPoolPlan({2, 2}, {2, 2}, 4, 4);
  const Status ok = plan::CheckPlan(same, "two.plan");
  EXPECT_TRUE(ok.ok()) << ok.message();
  const Status refused = plan::CheckPlan(TwoPoolPlan({2, 2}, {5, 1}, 4, 4), "two.plan");
  EXPECT_TRUE(Contains(refused.message(),
                       "two.plan: step 2 'join' (concat): expected operands arriving in the time bins of value 1 "
                       "(temporal max-pool 2/2 (window/stride) before it), found value 2 with temporal max-pool 5/1"))
      << refused.message();

  plan::Plan rate_joined = same;  // a join reading the rates
  rate_joined.steps.insert(rate_joined.steps.begin() + 2, {"early_rate", plan::SpikeRateOp{}, 2, 2, true, 0, {1}, 0});
  rate_joined.steps[3].operands = {3, 2};
  rate_joined.steps[4].operands = {4};
  rate_joined.output = 5;
  const Status joined = plan::CheckPlan(rate_joined, "two.plan");
  EXPECT_TRUE(Contains(joined.message(), "step 3 'join' (concat): operand 3 of width 2 has no time steps"))
      << joined.message();

  plan::Plan second_readout = same;  // a readout that is not the output
  second_readout.steps.insert(second_readout.steps.begin() + 2, {"early_rate", plan::SpikeRateOp{}, 2, 2, true, 0, {1}, 0});
  second_readout.steps[3].operands = {1, 2};
  second_readout.steps[4].operands = {4};
  second_readout.output = 5;
  const Status readouts = plan::CheckPlan(second_readout, "two.plan");
  EXPECT_TRUE(Contains(readouts.message(), "step 2 'early_rate' (spike_rate): expected one readout (the output, or the "
                                           "voting output's operand), found a second one"))
      << readouts.message();
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// ---------------------------------------------------------------------------------------------
// Named graphs: a TAGConv on one of the sensor's named graphs (a branch on the spanning tree,
// another on the nearest neighbours).

std::vector<std::array<double, 3>> Grid(uint32_t cols, uint32_t rows) {
  std::vector<std::array<double, 3>> positions;
  for (uint32_t r = 0; r < rows; ++r) {
    for (uint32_t c = 0; c < cols; ++c) positions.push_back({1.0 * c, 1.3 * r + 0.1 * c, 0.0});
  }
  return positions;
}

ir::Model TreeAndNeighbours() {
  testing::ModelBuilder b(8, 2, 12, true, 6);
  b.Graph(ir::MstRule{0, 0.0}).Positions(Grid(4, 2));
  b.Conv("tree_conv", 2, 3).Lif("tree_spike").Flatten("tree_flat");
  b.From("events", 2).Conv("near_conv", 2, 3).Lif("near_spike").Flatten("near_flat");
  b.Concat("join", {"tree_flat", "near_flat"}, 0, 48).SpikeRate("rate");
  ir::Model model = b.Build();
  model.num_classes = 0;
  model.sensor.graphs.push_back(ir::NamedGraph{"near", ir::KnnRule{3}});
  for (ir::Layer& layer : model.layers) {
    if (layer.name == "near_conv") std::get<ir::TagConv>(layer.kind).graph = "near";
  }
  return model;
}

TEST(NamedGraphs, AConvOnANamedGraphIsTheConvOnThatGraphAsTheSensorGraph) {
  const ir::Model model = TreeAndNeighbours();
  ir::Model tree = Branch(model, {"tree_conv", "tree_spike", "tree_flat"});
  ir::Model near = Branch(model, {"near_conv", "near_spike", "near_flat"});
  near.sensor.graph = ir::KnnRule{3};  // the named graph as the sensor's own: no name needed
  std::get<ir::TagConv>(near.layers[0].kind).graph.clear();
  near.sensor.graphs.clear();
  tree.sensor.graphs.clear();
  const executor::Executor exec = testing::MakeExecutor(model);
  std::mt19937 rng(2);
  const std::vector<float> input = testing::RandomBinary(4 * 8 * 2 * 12, rng, 0.35);
  const auto joined = StreamScores(exec, input, 4);
  const auto tree_scores = StreamScores(testing::MakeExecutor(tree), input, 4);
  const auto near_scores = StreamScores(testing::MakeExecutor(near), input, 4);
  bool graphs_differ = false;
  for (size_t s = 0; s < 4; ++s) {
    std::vector<float> expected = tree_scores[s];
    expected.insert(expected.end(), near_scores[s].begin(), near_scores[s].end());
    EXPECT_EQ(joined[s], expected) << "sample " << s;
    graphs_differ = graphs_differ || tree_scores[s] != near_scores[s];
  }
  // The two convs have different weights anyway; the propagation operators must differ too.
  const compiler::CompileResult compiled = testing::Compile(model);
  std::vector<uint32_t> nonzeros;
  for (const ir::Layer& layer : compiled.optimized.layers) {
    const auto* conv = std::get_if<ir::TagConv>(&layer.kind);
    if (conv && conv->propagation) nonzeros.push_back(static_cast<uint32_t>(conv->propagation->nonzeros()));
  }
  ASSERT_EQ(nonzeros.size(), 2u);
  EXPECT_NE(nonzeros[0], nonzeros[1]) << "a spanning tree and a 3-nearest graph should not have the same edges";
  EXPECT_TRUE(graphs_differ);
}

// The version a model file states: the oldest that has what the model uses.
uint32_t ExportedVersion(const ir::Model& model) {
  std::map<std::string, FloatTensor> tensors;
  const std::string text = testing::Must(ir::ModelToText(model, "w.safetensors", &tensors));
  const size_t at = text.find("ir_version: ");
  return at == std::string::npos ? 0 : static_cast<uint32_t>(std::stoul(text.substr(at + 12)));
}

TEST(NamedGraphs, RoundTripThroughTheModelFileAsVersion3) {
  const ir::Model model = TreeAndNeighbours();
  testing::TempDir dir;
  ASSERT_TRUE(ir::ExportModel(model, dir.file("m.pbtxt"), "m.safetensors").ok());
  const ir::Model back = testing::Must(ir::ImportModelFile(dir.file("m.pbtxt")));
  EXPECT_EQ(back.ir_version, 3u);
  ASSERT_EQ(back.sensor.graphs.size(), 1u);
  EXPECT_EQ(back.sensor.graphs[0].name, "near");
  ASSERT_TRUE(std::holds_alternative<ir::KnnRule>(back.sensor.graphs[0].graph));
  EXPECT_EQ(std::get<ir::KnnRule>(back.sensor.graphs[0].graph).k, 3u);
  size_t named = 0;
  for (const ir::Layer& layer : back.layers) {
    if (const auto* conv = std::get_if<ir::TagConv>(&layer.kind)) named += conv->graph == "near";
  }
  EXPECT_EQ(named, 1u);
  // A spiking model with a join but no named graph needs version 2; a chain, version 1.
  ir::Model no_names = model;
  no_names.sensor.graphs.clear();
  for (ir::Layer& layer : no_names.layers) {
    if (auto* conv = std::get_if<ir::TagConv>(&layer.kind)) conv->graph.clear();
  }
  EXPECT_EQ(ExportedVersion(no_names), 2u);
  EXPECT_EQ(ExportedVersion(testing::SmallNetwork{}.Build()), 1u);
  // A spiking model with a hypergraph (which version 2 added) is version 2, chain or not.
  ir::Model with_hypergraph = testing::SmallNetwork{}.Build();
  with_hypergraph.sensor.hypergraphs.push_back(ir::Hypergraph{"h", "", false, {ir::Hyperedge{"e", "", {0, 1}, {}, 1.f}}});
  EXPECT_EQ(ExportedVersion(with_hypergraph), 2u);
}

TEST(NamedGraphs, EachRuleIsRejectedWithWhereAndWhat) {
  struct Case {
    const char* name;
    void (*edit)(ir::Model&);
    const char* message;
  };
  const Case cases[] = {
      {"unknown name", [](ir::Model& m) { std::get<ir::TagConv>(m.layers[3].kind).graph = "far"; },
       "layer 'near_conv' (tag_conv), field 'graph': expected one of the sensor's graphs ('near'), found 'far'"},
      {"empty name", [](ir::Model& m) { m.sensor.graphs[0].name.clear(); },
       "sensor, field 'graphs[0].name': expected a graph name, found an empty name"},
      {"used twice", [](ir::Model& m) { m.sensor.graphs.push_back(m.sensor.graphs[0]); },
       "sensor, field 'graphs[1].name': expected a unique graph name, found 'near' used twice"},
      {"no rule", [](ir::Model& m) { m.sensor.graphs[0].graph = std::monostate{}; },
       "sensor, field 'graphs[0] 'near'.rule': expected one of edges, knn or mst"},
      {"k too large", [](ir::Model& m) { m.sensor.graphs[0].graph = ir::KnnRule{8}; },
       "sensor, field 'graphs[0] 'near'.knn.k': expected 1..7, found 8"},
      {"edge off the skin", [](ir::Model& m) { m.sensor.graphs[0].graph = ir::EdgeList{{0, 9}, {1, 2}}; },
       "sensor, field 'graphs[0] 'near'.edges.source[1]': expected a taxel index below 8, found 9"},
      {"rule without positions",
       [](ir::Model& m) {
         m.sensor.positions.clear();
         m.sensor.position_dims = 0;
         m.sensor.graph = ir::EdgeList{{0}, {1}};
       },
       "sensor, field 'positions': expected taxel positions for a knn or mst graph rule (graphs[0] 'near'), found none"},
  };
  const Case bounds[] = {
      {"too many graphs",
       [](ir::Model& m) {
         for (int g = 0; g < 16; ++g) m.sensor.graphs.push_back(ir::NamedGraph{"g" + std::to_string(g), ir::KnnRule{1}});
       },
       "sensor, field 'graphs': expected at most 16 named graphs, found 17"},
      {"too many edges together",
       [](ir::Model& m) {
         // Each k is valid alone on 2^26 taxels; together the graphs pass the nonzero bound.
         m.sensor.num_taxels = 1u << 26;
         m.sensor.positions.clear();
         m.sensor.position_dims = 0;
         m.sensor.graph = ir::EdgeList{{0}, {1}};
         m.sensor.graphs = {{"a", ir::EdgeList{{0}, {1}}}, {"b", ir::KnnRule{7}}};
       },
       "sensor, field 'graphs': expected at most 1073741824 graph-operator nonzeros in all graphs together"},
  };
  for (const Case& c : bounds) {
    ir::Model model = TreeAndNeighbours();
    c.edit(model);
    EXPECT_TRUE(Contains(ValidationError(model), c.message)) << c.name << ": " << ValidationError(model);
  }
  for (const Case& c : cases) {
    ir::Model model = TreeAndNeighbours();
    c.edit(model);
    EXPECT_TRUE(Contains(ValidationError(model), c.message)) << c.name << ": " << ValidationError(model);
  }
}

}  // namespace
}  // namespace taxel

namespace taxel {
namespace {

// A GCN convolution in a spiking model: its output at every time bin is G X_t W^T + b with
// G = D^-1/2 (A + I) D^-1/2, built here by hand for a path graph (degree with the self loop).
TEST(SpikingGcn, EachBinIsTheGraphConvolutionOfThatBin) {
  constexpr uint32_t kNodes = 5, kIn = 2, kOut = 3, kBins = 6;
  testing::ModelBuilder b(kNodes, kIn, kBins, true, 12);
  ir::EdgeList path;
  for (uint32_t i = 0; i + 1 < kNodes; ++i) {
    path.source.push_back(i), path.target.push_back(i + 1);
    path.source.push_back(i + 1), path.target.push_back(i);
  }
  b.Graph(path);
  ir::Model model = b.Build();
  std::mt19937 rng(3);
  ir::GcnConv gcn;
  gcn.in_channels = kIn, gcn.out_channels = kOut, gcn.self_loops = true;
  gcn.weight = testing::RandomTensor({kOut, kIn}, rng, 1.f);
  gcn.bias = testing::RandomTensor({kOut}, rng, 0.5f);
  model.layers = {{"gcn", {"events"}, gcn},
                  {"spike", {"gcn"}, ir::Lif{0.5f, 0.75f, ir::LifReset::kToZero}},
                  {"flat", {"spike"}, ir::Flatten{}},
                  {"rate", {"flat"}, ir::SpikeRate{}}};
  model.output = "rate";
  model.num_classes = 0;
  std::vector<std::vector<double>> g(kNodes, std::vector<double>(kNodes, 0.0));
  const auto degree = [&](uint32_t i) { return (i == 0 || i + 1 == kNodes) ? 2.0 : 3.0; };
  for (uint32_t i = 0; i < kNodes; ++i) {
    g[i][i] = 1.0 / degree(i);
    if (i + 1 < kNodes) g[i][i + 1] = g[i + 1][i] = 1.0 / std::sqrt(degree(i) * degree(i + 1));
  }
  const executor::Executor exec = testing::MakeExecutor(model);
  executor::Stream stream = exec.NewStream();
  const std::vector<float> events = testing::RandomBinary(kNodes * kIn * kBins, rng, 0.5);  // [taxel][channel][bin]
  for (uint32_t t = 0; t < kBins; ++t) {
    std::vector<float> bin(kNodes * kIn);
    for (uint32_t i = 0; i < kNodes * kIn; ++i) bin[i] = events[i * kBins + t];
    ASSERT_TRUE(stream.Push(bin.data(), bin.size()).ok());
    const std::vector<float>& out = stream.step_output(0);
    for (uint32_t i = 0; i < kNodes; ++i) {
      for (uint32_t o = 0; o < kOut; ++o) {
        double want = gcn.bias.values[o];
        for (uint32_t j = 0; j < kNodes; ++j) {
          for (uint32_t c = 0; c < kIn; ++c) want += g[i][j] * bin[j * kIn + c] * gcn.weight.values[o * kIn + c];
        }
        EXPECT_NEAR(out[i * kOut + o], want, 1e-5) << "bin " << t << ", taxel " << i << ", channel " << o;
      }
    }
  }
}

}  // namespace
}  // namespace taxel
