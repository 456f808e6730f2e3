// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Static models (HGCN family) on the Allegro hand's 384 taxels: whole networks at batch 1 and 16
// through a preallocated session, each propagation form on hypergraphs of growing density, and
// this machine's GEMM throughput as the yardstick for the networks' FLOP counts. Weights are
// seeded (taxel init's), inputs uniform in [0, 2) as the golden cases'.
#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <random>

#define EIGEN_DONT_PARALLELIZE
#include <Eigen/Core>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "executor/static_kernels.h"
#include "ir/model_import.h"
#include "tests/test_paths.h"
#include "train/init.h"

namespace taxel::bench {
namespace {

// Compiled once per (model file, form) and kept for the whole run.
const executor::Executor* StaticModel(const std::string& file, std::optional<ir::PropagationForm> form = std::nullopt,
                                      plan::WeightPrecision precision = plan::WeightPrecision::kF32) {
  static std::map<std::string, std::unique_ptr<executor::Executor>> cache;
  const std::string key = file + "/" + (form ? ir::PropagationFormName(*form) : "auto") + "/" +
                          plan::WeightPrecisionName(precision);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second.get();
  ir::ImportOptions import;
  import.architecture_only = true;
  auto model = ir::ImportModelFile(testing::ModelPath(file), import);
  if (!model.ok()) return nullptr;
  train::InitializeParameters(*model, 0);
  compiler::CompileOptions options;
  options.force_propagation = form;
  options.precision.all = precision;
  auto compiled = compiler::CompileModel(std::move(model).value(), options);
  if (!compiled.ok()) return nullptr;
  auto exec = executor::Executor::Create(std::move(compiled->plan));
  if (!exec.ok()) return nullptr;
  return (cache[key] = std::make_unique<executor::Executor>(std::move(exec).value())).get();
}

std::vector<float> Uniform(size_t n, float lo, float hi, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// Floating-point operations per sample: 2 per multiply-add of the GEMMs and the propagation.
double PlanFlops(const plan::Plan& plan) {
  double flops = 0;
  for (const plan::Step& step : plan.steps) {
    if (const auto* c = std::get_if<plan::StaticGraphConvOp>(&step.op)) {
      const double channels = c->theta_first ? c->out_channels : c->in_channels;
      flops += 2.0 * c->nodes * c->in_channels * c->out_channels + 2.0 * c->operator_entries() * channels;
    } else if (const auto* f = std::get_if<plan::FullyConnectedOp>(&step.op)) {
      flops += 2.0 * f->in_features * f->out_features;
    }
  }
  return flops;
}

void BM_StaticModel(benchmark::State& state, const std::string& file,
                    plan::WeightPrecision precision = plan::WeightPrecision::kF32) {
  const executor::Executor* exec = StaticModel(file, std::nullopt, precision);
  if (!exec) return state.SkipWithError(("cannot compile " + file).c_str());
  const uint32_t batch = static_cast<uint32_t>(state.range(0));
  const plan::Plan& plan = exec->plan();
  std::vector<std::vector<float>> inputs;
  std::vector<const float*> views;
  for (size_t k = 0; k < plan.inputs.size(); ++k) {
    inputs.push_back(Uniform(size_t{batch} * plan.inputs[k].width(), k == 0 ? 0.f : -1.f, k == 0 ? 2.f : 1.f, 7 + k));
    views.push_back(inputs.back().data());
  }
  auto session = exec->NewStaticSession(batch);
  if (!session.ok()) return state.SkipWithError(session.status().message().c_str());
  std::vector<float> scores(size_t{batch} * plan.num_outputs());
  for (auto _ : state) {
    session->RunUnchecked(views.data(), batch, scores.data());
    benchmark::DoNotOptimize(scores.data());
  }
  const double flops = PlanFlops(plan);
  state.SetItemsProcessed(state.iterations() * batch);  // items = samples
  state.counters["FLOPS"] = benchmark::Counter(flops * batch * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["MFLOP_per_sample"] = flops / 1e6;
}
BENCHMARK_CAPTURE(BM_StaticModel, hgcn_A, std::string("hgcn_A_tacpos.pbtxt"))->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_StaticModel, hgcn_D, std::string("hgcn_D_tacpos.pbtxt"))->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_StaticModel, gcn, std::string("gcn_tacpos.pbtxt"))->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_StaticModel, fnn, std::string("fnn_tacpos.pbtxt"))->Arg(1)->Arg(16)->Unit(benchmark::kMillisecond);
// HGCN A with its fully connected weights (fc1: 16.6 MB in f32) in bf16 and int8.
BENCHMARK_CAPTURE(BM_StaticModel, hgcn_A_f32_again, std::string("hgcn_A_tacpos.pbtxt"), plan::WeightPrecision::kF32)->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_StaticModel, hgcn_A_bf16, std::string("hgcn_A_tacpos.pbtxt"), plan::WeightPrecision::kBf16)->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_StaticModel, hgcn_A_int8, std::string("hgcn_A_tacpos.pbtxt"), plan::WeightPrecision::kInt8)->Arg(1)->Arg(16)->Unit(benchmark::kMicrosecond);

// One graph conv like HGCN's fourth (28 -> 112, pool 4) at batch 16, per form and hypergraph.
void BM_GraphConvForm(benchmark::State& state, const std::string& config, std::optional<ir::PropagationForm> form,
                      bool reference) {
  const executor::Executor* exec = StaticModel("hgcn_" + config + "_tacpos.pbtxt", form);
  if (!exec) return state.SkipWithError("cannot compile");
  const plan::StaticGraphConvOp* conv = nullptr;
  for (const plan::Step& step : exec->plan().steps) {
    if (step.name == "hconv4") conv = &std::get<plan::StaticGraphConvOp>(step.op);
  }
  const uint32_t batch = 16;
  const std::vector<float> x = Uniform(size_t{batch} * conv->nodes * conv->in_channels, 0.f, 1.f, 3);
  std::vector<float> out(size_t{batch} * conv->nodes * conv->out_features());
  std::vector<float> scratch(kernels::StaticGraphConvScratchSize(*conv));
  for (auto _ : state) {
    if (reference) {
      kernels::reference::StaticGraphConv(*conv, x.data(), batch, out.data());
    } else {
      kernels::StaticGraphConv(*conv, x.data(), batch, out.data(), scratch.data());
    }
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["operator_nonzeros"] = static_cast<double>(conv->operator_entries());
  state.SetItemsProcessed(state.iterations() * batch);
}
#define TAXEL_FORMS(config)                                                                                  \
  BENCHMARK_CAPTURE(BM_GraphConvForm, config##_factored, std::string(#config), ir::PropagationForm::kFactored, \
                    false)->Unit(benchmark::kMicrosecond);                                                   \
  BENCHMARK_CAPTURE(BM_GraphConvForm, config##_sparse, std::string(#config), ir::PropagationForm::kSparse,     \
                    false)->Unit(benchmark::kMicrosecond);                                                   \
  BENCHMARK_CAPTURE(BM_GraphConvForm, config##_dense, std::string(#config), ir::PropagationForm::kDense, false) \
      ->Unit(benchmark::kMicrosecond);
TAXEL_FORMS(A)
TAXEL_FORMS(B)
TAXEL_FORMS(C)
TAXEL_FORMS(D)
TAXEL_FORMS(E)
BENCHMARK_CAPTURE(BM_GraphConvForm, A_reference, std::string("A"), ir::PropagationForm::kFactored, true)
    ->Unit(benchmark::kMillisecond);

// The machine's single-thread GEMM rate (Eigen), for a large square product and for fc1's shape at
// batch 16 ([16 x 2704] x [2704 x 1536]).
void BM_GemmThroughput(benchmark::State& state) {
  const Eigen::Index m = state.range(0), k = state.range(1), n = state.range(2);
  using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Matrix a = Matrix::Random(m, k), b = Matrix::Random(n, k), c(m, n);
  for (auto _ : state) {
    c.noalias() = a * b.transpose();
    benchmark::DoNotOptimize(c.data());
  }
  state.counters["FLOPS"] = benchmark::Counter(2.0 * m * k * n * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_GemmThroughput)->Args({512, 512, 512})->Args({16, 2704, 1536})->Args({6144, 28, 112})->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace taxel::bench
