// The operation-count floor of a spiking sample. BM_SynapticFloor replays the event lists a
// trained model really produces on Ev-Objects test samples through a kernel that does only the
// adds an event-driven evaluation cannot avoid: each input event of a TAGConv adds the folded
// operator's out_channels-wide block for every taxel it reaches within K hops, and each spike
// into a linear layer adds that input's row. No bias, no LIF, no lists, no zeroing. Its time per
// sample against BM_TrainedSample's says how far the executor is from the arithmetic itself.
#include <benchmark/benchmark.h>

#include "bench/bench_inputs.h"
#include "executor/kernels.h"

namespace taxel::bench {
namespace {

constexpr size_t kSamples = 40;

// One synaptic step's operator as the floor kernel reads it.
struct SynapticStep {
  uint32_t out_width = 0;  // floats the step accumulates into
  uint32_t block = 0;      // floats one add touches (conv: out_channels; linear: out_features)
  // Conv: for input row r (taxel * in + channel), blocks[r] lists (output taxel, offset into
  // values) of the nonzero blocks of the folded operator's row. Linear: the weight rows.
  std::vector<std::vector<std::pair<uint32_t, size_t>>> blocks;
  std::vector<float> values;
  bool is_conv = false;
};

struct Floor {
  std::vector<SynapticStep> steps;
  // [sample][bin][synaptic step]: the input events of that step in that bin.
  std::vector<std::vector<std::vector<std::vector<uint32_t>>>> events;
  double ops_per_sample = 0;
};

// The event list of a binary value, as the executor builds it.
std::vector<uint32_t> Nonzeros(const float* x, uint32_t n) {
  std::vector<uint32_t> list(n);
  list.resize(kernels::GatherActive(x, n, list.data()));
  return list;
}

std::optional<Floor> RecordFloor(const char* model_file) {
  const testing::EvTouchSplit& split = ObjectsTestSplit();
  if (split.shape.empty()) return std::nullopt;
  // Event columns hold the folded operator; a separate pooling step exposes SGCN's pooled events.
  compiler::CompileOptions options;
  options.force_conv_order = ir::ConvOrder::kEventColumns;
  options.fuse_pool_into_conv = false;
  auto compiled = compiler::CompileModelFile(testing::ModelPath(model_file), options);
  if (!compiled.ok()) return std::nullopt;
  auto exec = executor::Executor::Create(std::move(compiled->plan), model_file);
  if (!exec.ok()) return std::nullopt;
  const plan::Plan& plan = exec->plan();
  Floor floor;
  std::vector<int> synaptic_index(plan.steps.size(), -1);
  for (size_t s = 0; s < plan.steps.size(); ++s) {
    SynapticStep step;
    if (const auto* conv = std::get_if<plan::GraphConvOp>(&plan.steps[s].op)) {
      const uint32_t n = conv->nodes, co = conv->out_channels, rows = n * conv->in_channels;
      step.is_conv = true;
      step.out_width = n * co;
      step.block = co;
      step.blocks.resize(rows);
      for (uint32_t r = 0; r < rows; ++r) {
        for (uint32_t i = 0; i < n; ++i) {
          const float* block = conv->event_columns.data() + size_t{r} * n * co + size_t{i} * co;
          if (std::all_of(block, block + co, [](float v) { return v == 0.f; })) continue;
          step.blocks[r].push_back({i, step.values.size()});
          step.values.insert(step.values.end(), block, block + co);
        }
      }
    } else if (const auto* linear = std::get_if<plan::LinearOp>(&plan.steps[s].op)) {
      step.out_width = step.block = linear->out_features;
      step.values = linear->weight_by_input;
    } else {
      continue;
    }
    synaptic_index[s] = static_cast<int>(floor.steps.size());
    floor.steps.push_back(std::move(step));
  }
  executor::Stream stream = exec->NewStream();
  const uint32_t width = plan.inputs[0].width();
  const size_t samples = std::min<size_t>(kSamples, static_cast<size_t>(split.shape[0]));
  double ops = 0;
  for (size_t b = 0; b < samples; ++b) {
    const std::vector<float> bins = TimeMajor(split, b);
    const size_t t_bins = bins.size() / width;
    stream.Reset();
    auto& sample_events = floor.events.emplace_back();
    for (size_t t = 0; t < t_bins; ++t) {
      const float* bin = bins.data() + t * width;
      stream.PushUnchecked(bin);
      auto& bin_events = sample_events.emplace_back(floor.steps.size());
      for (uint32_t s = 0; s < plan.steps.size(); ++s) {
        if (!stream.step_ran(s) || synaptic_index[s] < 0) continue;
        const uint32_t operand = plan.steps[s].operands[0];
        const std::vector<uint32_t> events =
            operand < plan.inputs.size()
                ? Nonzeros(bin, width)
                : Nonzeros(stream.step_output(plan.StepOf(operand)).data(), plan.ValueWidth(operand));
        const SynapticStep& step = floor.steps[synaptic_index[s]];
        for (uint32_t e : events) ops += static_cast<double>(step.is_conv ? step.blocks[e].size() * step.block : step.block);
        bin_events[synaptic_index[s]] = events;
      }
    }
  }
  floor.ops_per_sample = ops / static_cast<double>(samples);
  return floor;
}

void BM_SynapticFloor(benchmark::State& state, const char* model_file) {
  const std::optional<Floor> floor = RecordFloor(model_file);
  TAXEL_BENCH_NEEDS(floor.has_value(), "model or EvTouch data missing");
  std::vector<std::vector<float>> outs;
  for (const SynapticStep& step : floor->steps) outs.emplace_back(step.out_width, 0.f);
  size_t sample = 0;
  for (auto _ : state) {
    for (const auto& bin_events : floor->events[sample++ % floor->events.size()]) {
      for (size_t k = 0; k < floor->steps.size(); ++k) {
        const SynapticStep& step = floor->steps[k];
        const std::vector<uint32_t>& events = bin_events[k];
        float* out = outs[k].data();
        if (!step.is_conv) {
          kernels::AddRows(step.values.data(), step.block, events.data(), static_cast<uint32_t>(events.size()), out);
          continue;
        }
        for (uint32_t e : events) {
          for (auto [taxel, offset] : step.blocks[e]) {
            float* __restrict o = out + size_t{taxel} * step.block;
            const float* __restrict w = step.values.data() + offset;
            for (uint32_t c = 0; c < step.block; ++c) o[c] += w[c];
          }
        }
      }
    }
    benchmark::DoNotOptimize(outs);
  }
  state.SetItemsProcessed(state.iterations());  // items = samples
  state.counters["synaptic_ops_per_sample"] = floor->ops_per_sample;
  state.counters["ns_per_op"] = benchmark::Counter(floor->ops_per_sample * static_cast<double>(state.iterations()) * 1e-9,
                                                   benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK_CAPTURE(BM_SynapticFloor, tactile_sgnet, "tactile_sgnet_objects.pbtxt")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SynapticFloor, sgcn, "sgcn_objects.pbtxt")->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace taxel::bench
