// Scale benchmarks on synthetic skins of 10^3 .. 10^6 taxels (bench/synthetic_skin.h): compile
// time (graph rule, operators, lowering) and one streamed time bin, with the work normalized by
// the operator's nonzeros x channels, which the run time should follow (not taxels^2).
#include <benchmark/benchmark.h>

#include <memory>
#include <tuple>

#include "bench/synthetic_skin.h"
#include "compiler/pipeline.h"
#include "executor/executor.h"

namespace taxel::bench {
namespace {

const plan::GraphConvOp& FirstConv(const plan::Plan& plan) {
  for (const plan::Step& step : plan.steps) {
    if (const auto* conv = std::get_if<plan::GraphConvOp>(&step.op)) return *conv;
  }
  static const plan::GraphConvOp none;
  return none;
}

template <class T>
double Bytes(const std::vector<T>& v) {
  return static_cast<double>(v.size() * sizeof(T));
}

// What the plan holds: weights, operators (with their indices) and tables.
double PlanBytes(const plan::Plan& plan) {
  double bytes = 0;
  for (const plan::Step& step : plan.steps) {
    if (const auto* conv = std::get_if<plan::GraphConvOp>(&step.op)) {
      const plan::CsrMatrix& p = conv->propagation;
      bytes += Bytes(p.row_begin) + Bytes(p.column) + Bytes(p.value) + Bytes(conv->hop_weights) +
               Bytes(conv->hop_columns) + Bytes(conv->bias) + Bytes(conv->event_columns);
    } else if (const auto* linear = std::get_if<plan::LinearOp>(&step.op)) {
      bytes += Bytes(linear->weight_by_input) + Bytes(linear->bias);
    } else if (const auto* affine = std::get_if<plan::ChannelAffineOp>(&step.op)) {
      bytes += Bytes(affine->scale) + Bytes(affine->shift);
    }
  }
  return bytes;
}

void SetPlanCounters(benchmark::State& state, const SyntheticSkin& skin, const plan::Plan& plan) {
  const double nnz = static_cast<double>(FirstConv(plan).propagation.column.size());
  state.counters["taxels"] = skin.taxels;
  state.counters["nnz"] = nnz;  // P's nonzeros (the first conv's operator)
  state.counters["nnz_x_ch"] = nnz * skin.channels;
  state.counters["weight_MB"] = PlanBytes(plan) / 1e6;
}

// Materialize (the knn rule's k-d tree, for kKnn) + normalize + lower: CompileModel on the model
// as a file would give it. Made anew each iteration, outside the timing.
void BM_ScaleCompile(benchmark::State& state, SkinGraph graph) {
  SyntheticSkin skin;
  skin.graph = graph;
  skin.taxels = static_cast<uint32_t>(state.range(0));
  skin.channels = 16;  // what 10^6 taxels allow (2^24 values per step)
  plan::Plan last;
  for (auto _ : state) {
    state.PauseTiming();
    ir::Model model = MakeSyntheticSkinModel(skin);
    state.ResumeTiming();
    auto compiled = compiler::CompileModel(std::move(model), {});
    if (!compiled.ok()) {
      state.SkipWithError(compiled.status().message().c_str());
      return;
    }
    state.PauseTiming();
    last = std::move(compiled->plan);
    state.ResumeTiming();
  }
  SetPlanCounters(state, skin, last);
}

// One compiled skin and its events, kept between the runs Google Benchmark makes of one
// configuration (it calls the function again to settle the iteration count): one at a time.
struct CompiledSkin {
  SyntheticSkin skin;
  std::unique_ptr<executor::Executor> exec;
  std::vector<float> bins;  // [T][taxels * 2]
  std::string error;
};
const CompiledSkin& Compiled(const SyntheticSkin& skin) {
  static std::unique_ptr<CompiledSkin> cached;
  const auto key = [](const SyntheticSkin& s) { return std::tuple(s.graph, s.taxels, s.channels); };
  if (cached && key(cached->skin) == key(skin)) return *cached;
  cached.reset();  // free the previous plan first: at 10^5 taxels both would not be small
  auto next = std::make_unique<CompiledSkin>();
  next->skin = skin;
  auto compiled = compiler::CompileModel(MakeSyntheticSkinModel(skin), {});
  if (compiled.ok()) {
    auto exec = executor::Executor::Create(std::move(compiled->plan));
    if (exec.ok()) {
      next->exec = std::make_unique<executor::Executor>(std::move(exec).value());
    } else {
      next->error = exec.status().message();
    }
  } else {
    next->error = compiled.status().message();
  }
  next->bins = MakeSyntheticEvents(skin);
  cached = std::move(next);
  return *cached;
}

// One Stream::Push of a time bin, cycling through the sample's bins (the stream is reset,
// untimed, at the end of the sample).
void BM_ScaleStep(benchmark::State& state, SkinGraph graph) {
  SyntheticSkin skin;
  skin.graph = graph;
  skin.taxels = static_cast<uint32_t>(state.range(0));
  skin.channels = static_cast<uint32_t>(state.range(1));
  const CompiledSkin& compiled = Compiled(skin);
  if (!compiled.exec) {
    state.SkipWithError(compiled.error.c_str());
    return;
  }
  const uint32_t width = compiled.exec->plan().inputs[0].width();
  executor::Stream stream = compiled.exec->NewStream();
  uint32_t t = 0;
  for (auto _ : state) {
    if (t == skin.time_bins) {
      state.PauseTiming();
      stream.Reset();
      t = 0;
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(stream.Push(compiled.bins.data() + size_t{t++} * width, width));
  }
  SetPlanCounters(state, skin, compiled.exec->plan());
  state.counters["state_MB"] = static_cast<double>(stream.state_bytes()) / 1e6;  // all a stream allocates
  // Seconds per (nonzero x channel) of one step: flat from 10^3 to 10^5 taxels if the step is
  // linear in the operator's size.
  state.counters["s_per_nnz_x_ch"] = benchmark::Counter(state.counters["nnz_x_ch"],
                                                        benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
}

// Large skins get few iterations, so that a whole taxel_bench run stays within minutes.
int64_t IterationsFor(int64_t taxels, int64_t small, int64_t medium, int64_t large, int64_t huge) {
  return taxels >= 1000000 ? huge : taxels >= 100000 ? large : taxels >= 10000 ? medium : small;
}

const int kRegistered = [] {
  for (SkinGraph graph : {SkinGraph::kKnn, SkinGraph::kPatchGrid}) {
    for (int64_t n : {1000, 10000, 100000, 1000000}) {
      benchmark::RegisterBenchmark((std::string("BM_ScaleCompile/") + SkinGraphName(graph)).c_str(),
                                   BM_ScaleCompile, graph)
          ->Arg(n)
          ->Iterations(IterationsFor(n, 3, 3, 1, 1))
          ->Unit(benchmark::kMillisecond);
      for (int64_t channels : {16, 64}) {
        // The plan checker's step width, 2^24 values (ir::kMaxStepValues), holds 10^6 taxels x 16.
        if (n * channels > (int64_t{1} << 24)) continue;
        benchmark::RegisterBenchmark((std::string("BM_ScaleStep/") + SkinGraphName(graph)).c_str(),
                                     BM_ScaleStep, graph)
            ->Args({n, channels})
            ->Iterations(IterationsFor(n, 2000, 500, 100, 20))
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
  return 0;
}();

}  // namespace
}  // namespace taxel::bench
