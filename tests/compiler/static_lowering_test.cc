// The static-model lowering passes and execution: fuse_epilogue, buffer planning, the tiny
// model against its formulas, and the shipped HGCN/GCN models of the Allegro hand.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "compiler/lower_to_plan.h"
#include "compiler/passes.h"
#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "plan/plan_io.h"
#include "tests/test_models.h"
#include "tests/test_paths.h"
#include "train/init.h"
#include "tests/compiler/static_builder.h"

namespace taxel {
namespace {

using namespace static_test;  // NOLINT: the builder and matrix checks of these tests
using testing::MakeTensor;
using testing::Must;
using testing::RandomTensor;

// ---------------------------------------------------------------------------------------------
// fuse_epilogue.

// x [4, 3], joints [2]; patches {0, 1}, {2, 3}; hypergraph H = per patch + bridge {1, 2} (0.5):
// hconv 3->4 -> relu -> pool 2 -> flat -> cat(flat, joints) -> fc 10->2 -> prob (sigmoid).
StaticBuilder TinyStatic(uint32_t seed = 5) {
  StaticBuilder b(4, 3, 2, seed);
  b.Patch("p0", {0, 1}).Patch("p1", {2, 3}).Hypergraph("H", {Edge({1, 2}, 0.5f)}, true);
  b.HConv("hconv", "x", "H", 3, 4)
      .Add("relu", {"hconv"}, ir::Relu{})
      .Add("pool", {"relu"}, ir::FeatureMaxPool{2})
      .Add("flat", {"pool"}, ir::Flatten{})
      .Add("cat", {"flat", "joints"}, ir::Concat{})
      .Fc("fc", "cat", 10, 2)
      .Add("prob", {"fc"}, ir::Sigmoid{})
      .Output("prob");
  return b;
}

std::vector<std::string> LayerNames(const ir::Model& model) {
  std::vector<std::string> names;
  for (const ir::Layer& l : model.layers) names.push_back(l.name);
  return names;
}

TEST(FuseEpilogue, ConvReluPoolBecomeOneLayer) {
  ir::Model model = TinyStatic().Build();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FuseEpilogue(model, log).ok());
  EXPECT_EQ(LayerNames(model), (std::vector<std::string>{"hconv", "flat", "cat", "fc"}));
  const auto& conv = std::get<ir::HypergraphConv>(model.layers[0].kind);
  EXPECT_EQ(conv.epilogue.activation, ir::Activation::kRelu);
  EXPECT_EQ(conv.epilogue.pool_ratio, 2u);
  EXPECT_EQ(conv.epilogue.fused_layers, (std::vector<std::string>{"relu", "pool"}));
  // Consumers rewired: flatten reads the conv, the output is the linear layer with its sigmoid.
  EXPECT_EQ(model.layers[1].inputs, (std::vector<std::string>{"hconv"}));
  EXPECT_EQ(model.layers[2].inputs, (std::vector<std::string>{"flat", "joints"}));
  const auto& fc = std::get<ir::Linear>(model.layers[3].kind);
  EXPECT_EQ(fc.epilogue.activation, ir::Activation::kSigmoid);
  EXPECT_EQ(fc.epilogue.pool_ratio, 1u);
  EXPECT_EQ(model.output, "fc");
  EXPECT_EQ(log, (std::vector<std::string>{"fuse_epilogue: relu into hconv", "fuse_epilogue: pool into hconv",
                                           "fuse_epilogue: prob into fc"}));
  // The fused model still validates, with the pooled shape on the conv.
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->shapes[0].dims, (std::vector<uint32_t>{4, 2}));
  EXPECT_EQ(analysis->shapes[3].dims, (std::vector<uint32_t>{2}));
}

TEST(FuseEpilogue, ConvReadByTwoLayersKeepsItsRelu) {
  // hconv is read by relu and by flat2 (into the concat): the relu must stay a layer, since
  // flat2 reads the values before it.
  StaticBuilder b = TinyStatic();
  b.Add("flat2", {"hconv"}, ir::Flatten{});
  ir::Model model = b.Build();
  for (ir::Layer& l : model.layers) {
    if (l.name == "cat") l.inputs = {"flat", "flat2", "joints"};
    if (auto* fc = std::get_if<ir::Linear>(&l.kind)) {
      *fc = ir::Linear{26, 2, MakeTensor({2, 26}, std::vector<float>(52, 0.1f)), MakeTensor({2}, {0.f, 0.f}), {}};
    }
  }
  ASSERT_TRUE(ir::ValidateModel(model).ok()) << ir::ValidateModel(model).status().message();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FuseEpilogue(model, log).ok());
  EXPECT_EQ(LayerNames(model), (std::vector<std::string>{"hconv", "relu", "pool", "flat", "cat", "fc", "flat2"}));
  const auto& conv = std::get<ir::HypergraphConv>(model.layers[0].kind);
  EXPECT_EQ(conv.epilogue.activation, ir::Activation::kNone);
  EXPECT_EQ(conv.epilogue.pool_ratio, 1u);
  EXPECT_TRUE(conv.epilogue.fused_layers.empty());
  EXPECT_EQ(log, (std::vector<std::string>{"fuse_epilogue: prob into fc"}));
}

TEST(FuseEpilogue, ReluReadByTwoLayersStopsTheFusionThere) {
  // relu is read by pool and by flat2: the relu joins the conv (its only reader), but the pool
  // does not, since flat2 reads the values before pooling.
  StaticBuilder b = TinyStatic();
  b.Add("flat2", {"relu"}, ir::Flatten{});
  ir::Model model = b.Build();
  for (ir::Layer& l : model.layers) {
    if (l.name == "cat") l.inputs = {"flat", "flat2", "joints"};
    if (auto* fc = std::get_if<ir::Linear>(&l.kind)) {
      *fc = ir::Linear{26, 2, MakeTensor({2, 26}, std::vector<float>(52, 0.1f)), MakeTensor({2}, {0.f, 0.f}), {}};
    }
  }
  ASSERT_TRUE(ir::ValidateModel(model).ok());
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FuseEpilogue(model, log).ok());
  EXPECT_EQ(LayerNames(model), (std::vector<std::string>{"hconv", "pool", "flat", "cat", "fc", "flat2"}));
  const auto& conv = std::get<ir::HypergraphConv>(model.layers[0].kind);
  EXPECT_EQ(conv.epilogue.activation, ir::Activation::kRelu);
  EXPECT_EQ(conv.epilogue.pool_ratio, 1u) << "the pool must not be fused: flat2 reads the unpooled values";
  EXPECT_EQ(model.layers[1].inputs, (std::vector<std::string>{"hconv"}));
  EXPECT_EQ(model.layers[5].inputs, (std::vector<std::string>{"hconv"}));
  ASSERT_TRUE(ir::ValidateModel(model).ok());
}

TEST(FuseEpilogue, SpikingModelsAreLeftAlone) {
  ir::Model model = testing::SmallNetwork{}.Build();
  const size_t layers = model.layers.size();
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FuseEpilogue(model, log).ok());
  EXPECT_EQ(model.layers.size(), layers);
  EXPECT_TRUE(log.empty());
}

// Random inputs for a static plan, [batch][width] per input.
std::vector<std::vector<float>> RandomStaticInputs(const plan::Plan& plan, uint32_t batch, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::vector<float>> data;
  for (const plan::InputSpec& in : plan.inputs) data.push_back(testing::RandomValues(size_t{batch} * in.width(), rng, -1.f, 1.f));
  return data;
}

std::vector<executor::InputView> Views(const plan::Plan& plan, const std::vector<std::vector<float>>& data,
                                       uint32_t batch) {
  std::vector<executor::InputView> views;
  for (size_t k = 0; k < plan.inputs.size(); ++k) {
    const plan::InputSpec& in = plan.inputs[k];
    views.push_back({data[k].data(), in.taxels != 0 ? std::vector<int64_t>{batch, in.taxels, in.channels}
                                                    : std::vector<int64_t>{batch, in.features}});
  }
  return views;
}

std::vector<float> RunScores(const plan::Plan& plan, const std::vector<std::vector<float>>& data, uint32_t batch,
                             bool trace = false) {
  const executor::Executor exec = Must(executor::Executor::Create(plan), "executor");
  executor::BatchOptions options;
  options.trace = trace;
  return Must(exec.RunStatic(Views(plan, data, batch), options), "run").scores;
}

// A DAG with every epilogue: hconv (SYMMETRIC) -> relu -> pool, a GCN on that -> pool -> sigmoid
// (pool before the activation), a PyG hypergraph conv beside them, a three-way concat, then
// fc -> relu -> pool 3 -> fc -> sigmoid.
ir::Model EpilogueModel(uint32_t seed) {
  StaticBuilder b(6, 3, 2, seed);
  b.Patch("p0", {0, 1, 2}).Patch("p1", {3, 4, 5}).Hypergraph("H", {Edge({2, 3}, 0.5f)}, true);
  b.Edges(testing::Undirected({{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}, {0, 5}}));
  b.HConv("hconv", "x", "H", 3, 8)
      .Add("relu", {"hconv"}, ir::Relu{})
      .Add("pool", {"relu"}, ir::FeatureMaxPool{2})
      .Gcn("gconv", "pool", 4, 4)
      .Add("gpool", {"gconv"}, ir::FeatureMaxPool{2})
      .Add("gsig", {"gpool"}, ir::Sigmoid{})
      .Add("flat", {"gsig"}, ir::Flatten{})
      .HConv("pyg", "x", "H", 3, 2, ir::HypergraphNormalization::kPyg)
      .Add("flat_pyg", {"pyg"}, ir::Flatten{})
      .Add("cat", {"flat", "flat_pyg", "joints"}, ir::Concat{})
      .Fc("fc1", "cat", 26, 6)
      .Add("relu1", {"fc1"}, ir::Relu{})
      .Add("pool1", {"relu1"}, ir::FeatureMaxPool{3})
      .Fc("fc2", "pool1", 2, 2)
      .Add("out", {"fc2"}, ir::Sigmoid{});
  return b.Build();
}

TEST(FuseEpilogue, FusedPlanComputesWhatTheUnfusedPlanDoes) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    const ir::Model model = EpilogueModel(seed);
    ASSERT_TRUE(ir::ValidateModel(model).ok()) << ir::ValidateModel(model).status().message();
    // kUnchosen: each conv's form by the cost model (the GCN cannot be forced to factored).
    for (auto form : {ir::PropagationForm::kUnchosen, ir::PropagationForm::kSparse, ir::PropagationForm::kDense}) {
      compiler::CompileOptions fused, unfused;
      unfused.fuse_epilogue = false;
      if (form != ir::PropagationForm::kUnchosen) fused.force_propagation = unfused.force_propagation = form;
      const compiler::CompileResult a = testing::Compile(model, fused);
      const compiler::CompileResult b = testing::Compile(model, unfused);
      // Fused: hconv(+relu+pool), gconv(+gpool+gsig), pyg, cat, fc1(+relu1+pool1), fc2(+out).
      EXPECT_EQ(a.plan.steps.size(), 6u);
      EXPECT_EQ(b.plan.steps.size(), 13u);
      const uint32_t batch = 37;  // three blocks of the executor, the last one partial
      const auto inputs = RandomStaticInputs(a.plan, batch, 100 + seed);
      const std::vector<float> sa = RunScores(a.plan, inputs, batch);
      const std::vector<float> sb = RunScores(b.plan, inputs, batch);
      ASSERT_EQ(sa.size(), size_t{batch} * 2);
      EXPECT_LE(testing::MaxAbsDiff(sa, sb), 1e-6) << "seed " << seed << ", " << ir::PropagationFormName(form);
      // Not a vacuous comparison: the scores differ between samples.
      EXPECT_GT(*std::max_element(sa.begin(), sa.end()) - *std::min_element(sa.begin(), sa.end()), 1e-3);
    }
  }
}

// Layers listed consumers first: fusion must find the same producers and give the same plan
// results (erasing a consumer listed before its producer shifts the producer's index).
TEST(FuseEpilogue, LayersInReverseFileOrderFuseAlike) {
  const ir::Model model = EpilogueModel(4);
  ir::Model reversed = model;
  std::reverse(reversed.layers.begin(), reversed.layers.end());
  ASSERT_TRUE(ir::ValidateModel(reversed).ok());
  ir::Model fused = reversed;
  compiler::PassLog log;
  ASSERT_TRUE(compiler::FuseEpilogue(fused, log).ok());
  // 15 layers; relu, pool, gpool, gsig, relu1, pool1 and out absorbed.
  EXPECT_EQ(fused.layers.size(), 8u);
  for (const char* gone : {"relu", "pool", "gpool", "gsig", "relu1", "pool1", "out"}) {
    EXPECT_EQ(testing::LayerNamed(fused, gone), nullptr) << gone;
  }
  const compiler::CompileResult a = testing::Compile(model);
  const compiler::CompileResult b = testing::Compile(reversed);
  EXPECT_EQ(b.plan.steps.size(), 6u);
  const uint32_t batch = 5;
  const auto inputs = RandomStaticInputs(a.plan, batch, 8);
  EXPECT_LE(testing::MaxAbsDiff(RunScores(a.plan, inputs, batch), RunScores(b.plan, inputs, batch)), 1e-6);
}

// RunStatic splits a batch into fixed blocks over threads: the scores do not depend on the
// thread count.
TEST(StaticExecution, ThreadCountDoesNotChangeScores) {
  const compiler::CompileResult r = testing::Compile(EpilogueModel(6));
  const uint32_t batch = 50;
  const auto inputs = RandomStaticInputs(r.plan, batch, 9);
  const executor::Executor exec = Must(executor::Executor::Create(r.plan), "executor");
  executor::BatchOptions one, two;
  two.threads = 2;
  const auto a = Must(exec.RunStatic(Views(r.plan, inputs, batch), one), "run");
  const auto b = Must(exec.RunStatic(Views(r.plan, inputs, batch), two), "run");
  EXPECT_EQ(a.scores, b.scores);
}

// ---------------------------------------------------------------------------------------------
// The executor on the tiny static model against the formulas, in double, written out here.

std::vector<double> TinyReference(const ir::Model& model, const float* x, const float* joints) {
  // H of the hypergraph: e0 = p0 = {0, 1}, e1 = p1 = {2, 3} (weight 1), e2 = bridge {1, 2} (0.5).
  const std::vector<std::vector<uint32_t>> edges = {{0, 1}, {2, 3}, {1, 2}};
  const std::vector<double> w = {1, 1, 0.5};
  double dv[4] = {0, 0, 0, 0};
  for (size_t e = 0; e < edges.size(); ++e) for (uint32_t v : edges[e]) dv[v] += w[e];
  double g[4][4] = {};
  for (size_t e = 0; e < edges.size(); ++e) {
    for (uint32_t i : edges[e]) {
      for (uint32_t j : edges[e]) g[i][j] += w[e] / edges[e].size() / std::sqrt(dv[i] * dv[j]);
    }
  }
  const auto& conv = std::get<ir::HypergraphConv>(model.layers[0].kind);
  const auto& fc = std::get<ir::Linear>(model.layers[5].kind);
  // X Theta^T [4][4], then G, bias, relu, max over channel pairs -> [4][2], node-major.
  double xt[4][4] = {};
  for (int v = 0; v < 4; ++v) {
    for (int o = 0; o < 4; ++o) {
      for (int c = 0; c < 3; ++c) xt[v][o] += double{x[v * 3 + c]} * conv.weight.values[o * 3 + c];
    }
  }
  std::vector<double> cat;
  for (int v = 0; v < 4; ++v) {
    double y[4];
    for (int o = 0; o < 4; ++o) {
      y[o] = conv.bias.values[o];
      for (int u = 0; u < 4; ++u) y[o] += g[v][u] * xt[u][o];
      y[o] = std::max(y[o], 0.0);
    }
    cat.push_back(std::max(y[0], y[1]));
    cat.push_back(std::max(y[2], y[3]));
  }
  cat.push_back(joints[0]);
  cat.push_back(joints[1]);
  std::vector<double> out;
  for (int o = 0; o < 2; ++o) {
    double s = fc.bias.values[o];
    for (int j = 0; j < 10; ++j) s += fc.weight.values[o * 10 + j] * cat[j];
    out.push_back(1 / (1 + std::exp(-s)));
  }
  return out;
}

TEST(StaticExecution, TinyModelMatchesTheFormulasInEveryForm) {
  const ir::Model model = TinyStatic(9).Build();
  const uint32_t batch = 20;
  for (auto form : {ir::PropagationForm::kFactored, ir::PropagationForm::kSparse, ir::PropagationForm::kDense}) {
    for (bool theta_first : {true, false}) {
      for (bool fuse : {true, false}) {
        compiler::CompileOptions options;
        options.force_propagation = form;
        options.force_theta_first = theta_first;
        options.fuse_epilogue = fuse;
        const compiler::CompileResult compiled = testing::Compile(model, options);
        const auto inputs = RandomStaticInputs(compiled.plan, batch, 7);
        const std::vector<float> scores = RunScores(compiled.plan, inputs, batch);
        double worst = 0;
        for (uint32_t s = 0; s < batch; ++s) {
          const std::vector<double> want = TinyReference(model, &inputs[0][s * 12], &inputs[1][s * 2]);
          for (int o = 0; o < 2; ++o) worst = std::max(worst, std::fabs(scores[s * 2 + o] - want[o]));
        }
        EXPECT_LE(worst, 1e-6) << ir::PropagationFormName(form) << ", theta first " << theta_first << ", fused "
                               << fuse;
      }
    }
  }
}

// A concat of per-taxel values joins them row by row (taxel by taxel), not end to end: with
// a [3, 2] and a [3, 1] value, row v of the result is (a[v][0], a[v][1], b[v][0]).
TEST(StaticExecution, ConcatOfPerTaxelValuesJoinsEachRow) {
  StaticBuilder b(3, 2, 0, 21);
  b.Hypergraph("H", {Edge({0, 1}), Edge({1, 2}, 2.f)});
  b.HConv("a", "x", "H", 2, 2)
      .HConv("b", "x", "H", 2, 1, ir::HypergraphNormalization::kPyg)
      .Add("cat", {"a", "b"}, ir::Concat{})
      .Add("flat", {"cat"}, ir::Flatten{});
  const ir::Model model = b.Build();
  auto analysis = ir::ValidateModel(model);
  ASSERT_TRUE(analysis.ok()) << analysis.status().message();
  EXPECT_EQ(analysis->shapes[2].dims, (std::vector<uint32_t>{3, 3}));
  const compiler::CompileResult r = testing::Compile(model);
  ASSERT_EQ(r.plan.steps.size(), 3u);
  const uint32_t batch = 2;
  const auto inputs = RandomStaticInputs(r.plan, batch, 3);
  const executor::Executor exec = Must(executor::Executor::Create(r.plan), "executor");
  executor::BatchOptions options;
  options.trace = true;
  const executor::BatchResult result = Must(exec.RunStatic(Views(r.plan, inputs, batch), options), "run");
  const std::vector<float>& a = result.trace[0].first_output;  // [batch][3][2]
  const std::vector<float>& c = result.trace[1].first_output;  // [batch][3][1]
  ASSERT_EQ(result.scores.size(), size_t{batch} * 9);
  for (uint32_t s = 0; s < batch; ++s) {
    for (uint32_t v = 0; v < 3; ++v) {
      EXPECT_EQ(result.scores[s * 9 + v * 3 + 0], a[s * 6 + v * 2 + 0]) << "sample " << s << ", taxel " << v;
      EXPECT_EQ(result.scores[s * 9 + v * 3 + 1], a[s * 6 + v * 2 + 1]) << "sample " << s << ", taxel " << v;
      EXPECT_EQ(result.scores[s * 9 + v * 3 + 2], c[s * 3 + v]) << "sample " << s << ", taxel " << v;
    }
  }
}

// A static model whose input is declared BINARY_SPIKES is refused by validation, naming the
// field (static plans take real-valued frames only).
TEST(StaticExecution, BinaryStaticInputIsRefusedByValidation) {
  ir::Model model = TinyStatic().Build();
  model.inputs[0].binary = true;
  auto analysis = ir::ValidateModel(model);
  ASSERT_FALSE(analysis.ok());
  EXPECT_NE(analysis.status().message().find("field 'kind': expected REAL_VALUES"), std::string::npos)
      << analysis.status().message();
}

// ---------------------------------------------------------------------------------------------
// AssignBuffers.

// A plan of placeholder steps: AssignBuffers reads only operands, widths and the output.
plan::Plan PlanOf(uint32_t inputs, const std::vector<std::pair<std::vector<uint32_t>, uint32_t>>& steps,
                  uint32_t output) {
  plan::Plan p;
  p.is_static = true;
  for (uint32_t i = 0; i < inputs; ++i) p.inputs.push_back({"in" + std::to_string(i), 0, 0, 0, false, 4, {}});
  for (const auto& [operands, width] : steps) {
    plan::Step s;
    s.operands = operands;
    s.out_width = width;
    p.steps.push_back(s);
  }
  p.output = output;
  return p;
}

std::vector<uint32_t> BuffersOf(const plan::Plan& p) {
  std::vector<uint32_t> b;
  for (const plan::Step& s : p.steps) b.push_back(s.buffer);
  return b;
}

TEST(AssignBuffers, ChainAlternatesTwoBuffersAndGrowsAFreeOne) {
  // v0 input; v1 = s0(v0) 4 wide, v2 = s1(v1) 4, v3 = s2(v2) 10, v4 = s3(v3) 2. s2 may not take
  // buffer 1 (v2 is its operand) and grows buffer 0 (v1 read last by s1) to 10.
  plan::Plan p = PlanOf(1, {{{0}, 4}, {{1}, 4}, {{2}, 10}, {{3}, 2}}, 4);
  compiler::AssignBuffers(p);
  EXPECT_EQ(BuffersOf(p), (std::vector<uint32_t>{0, 1, 0, 1}));
  EXPECT_EQ(p.buffer_floats, (std::vector<uint32_t>{10, 4}));
}

TEST(AssignBuffers, ValueReadLaterKeepsItsBuffer) {
  // v0, v1 inputs. s0: v2 = f(v0) 8; s1: v3 = f(v2) 8; s2: v4 = f(v3) 4;
  // s3: v5 = concat(v2, v4, v1) 14; s4: v6 = f(v5) 3 (the output).
  // v2 is read last by s3, so buffer 0 stays its own through s3: s1 -> new 1, s2 -> new 2,
  // s3 -> buffer 1 (v3 done at s2; grown to 14), s4 -> best fit among free 0 (8) and 2 (4): 2.
  plan::Plan p = PlanOf(2, {{{0}, 8}, {{2}, 8}, {{3}, 4}, {{2, 4, 1}, 14}, {{5}, 3}}, 6);
  compiler::AssignBuffers(p);
  EXPECT_EQ(BuffersOf(p), (std::vector<uint32_t>{0, 1, 2, 1, 2}));
  EXPECT_EQ(p.buffer_floats, (std::vector<uint32_t>{8, 14, 4}));
}

TEST(AssignBuffers, OutputIsNeverOverwritten) {
  // The output v1 (s0's result) is not read by anyone, but must survive to the end.
  plan::Plan p = PlanOf(1, {{{0}, 4}, {{0}, 4}, {{2}, 4}}, 1);
  compiler::AssignBuffers(p);
  EXPECT_EQ(BuffersOf(p), (std::vector<uint32_t>{0, 1, 2}));
}

TEST(AssignBuffers, CompiledChainUsesTwoBuffers) {
  // Unfused: hconv [4,4]=16 -> relu 16 -> pool 8 -> (flatten: no step) -> fc 2 -> sigmoid 2,
  // without the concat: buffers 0, 1, 0, 1, 0 of 16 and 16 floats.
  StaticBuilder b(4, 3, 0, 3);
  b.Patch("p0", {0, 1}).Patch("p1", {2, 3}).Hypergraph("H", {}, true);
  b.HConv("hconv", "x", "H", 3, 4)
      .Add("relu", {"hconv"}, ir::Relu{})
      .Add("pool", {"relu"}, ir::FeatureMaxPool{2})
      .Add("flat", {"pool"}, ir::Flatten{})
      .Fc("fc", "flat", 8, 2)
      .Add("prob", {"fc"}, ir::Sigmoid{});
  compiler::CompileOptions options;
  options.fuse_epilogue = false;
  const compiler::CompileResult r = testing::Compile(b.Build(), options);
  ASSERT_EQ(r.plan.steps.size(), 5u);
  EXPECT_EQ(BuffersOf(r.plan), (std::vector<uint32_t>{0, 1, 0, 1, 0}));
  EXPECT_EQ(r.plan.buffer_floats, (std::vector<uint32_t>{16, 16}));
  const Status checked = plan::CheckPlan(r.plan, "chain");
  EXPECT_TRUE(checked.ok()) << checked.message();
}

TEST(AssignBuffers, CompiledDagKeepsAnEarlyValueUntilItsLastRead) {
  // hconv [4,4]=16 -> relu 16 -> pool 8 -> flatp; flath = flatten(hconv);
  // cat(flatp, flath, joints) = 8 + 16 + 2 = 26 -> fc 3 -> sig 3. Steps (values):
  // s0 hconv (v2), s1 relu (v3), s2 pool (v4), s3 cat (v5, reads v4, v2, v1), s4 fc, s5 sig.
  // hconv's buffer 0 is read by s3, so s1, s2 and s3 write elsewhere: 1, 2, then 1 (grown to
  // 26); s4 takes the best fit of the free 0 (16) and 2 (8): 2; s5 the best fit of 0 and 1: 0.
  StaticBuilder b(4, 3, 2, 4);
  b.Patch("p0", {0, 1}).Patch("p1", {2, 3}).Hypergraph("H", {Edge({1, 2}, 0.5f)}, true);
  b.HConv("hconv", "x", "H", 3, 4)
      .Add("relu", {"hconv"}, ir::Relu{})
      .Add("pool", {"relu"}, ir::FeatureMaxPool{2})
      .Add("flatp", {"pool"}, ir::Flatten{})
      .Add("flath", {"hconv"}, ir::Flatten{})
      .Add("cat", {"flatp", "flath", "joints"}, ir::Concat{})
      .Fc("fc", "cat", 26, 3)
      .Add("sig", {"fc"}, ir::Sigmoid{});
  const ir::Model model = b.Build();
  compiler::CompileOptions options;
  options.fuse_epilogue = false;
  const compiler::CompileResult r = testing::Compile(model, options);
  ASSERT_EQ(r.plan.steps.size(), 6u);
  EXPECT_EQ(r.plan.steps[3].operands, (std::vector<uint32_t>{4, 2, 1}));
  EXPECT_EQ(BuffersOf(r.plan), (std::vector<uint32_t>{0, 1, 2, 1, 2, 0}));
  EXPECT_EQ(r.plan.buffer_floats, (std::vector<uint32_t>{16, 26, 8}));
  const Status checked = plan::CheckPlan(r.plan, "dag");
  EXPECT_TRUE(checked.ok()) << checked.message();
  // The shared buffers give the same results as one buffer per value (a traced run keeps all).
  const uint32_t batch = 19;
  const auto inputs = RandomStaticInputs(r.plan, batch, 11);
  const std::vector<float> planned = RunScores(r.plan, inputs, batch, false);
  const std::vector<float> kept = RunScores(r.plan, inputs, batch, true);
  EXPECT_EQ(planned, kept);
  // And CheckPlan catches a plan where s1 overwrote hconv's value before the concat read it.
  plan::Plan broken = r.plan;
  broken.steps[1].buffer = 0;
  broken.buffer_floats[0] = 16;
  const Status refused = plan::CheckPlan(broken, "broken");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("step 1 'relu' writes buffer 0, which holds value 2 still read by step 3"),
            std::string::npos)
      << refused.message();
}

// ---------------------------------------------------------------------------------------------
// The shipped Allegro-hand models (weights as `taxel init --seed 0` draws them).

ir::Model InitializedModel(const std::string& file) {
  ir::ImportOptions options;
  options.architecture_only = true;
  ir::Model model = Must(ir::ImportModelFile(testing::ModelPath(file), options), file);
  train::InitializeParameters(model, 0);
  return model;
}

TEST(AllegroModels, SensorHypergraphsHaveTheirHyperedgeCountsAndCoverEveryTaxel) {
  ir::Model model = InitializedModel("hgcn_A_tacpos.pbtxt");
  ASSERT_EQ(model.sensor.num_taxels, 384u);
  compiler::PassLog log;
  ASSERT_TRUE(compiler::MaterializeHypergraphs(model, log).ok());
  const std::vector<std::pair<std::string, size_t>> expected = {{"A", 22}, {"B", 44}, {"C", 48}, {"D", 109}, {"E", 9}};
  ASSERT_EQ(model.sensor.hypergraphs.size(), expected.size());
  for (size_t g = 0; g < expected.size(); ++g) {
    const ir::Hypergraph& h = model.sensor.hypergraphs[g];
    EXPECT_EQ(h.name, expected[g].first);
    EXPECT_EQ(h.hyperedges.size(), expected[g].second) << h.name;
    std::set<uint32_t> covered;
    for (const ir::Hyperedge& e : h.hyperedges) {
      EXPECT_FALSE(e.taxels.empty()) << h.name << " " << e.name;
      covered.insert(e.taxels.begin(), e.taxels.end());
    }
    EXPECT_EQ(covered.size(), 384u) << "hypergraph " << h.name << " leaves taxels in no hyperedge";
  }
  // A is the patch partition: 4 tips of 4 x 6 and 18 patches of 4 x 4, each taxel once.
  std::vector<int> count(384, 0);
  size_t incidence = 0;
  for (const ir::Hyperedge& e : model.sensor.hypergraphs[0].hyperedges) {
    incidence += e.taxels.size();
    for (uint32_t t : e.taxels) ++count[t];
  }
  EXPECT_EQ(incidence, 4u * 24 + 18u * 16);
  EXPECT_EQ(std::count(count.begin(), count.end(), 1), 384);
}

TEST(AllegroModels, HgcnATacPosCompiles) {
  const ir::Model model = InitializedModel("hgcn_A_tacpos.pbtxt");
  ASSERT_TRUE(ir::ValidateModel(model).ok()) << ir::ValidateModel(model).status().message();
  const compiler::CompileResult r = testing::Compile(model);
  const Status checked = plan::CheckPlan(r.plan, "hgcn_A_tacpos");
  ASSERT_TRUE(checked.ok()) << checked.message();
  EXPECT_TRUE(r.plan.is_static);
  ASSERT_EQ(r.plan.inputs.size(), 2u);
  EXPECT_EQ(r.plan.inputs[0].width(), 384u * 6);
  EXPECT_EQ(r.plan.inputs[1].width(), 16u);
  EXPECT_EQ(r.plan.num_outputs(), 5u);
  // Every relu and pool fused: 5 hypergraph convs, the concat, 4 linear layers.
  ASSERT_EQ(r.plan.steps.size(), 10u);
  for (size_t i = 0; i < 5; ++i) {
    const auto* conv = std::get_if<plan::StaticGraphConvOp>(&r.plan.steps[i].op);
    ASSERT_NE(conv, nullptr) << r.plan.steps[i].name;
    // A partition into patches: the factors (768 entries) beat G (4*24^2 + 18*16^2 = 6912).
    EXPECT_EQ(conv->form, plan::PropagationForm::kFactored) << r.plan.steps[i].name;
    EXPECT_EQ(conv->left.column.size() + conv->right.column.size(), 768u);
  }
  EXPECT_TRUE(std::holds_alternative<plan::ConcatOp>(r.plan.steps[5].op));
  // A chain (the concat reads the previous step and an input): two buffers, each as large as
  // the widest values 384 x 28 = 10752 it holds (hconv2, hconv3 and hconv4 after pooling).
  EXPECT_EQ(r.plan.buffer_floats, (std::vector<uint32_t>{10752, 10752}));
  EXPECT_EQ(BuffersOf(r.plan), (std::vector<uint32_t>{0, 1, 0, 1, 0, 1, 0, 1, 0, 1}));
  // It runs, and gives probabilities.
  const auto inputs = RandomStaticInputs(r.plan, 3, 5);
  const std::vector<float> scores = RunScores(r.plan, inputs, 3);
  ASSERT_EQ(scores.size(), 15u);
  for (float s : scores) {
    EXPECT_GT(s, 0.f);
    EXPECT_LT(s, 1.f);
  }
}

TEST(AllegroModels, GcnTacCompiles) {
  const ir::Model model = InitializedModel("gcn_tac.pbtxt");
  const compiler::CompileResult r = testing::Compile(model);
  const Status checked = plan::CheckPlan(r.plan, "gcn_tac");
  ASSERT_TRUE(checked.ok()) << checked.message();
  ASSERT_EQ(r.plan.steps.size(), 10u);
  for (size_t i = 0; i < 5; ++i) {
    const auto* conv = std::get_if<plan::StaticGraphConvOp>(&r.plan.steps[i].op);
    ASSERT_NE(conv, nullptr);
    EXPECT_NE(conv->form, plan::PropagationForm::kFactored) << "a GCN has no factored form";
  }
}

// One hyperedge over 9000 taxels would make G 81 M nonzeros (about 1 GB in CXSparse): refused

}  // namespace
}  // namespace taxel
