// One benchmark per kernel, each beside its plain reference version on the same real inputs,
// so the ratio comes from one run on one (noisy) machine.
#include <benchmark/benchmark.h>

#include "bench/bench_inputs.h"
#include "executor/kernels.h"

namespace taxel::bench {
namespace {

using testing::kSgnetObjects;

// The TactileSGNet conv op compiled with a given evaluation order.
std::optional<plan::GraphConvOp> ConvOp(std::optional<ir::ConvOrder> order) {
  compiler::CompileOptions options;
  options.force_conv_order = order;
  auto compiled = Compile(kSgnetObjects, options);
  if (!compiled) return std::nullopt;
  return std::get<plan::GraphConvOp>(compiled->plan.steps[0].op);
}

// Time bins of the first test samples, time-major, each [taxels*channels].
const std::vector<float>& RealBins() {
  static const std::vector<float> bins = [] {
    std::vector<float> all;
    const testing::EvTouchSplit& split = ObjectsTestSplit();
    for (size_t s = 0; s < 16 && !split.shape.empty(); ++s) {
      std::vector<float> one = TimeMajor(split, s);
      all.insert(all.end(), one.begin(), one.end());
    }
    return all;
  }();
  return bins;
}

enum class ConvKernel { kReference, kHopsOnInputs, kHopsOnInputsEvents, kHopsOnOutputs, kEventColumns };

void BM_GraphConv(benchmark::State& state, ConvKernel kernel) {
  const auto order = kernel == ConvKernel::kEventColumns ? std::optional(ir::ConvOrder::kEventColumns)
                                                        : std::optional(ir::ConvOrder::kHopsOnInputs);
  const auto op = ConvOp(order);
  const std::vector<float>& bins = RealBins();
  TAXEL_BENCH_NEEDS(op && !bins.empty(), "golden case or EvTouch data missing");
  const uint32_t width = op->nodes * op->in_channels;
  const size_t num_bins = bins.size() / width;
  std::vector<float> out(op->nodes * op->out_channels), scratch(kernels::GraphConvScratchSize(*op));
  std::vector<uint32_t> active(width);
  size_t t = 0;
  for (auto _ : state) {
    const float* x = bins.data() + (t++ % num_bins) * width;
    switch (kernel) {
      case ConvKernel::kReference: kernels::reference::GraphConv(*op, x, out.data()); break;
      case ConvKernel::kHopsOnInputs: kernels::GraphConvHopsOnInputs(*op, x, out.data(), scratch.data()); break;
      case ConvKernel::kHopsOnInputsEvents: {
        const uint32_t n = kernels::GatherActive(x, width, active.data());
        kernels::GraphConvHopsOnInputsEvents(*op, active.data(), n, out.data(), scratch.data());
        break;
      }
      case ConvKernel::kHopsOnOutputs: kernels::GraphConvHopsOnOutputs(*op, x, out.data(), scratch.data()); break;
      case ConvKernel::kEventColumns: {
        const uint32_t n = kernels::GatherActive(x, width, active.data());
        kernels::GraphConvEventColumns(*op, active.data(), n, out.data());
        break;
      }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());  // items = time steps
}
BENCHMARK_CAPTURE(BM_GraphConv, reference, ConvKernel::kReference);
BENCHMARK_CAPTURE(BM_GraphConv, hops_on_inputs, ConvKernel::kHopsOnInputs);
BENCHMARK_CAPTURE(BM_GraphConv, hops_on_inputs_events, ConvKernel::kHopsOnInputsEvents);
BENCHMARK_CAPTURE(BM_GraphConv, hops_on_outputs, ConvKernel::kHopsOnOutputs);
BENCHMARK_CAPTURE(BM_GraphConv, event_columns, ConvKernel::kEventColumns);

// Conv currents and fc1 inputs as the model really produces them on real data.
struct LayerInputs {
  std::vector<std::vector<float>> conv_currents;      // per time step, [39*64]
  std::vector<std::vector<uint32_t>> conv_spikes;      // active indices per time step
  std::optional<plan::LinearOp> fc1;
};

const LayerInputs& RecordedLayers() {
  static const LayerInputs layers = [] {
    LayerInputs rec;
    auto exec = MakeExecutor(kSgnetObjects);
    const testing::EvTouchSplit& split = ObjectsTestSplit();
    if (!exec || split.shape.empty()) return rec;
    rec.fc1 = std::get<plan::LinearOp>(exec->plan().steps[2].op);
    executor::Stream stream = exec->NewStream();
    const uint32_t width = exec->plan().inputs[0].width();
    for (size_t s = 0; s < 4; ++s) {
      const std::vector<float> bins = TimeMajor(split, s);
      stream.Reset();
      for (size_t t = 0; t < bins.size() / width; ++t) {
        (void)stream.Push(bins.data() + t * width, width);
        rec.conv_currents.push_back(stream.step_output(0));
        const std::vector<float>& spikes = stream.step_output(1);
        std::vector<uint32_t> active;
        for (uint32_t i = 0; i < spikes.size(); ++i) if (spikes[i] != 0.f) active.push_back(i);
        rec.conv_spikes.push_back(std::move(active));
      }
    }
    return rec;
  }();
  return layers;
}

void BM_Lif(benchmark::State& state, bool reference) {
  const LayerInputs& rec = RecordedLayers();
  TAXEL_BENCH_NEEDS(!rec.conv_currents.empty(), "golden case or EvTouch data missing");
  const plan::LifOp op{0.2f, 0.5f, plan::LifReset::kToZero};
  const uint32_t n = static_cast<uint32_t>(rec.conv_currents[0].size());
  std::vector<float> membrane(n, 0.f), spikes(n, 0.f);
  std::vector<uint32_t> active(n);
  size_t t = 0;
  for (auto _ : state) {
    const float* current = rec.conv_currents[t++ % rec.conv_currents.size()].data();
    if (reference) {
      kernels::reference::LifStep(op, current, n, membrane.data(), spikes.data());
      benchmark::DoNotOptimize(kernels::GatherActive(spikes.data(), n, active.data()));
    } else {
      benchmark::DoNotOptimize(kernels::LifStep(op, current, n, membrane.data(), spikes.data(), active.data()));
    }
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);  // items = neuron updates
}
BENCHMARK_CAPTURE(BM_Lif, reference, true);
BENCHMARK_CAPTURE(BM_Lif, optimized, false);

enum class LinearKernel { kReference, kDenseSkipZeros, kEventRows };

void BM_LinearFc1(benchmark::State& state, LinearKernel kernel) {
  const LayerInputs& rec = RecordedLayers();
  TAXEL_BENCH_NEEDS(rec.fc1 && !rec.conv_spikes.empty(), "golden case or EvTouch data missing");
  const plan::LinearOp& op = *rec.fc1;
  std::vector<float> x(op.in_features), y(op.out_features);
  size_t t = 0, synapses = 0;
  for (auto _ : state) {
    const std::vector<uint32_t>& active = rec.conv_spikes[t++ % rec.conv_spikes.size()];
    synapses += active.size() * op.out_features;
    if (kernel == LinearKernel::kEventRows) {
      std::copy(op.bias.begin(), op.bias.end(), y.begin());
      kernels::AddRows(op.weight_by_input.data(), op.out_features, active.data(),
                       static_cast<uint32_t>(active.size()), y.data());
    } else {
      state.PauseTiming();
      std::fill(x.begin(), x.end(), 0.f);
      for (uint32_t a : active) x[a] = 1.f;
      state.ResumeTiming();
      if (kernel == LinearKernel::kReference) kernels::reference::Linear(op, x.data(), y.data());
      else kernels::LinearDense(op, x.data(), y.data());
    }
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["synaptic_ops_per_step"] = benchmark::Counter(static_cast<double>(synapses) / state.iterations());
}
BENCHMARK_CAPTURE(BM_LinearFc1, reference_dense, LinearKernel::kReference);
BENCHMARK_CAPTURE(BM_LinearFc1, dense_skip_zeros, LinearKernel::kDenseSkipZeros);
BENCHMARK_CAPTURE(BM_LinearFc1, event_rows, LinearKernel::kEventRows);

}  // namespace
}  // namespace taxel::bench

namespace taxel::bench {
namespace {

// Listing the spikes of the conv layer (2496 neurons, real spike patterns): the bit-mask kernel
// against the plain loop it replaced.
void BM_GatherActive(benchmark::State& state, bool plain_loop) {
  const LayerInputs& rec = RecordedLayers();
  TAXEL_BENCH_NEEDS(!rec.conv_spikes.empty(), "golden case or EvTouch data missing");
  const uint32_t n = static_cast<uint32_t>(rec.conv_currents[0].size());
  std::vector<std::vector<float>> patterns;
  for (size_t t = 0; t < std::min<size_t>(rec.conv_spikes.size(), 256); ++t) {
    std::vector<float> x(n, 0.f);
    for (uint32_t a : rec.conv_spikes[t]) x[a] = 1.f;
    patterns.push_back(std::move(x));
  }
  std::vector<uint32_t> active(n);
  size_t t = 0;
  for (auto _ : state) {
    const float* x = patterns[t++ % patterns.size()].data();
    uint32_t count = 0;
    if (plain_loop) {
      for (uint32_t i = 0; i < n; ++i) {
        if (x[i] != 0.f) active[count++] = i;
      }
    } else {
      count = kernels::GatherActive(x, n, active.data());
    }
    benchmark::DoNotOptimize(count);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK_CAPTURE(BM_GatherActive, plain_loop, true);
BENCHMARK_CAPTURE(BM_GatherActive, bit_mask, false);

// Inference-time batch norm as a per-channel affine map (used when folding is switched off).
void BM_ChannelAffine(benchmark::State& state) {
  const LayerInputs& rec = RecordedLayers();
  TAXEL_BENCH_NEEDS(!rec.conv_currents.empty(), "golden case or EvTouch data missing");
  plan::ChannelAffineOp op;
  op.channels = 64;
  op.scale.assign(64, 0.75f);
  op.shift.assign(64, -0.125f);
  const uint32_t n = static_cast<uint32_t>(rec.conv_currents[0].size());
  std::vector<float> out(n);
  size_t t = 0;
  for (auto _ : state) {
    kernels::ChannelAffine(op, rec.conv_currents[t++ % rec.conv_currents.size()].data(), n, out.data());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_ChannelAffine);

}  // namespace
}  // namespace taxel::bench
