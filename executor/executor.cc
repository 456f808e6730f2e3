#include "executor/executor.h"

#include <algorithm>
#include <atomic>
#include <thread>

#include "executor/static_kernels.h"
#include "plan/plan_io.h"
#include "support/tensor_io.h"

namespace taxel::executor {
namespace {

// Branch-free so that it vectorizes: the check runs over every value of a batch.
bool AllZeroOrOne(const float* x, size_t n) {
  int bad = 0;
  for (size_t i = 0; i < n; ++i) bad |= (x[i] != 0.f) & (x[i] != 1.f);
  return bad == 0;
}

// Runs samples with one stream, taking the next unclaimed sample from `next` until `end`;
// writes only those samples' slots of `result`.
void RunSamples(const Executor& executor, const float* input, std::atomic<size_t>& next, size_t end,
                BatchResult& result) {
  const plan::Plan& plan = executor.plan();
  const uint32_t width = plan.inputs[0].width(), t_bins = plan.inputs[0].time_bins;
  Stream stream = executor.NewStream();
  std::vector<float> bins(size_t{width} * t_bins);  // one sample, time-major
  std::vector<bool> seen(plan.steps.size());
  for (size_t b = next.fetch_add(1, std::memory_order_relaxed); b < end;
       b = next.fetch_add(1, std::memory_order_relaxed)) {
    const float* sample = input + b * width * t_bins;
    ToTimeMajor(sample, width, t_bins, bins.data());
    stream.Reset();
    std::fill(seen.begin(), seen.end(), false);
    for (uint32_t t = 0; t < t_bins; ++t) {
      // Inputs were checked for shape and values before the threads started.
      stream.PushUnchecked(bins.data() + size_t{t} * width);
      if (result.trace.empty()) continue;
      for (uint32_t s = 0; s < plan.steps.size(); ++s) {
        if (!stream.step_ran(s)) continue;
        StepTrace& trace = result.trace[s];
        const std::vector<float>& out = stream.step_output(s);
        if (!seen[s]) {
          seen[s] = true;
          std::copy(out.begin(), out.end(), trace.first_output.begin() + static_cast<long>(b * trace.width));
          if (trace.is_lif) {
            const std::vector<float>& mem = stream.step_membrane(s);
            std::copy(mem.begin(), mem.end(), trace.first_membrane.begin() + static_cast<long>(b * trace.width));
          }
        }
        if (trace.is_lif) {
          uint32_t* counts = trace.spike_counts.data() + b * trace.width;
          for (uint32_t k = 0; k < trace.width; ++k) counts[k] += out[k] != 0.f;
        }
      }
    }
    const std::vector<float>& scores = stream.scores();
    std::copy(scores.begin(), scores.end(), result.scores.begin() + static_cast<long>(b * result.num_outputs));
    result.predictions[b] = stream.predicted_class();
  }
}

}  // namespace

void ToTimeMajor(const float* sample, uint32_t width, uint32_t time_bins, float* bins) {
  for (uint32_t i = 0; i < width; ++i) {
    for (uint32_t t = 0; t < time_bins; ++t) bins[size_t{t} * width + i] = sample[size_t{i} * time_bins + t];
  }
}

Expected<Executor> Executor::Create(plan::Plan plan, const std::string& name) {
  TAXEL_RETURN_IF_ERROR(plan::CheckPlan(plan, name));
  if (!plan.is_static) return Executor(std::make_shared<const plan::Plan>(std::move(plan)));
  auto packed = std::make_shared<PackedSteps>(plan.steps.size());
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    auto* fc = std::get_if<plan::FullyConnectedOp>(&plan.steps[i].op);
    if (fc && fc->precision == plan::WeightPrecision::kF32) {  // bf16 and int8 weights are read as stored
      (*packed)[i] = kernels::PackWeights(fc->weight.data(), fc->out_features, fc->in_features, kStaticBlock,
                                          /*release_source=*/true);
      std::vector<float>().swap(fc->weight);  // held once: packed
    }
  }
  return Executor(std::make_shared<const plan::Plan>(std::move(plan)), std::move(packed));
}

Expected<Executor> Executor::Load(const std::string& path) {
  auto plan = plan::ReadPlanFile(path);
  if (!plan.ok()) return plan.status();
  return Create(std::move(plan).value(), path);
}

Stream Executor::NewStream() const {
  Stream stream(plan_);
  stream.Reset();
  return stream;
}

Status Executor::CheckInputShape(const std::vector<int64_t>& shape) const {
  const plan::InputSpec& in = plan_->inputs[0];
  const std::vector<int64_t> want = {in.taxels, in.channels, in.time_bins};
  if (shape == want) return Status::Ok();  // one sample
  const bool samples_fit = shape.size() == 4 && std::equal(shape.begin() + 1, shape.end(), want.begin());
  if (samples_fit && shape[0] >= 1) return Status::Ok();
  if (samples_fit) {
    return Status::Error("input: expected at least one sample, found shape " + ShapeToString(shape));
  }
  return Status::Error("input: expected shape [batch, " + std::to_string(in.taxels) + ", " +
                       std::to_string(in.channels) + ", " + std::to_string(in.time_bins) +
                       "] (batch, taxels, channels, time bins), found " + ShapeToString(shape));
}

Expected<BatchResult> Executor::RunBatch(const float* input, const std::vector<int64_t>& shape,
                                         const BatchOptions& options) const {
  TAXEL_RETURN_IF_ERROR(CheckInputShape(shape));
  const plan::InputSpec& in = plan_->inputs[0];
  const size_t batch = shape.size() == 3 ? 1 : static_cast<size_t>(shape[0]);
  const size_t per_sample = size_t{in.width()} * in.time_bins;
  if (in.binary && !AllZeroOrOne(input, batch * per_sample)) {
    for (size_t k = 0; k < batch * per_sample; ++k) {
      if (input[k] != 0.f && input[k] != 1.f) {
        const size_t b = k / per_sample, r = k % per_sample;
        return Status::Error("input: the model takes binary spikes, found " + std::to_string(input[k]) +
                             " at sample " + std::to_string(b) + ", taxel " +
                             std::to_string(r / (size_t{in.channels} * in.time_bins)) + ", channel " +
                             std::to_string(r / in.time_bins % in.channels) + ", time bin " +
                             std::to_string(r % in.time_bins));
      }
    }
  }
  if (options.threads < 1 || options.threads > 256) {
    return Status::Error("threads: expected 1..256, found " + std::to_string(options.threads));
  }
  BatchResult result;
  result.batch = static_cast<uint32_t>(batch);
  result.num_outputs = plan_->num_outputs();
  result.scores.assign(batch * result.num_outputs, 0.f);
  result.predictions.assign(batch, 0);
  if (options.trace) {
    for (const plan::Step& step : plan_->steps) {
      StepTrace t;
      t.name = step.name;
      t.width = step.out_width;
      t.is_lif = std::holds_alternative<plan::LifOp>(step.op);
      t.first_output.assign(batch * t.width, 0.f);
      if (t.is_lif) {
        t.spike_counts.assign(batch * t.width, 0);
        t.first_membrane.assign(batch * t.width, 0.f);
      }
      result.trace.push_back(std::move(t));
    }
  }
  // Threads take samples one at a time, so that a thread given the busier samples does not
  // hold the others up. Every sample runs from a reset stream the same way whichever thread
  // takes it, so results do not depend on the thread count.
  const size_t threads = std::min<size_t>(static_cast<size_t>(options.threads), batch);
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  for (size_t w = 1; w < threads; ++w) {
    workers.emplace_back([&] { RunSamples(*this, input, next, batch, result); });
  }
  RunSamples(*this, input, next, batch, result);
  for (std::thread& t : workers) t.join();
  return result;
}

}  // namespace taxel::executor
