// Parity with the PyTorch reference: every layer's spike counts exactly, membranes and
// currents within 1e-5, through model file -> compile -> plan file -> executor, in batch and
// streaming mode, for every evaluation order and with each optional pass on and off.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <unistd.h>

#include "plan/plan_io.h"
#include "tests/golden_case.h"

namespace taxel {
namespace {

using testing::GoldenCase;

struct Variant {
  const char* label;
  compiler::CompileOptions options;
};

void PrintTo(const Variant& v, std::ostream* os) { *os << v.label; }

std::vector<Variant> Variants() {
  std::vector<Variant> v;
  v.push_back({"default", {}});
  for (auto [label, order] : {std::pair{"hops_on_inputs", ir::ConvOrder::kHopsOnInputs},
                              {"hops_on_outputs", ir::ConvOrder::kHopsOnOutputs},
                              {"event_columns", ir::ConvOrder::kEventColumns}}) {
    compiler::CompileOptions o;
    o.force_conv_order = order;
    v.push_back({label, o});
  }
  compiler::CompileOptions unfused;
  unfused.fold_batch_norm = false;
  unfused.fuse_pool_into_conv = false;
  v.push_back({"no_fold_no_fuse", unfused});
  unfused.force_conv_order = ir::ConvOrder::kEventColumns;
  v.push_back({"no_fold_no_fuse_event_columns", unfused});
  return v;
}

// Compiles, writes the plan file, and loads it back: the executor sees only the file.
executor::Executor CompileThroughPlanFile(const GoldenCase& c, const compiler::CompileOptions& o) {
  auto compiled = testing::CompileGolden(c, o);
  EXPECT_TRUE(compiled.ok()) << compiled.status().message();
  // ctest runs the variants as parallel processes: each writes its own file.
  const std::string path = ::testing::TempDir() + "/golden_" + c.name + "_" +
                           std::to_string(::getpid()) + ".plan";
  EXPECT_TRUE(plan::WritePlanFile(compiled->plan, path).ok());
  auto executor = executor::Executor::Load(path);
  EXPECT_TRUE(executor.ok()) << executor.status().message();
  std::filesystem::remove(path);
  return std::move(executor).value();
}

std::vector<size_t> LifSteps(const plan::Plan& plan) {
  std::vector<size_t> steps;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    if (std::holds_alternative<plan::LifOp>(plan.steps[i].op)) steps.push_back(i);
  }
  return steps;
}

const char* kLayerPrefix[] = {"c1", "h1", "h2", "h3"};

void ExpectNear(const std::vector<float>& got, const FloatTensor& want, double atol, const std::string& what) {
  ASSERT_EQ(got.size(), want.data.size()) << what;
  size_t bad = 0;
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double d = std::fabs(double{got[i]} - want.data[i]);
    worst = std::max(worst, d);
    bad += d > atol;
  }
  EXPECT_EQ(bad, 0u) << what << ": " << bad << " values differ by more than " << atol << " (worst " << worst << ")";
}

void ExpectCountsEqual(const std::vector<uint32_t>& got, const FloatTensor& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.data.size()) << what;
  size_t bad = 0;
  for (size_t i = 0; i < got.size(); ++i) bad += static_cast<float>(got[i]) != want.data[i];
  EXPECT_EQ(bad, 0u) << what << ": " << bad << " neurons' spike counts differ";
}

class GoldenParity : public ::testing::TestWithParam<std::tuple<GoldenCase, Variant>> {};

TEST_P(GoldenParity, BatchModeMatchesEveryLayer) {
  const auto& [c, variant] = GetParam();
  const std::string dir = testing::GoldenDir(c.name);
  TAXEL_SKIP_UNLESS_EXISTS(dir + "/expected.safetensors");
  auto input = ReadNpy(dir + "/input.npy");
  ASSERT_TRUE(input.ok()) << input.status().message();
  auto expected = SafetensorsFile::Open(dir + "/expected.safetensors");
  ASSERT_TRUE(expected.ok()) << expected.status().message();

  executor::Executor exec = CompileThroughPlanFile(c, variant.options);
  executor::BatchOptions options;
  options.trace = true;
  auto result = exec.RunBatch(input->data.data(), input->shape, options);
  ASSERT_TRUE(result.ok()) << result.status().message();

  const std::vector<size_t> lifs = LifSteps(exec.plan());
  ASSERT_EQ(lifs.size(), 4u);
  for (size_t l = 0; l < 4; ++l) {
    const std::string prefix = kLayerPrefix[l];
    const executor::StepTrace& trace = result->trace[lifs[l]];
    ExpectCountsEqual(trace.spike_counts, testing::MustGet(*expected, prefix + "_spike_count"),
                      prefix + " spike counts (" + variant.label + ")");
    ExpectNear(trace.first_membrane, testing::MustGet(*expected, prefix + "_mem_t0"), 1e-5,
               prefix + " membrane at t0 (" + variant.label + ")");
  }
  const FloatTensor output = testing::MustGet(*expected, "output");
  ExpectNear(result->scores, output, 0.0, std::string("output rates (") + variant.label + ")");

  // Without batch-norm folding the conv step's own output is the TAGConv output before tdBN.
  if (expected->contains("conv_out_t0") && !variant.options.fold_batch_norm) {
    size_t conv = 0;
    while (!std::holds_alternative<plan::GraphConvOp>(exec.plan().steps[conv].op)) ++conv;
    ExpectNear(result->trace[conv].first_output, testing::MustGet(*expected, "conv_out_t0"), 1e-5,
               "TAGConv output at t0");
  }
}

TEST_P(GoldenParity, StreamingMatchesBatch) {
  const auto& [c, variant] = GetParam();
  const std::string dir = testing::GoldenDir(c.name);
  TAXEL_SKIP_UNLESS_EXISTS(dir + "/expected.safetensors");
  auto input = ReadNpy(dir + "/input.npy");
  ASSERT_TRUE(input.ok());
  auto expected = SafetensorsFile::Open(dir + "/expected.safetensors");
  ASSERT_TRUE(expected.ok());
  executor::Executor exec = CompileThroughPlanFile(c, variant.options);
  const plan::InputSpec& in = exec.plan().inputs[0];
  const std::vector<size_t> lifs = LifSteps(exec.plan());

  executor::Stream stream = exec.NewStream();
  std::vector<float> bin(in.width());
  for (int64_t b = 0; b < input->shape[0]; ++b) {
    stream.Reset();
    std::vector<std::vector<uint32_t>> counts(4);
    std::vector<std::vector<float>> mem_t0(4);
    for (size_t l = 0; l < 4; ++l) counts[l].assign(exec.plan().steps[lifs[l]].out_width, 0);
    for (uint32_t t = 0; t < in.time_bins; ++t) {
      for (uint32_t i = 0; i < in.width(); ++i) bin[i] = input->data[(b * in.width() + i) * in.time_bins + t];
      ASSERT_TRUE(stream.Push(bin.data(), bin.size()).ok());
      for (size_t l = 0; l < 4; ++l) {
        if (stream.steps_run_last_push() <= lifs[l]) continue;
        if (mem_t0[l].empty()) mem_t0[l] = stream.step_membrane(lifs[l]);
        const std::vector<float>& spikes = stream.step_output(lifs[l]);
        for (size_t k = 0; k < spikes.size(); ++k) counts[l][k] += spikes[k] != 0.f;
      }
    }
    for (size_t l = 0; l < 4; ++l) {
      const std::string prefix = kLayerPrefix[l];
      FloatTensor want = testing::MustGet(*expected, prefix + "_spike_count");
      const size_t w = counts[l].size();
      FloatTensor want_b{{static_cast<int64_t>(w)}, {want.data.begin() + b * w, want.data.begin() + (b + 1) * w}};
      ExpectCountsEqual(counts[l], want_b, prefix + " streaming spike counts, sample " + std::to_string(b));
      FloatTensor mem = testing::MustGet(*expected, prefix + "_mem_t0");
      FloatTensor mem_b{{static_cast<int64_t>(w)}, {mem.data.begin() + b * w, mem.data.begin() + (b + 1) * w}};
      ExpectNear(mem_t0[l], mem_b, 1e-5, prefix + " streaming membrane at t0");
    }
    const FloatTensor output = testing::MustGet(*expected, "output");
    const std::vector<float>& scores = stream.scores();
    for (size_t k = 0; k < scores.size(); ++k) {
      EXPECT_EQ(scores[k], output.data[b * scores.size() + k]) << "sample " << b << " class " << k;
    }
  }
}

std::string VariantName(const ::testing::TestParamInfo<GoldenParity::ParamType>& info) {
  return std::get<0>(info.param).model_file.substr(0, std::get<0>(info.param).model_file.find('.')) +
         "_" + std::get<1>(info.param).label;
}

INSTANTIATE_TEST_SUITE_P(Golden, GoldenParity,
                         ::testing::Combine(::testing::Values(testing::kSgnetObjects, testing::kSgcnObjects),
                                            ::testing::ValuesIn(Variants())),
                         VariantName);

TEST(GoldenGraph, NormalizedOperatorMatchesReference) {
  for (const GoldenCase& c : {testing::kSgnetObjects, testing::kSgcnObjects}) {
    const std::string dir = testing::GoldenDir(c.name);
    TAXEL_SKIP_UNLESS_EXISTS(dir + "/expected.safetensors");
    auto compiled = testing::CompileGolden(c);
    ASSERT_TRUE(compiled.ok()) << compiled.status().message();
    const ir::TagConv* conv = nullptr;
    for (const ir::Layer& l : compiled->optimized.layers) {
      if (const auto* tc = std::get_if<ir::TagConv>(&l.kind)) conv = tc;
    }
    ASSERT_TRUE(conv && conv->propagation);
    auto expected = SafetensorsFile::Open(dir + "/expected.safetensors");
    ASSERT_TRUE(expected.ok());
    const FloatTensor p = testing::MustGet(*expected, "graph_P");
    const uint32_t n = conv->propagation->rows;
    std::vector<float> dense(n * n, 0.f);
    for (uint32_t i = 0; i < n; ++i) {
      for (uint32_t e = conv->propagation->row_begin[i]; e < conv->propagation->row_begin[i + 1]; ++e) {
        dense[i * n + conv->propagation->column[e]] = static_cast<float>(conv->propagation->value[e]);
      }
    }
    ExpectNear(dense, p, 1e-7, "graph_P");
  }
}

}  // namespace
}  // namespace taxel
