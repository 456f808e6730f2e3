#include <algorithm>
#include <cmath>
#include <thread>

#include "executor/executor.h"
#include "executor/kernels.h"
#include "executor/low_precision_kernels.h"
#include "executor/static_kernels.h"
#include "support/overloaded.h"
#include "support/tensor_io.h"

namespace taxel::executor {
namespace {

size_t ScratchFloats(const plan::Step& step, const kernels::PackedWeights& packed, uint32_t capacity) {
  if (const auto* conv = std::get_if<plan::StaticGraphConvOp>(&step.op)) {
    return kernels::StaticGraphConvScratchSize(*conv);
  }
  if (const auto* fc = std::get_if<plan::FullyConnectedOp>(&step.op)) {
    return fc->precision == plan::WeightPrecision::kF32 ? kernels::PackedFullyConnectedScratchSize(packed, capacity)
                                                        : kernels::LowPrecisionFullyConnectedScratchSize(*fc, capacity);
  }
  if (const auto* conv = std::get_if<plan::GraphConvOp>(&step.op)) return kernels::GraphConvScratchSize(*conv);
  return 0;
}

std::string InputShapeText(const plan::InputSpec& in) {
  return in.taxels != 0 ? "[batch, " + std::to_string(in.taxels) + ", " + std::to_string(in.channels) +
                              "] (batch, taxels, channels)"
                        : "[batch, " + std::to_string(in.features) + "] (batch, features)";
}

// Floats a session of `capacity` samples would allocate: its buffers and the largest scratch.
uint64_t SessionFloats(const plan::Plan& p, const PackedSteps& packed, uint32_t capacity, bool keep_all_values) {
  uint64_t buffers = 0, scratch = 0;
  for (size_t i = 0; i < p.steps.size(); ++i) {
    scratch = std::max<uint64_t>(scratch, ScratchFloats(p.steps[i], packed[i], capacity));
    if (keep_all_values) buffers += uint64_t{p.steps[i].out_width} * capacity;
  }
  if (!keep_all_values) for (uint32_t f : p.buffer_floats) buffers += uint64_t{f} * capacity;
  return buffers + scratch;
}

// A session larger than this is refused before anything is allocated (a hostile plan can name
// widths whose buffers would not fit in memory).
constexpr uint64_t kMaxSessionFloats = uint64_t{1} << 30;  // 4 GiB

Status CheckSessionSize(const plan::Plan& p, const PackedSteps& packed, uint32_t capacity, bool keep_all_values) {
  const uint64_t floats = SessionFloats(p, packed, capacity, keep_all_values);
  if (floats > kMaxSessionFloats) {
    return Status::Error("static session: " + std::to_string(capacity) + " samples of this plan need " +
                         std::to_string(floats * 4 >> 20) + " MiB of buffers and scratch, over the " +
                         std::to_string(kMaxSessionFloats * 4 >> 20) + " MiB limit");
  }
  return Status::Ok();
}

}  // namespace

StaticSession::StaticSession(std::shared_ptr<const plan::Plan> plan, std::shared_ptr<const PackedSteps> packed,
                             uint32_t capacity, bool keep_all_values)
    : plan_(std::move(plan)), packed_(std::move(packed)), capacity_(capacity) {
  const plan::Plan& p = *plan_;
  size_t scratch = 0, max_operands = 0;
  for (size_t i = 0; i < p.steps.size(); ++i) {
    scratch = std::max(scratch, ScratchFloats(p.steps[i], (*packed_)[i], capacity));
    max_operands = std::max(max_operands, p.steps[i].operands.size());
  }
  std::vector<size_t> offsets;
  size_t total = 0;
  if (keep_all_values) {
    for (const plan::Step& step : p.steps) offsets.push_back(total), total += size_t{step.out_width} * capacity;
  } else {
    for (uint32_t floats : p.buffer_floats) offsets.push_back(total), total += size_t{floats} * capacity;
  }
  arena_.assign(total + scratch, 0.f);
  for (size_t i = 0; i < p.steps.size(); ++i) {
    step_out_.push_back(arena_.data() + offsets[keep_all_values ? i : p.steps[i].buffer]);
  }
  scratch_ = arena_.data() + total;
  input_views_.assign(p.inputs.size(), nullptr);
  operand_ptrs_.assign(max_operands, nullptr);
  operand_widths_.assign(max_operands, 0);
}

const float* StaticSession::value(uint32_t v) const {
  return v < input_views_.size() ? input_views_[v] : step_out_[v - input_views_.size()];
}

Status StaticSession::Run(const float* const* inputs, size_t num_inputs, uint32_t batch, float* scores) {
  if (num_inputs != plan_->inputs.size()) {
    return Status::Error("static session: expected " + std::to_string(plan_->inputs.size()) + " inputs, found " +
                         std::to_string(num_inputs));
  }
  if (batch == 0 || batch > capacity_) {
    return Status::Error("static session: expected a batch of 1.." + std::to_string(capacity_) +
                         " samples (the session's capacity), found " + std::to_string(batch));
  }
  for (size_t k = 0; k < num_inputs; ++k) {
    if (inputs[k] == nullptr) return Status::Error("static session: input " + std::to_string(k) + " is null");
  }
  RunUnchecked(inputs, batch, scores);
  return Status::Ok();
}

void StaticSession::RunUnchecked(const float* const* inputs, uint32_t batch, float* scores) {
  const plan::Plan& p = *plan_;
  std::copy(inputs, inputs + p.inputs.size(), input_views_.begin());
  for (size_t i = 0; i < p.steps.size(); ++i) {
    const plan::Step& step = p.steps[i];
    const float* x = value(step.operands[0]);
    float* out = step_out_[i];
    std::visit(Overloaded{
                   [&](const plan::StaticGraphConvOp& conv) { kernels::StaticGraphConv(conv, x, batch, out, scratch_); },
                   [&](const plan::FullyConnectedOp& fc) {
                     if (fc.precision == plan::WeightPrecision::kF32) {
                       kernels::PackedFullyConnected(fc, (*packed_)[i], x, batch, out, scratch_);
                     } else {
                       kernels::LowPrecisionFullyConnected(fc, x, batch, out, scratch_);
                     }
                   },
                   [&](const plan::ActivationOp& act) {
                     std::copy(x, x + size_t{batch} * step.in_width, out);
                     kernels::Activate(act.activation, out, size_t{batch} * step.in_width);
                   },
                   [&](const plan::FeatureMaxPoolOp& pool) {
                     kernels::FeatureMaxPool(x, size_t{batch} * step.in_width / pool.channels, pool.channels,
                                             pool.ratio, out);
                   },
                   [&](const plan::ConcatOp& concat) {
                     for (size_t k = 0; k < step.operands.size(); ++k) {
                       operand_ptrs_[k] = value(step.operands[k]);
                       operand_widths_[k] = p.ValueWidth(step.operands[k]);
                     }
                     kernels::Concat(operand_ptrs_.data(), operand_widths_.data(), step.operands.size(), concat.rows,
                                     batch, out);
                   },
                   [&](const plan::GraphConvOp& conv) {
                     // The spiking kernels, frame by frame: a frame is one time step of real values
                     // (CheckPlan admits no event columns or pooling here).
                     for (uint32_t b = 0; b < batch; ++b) {
                       const float* frame = x + size_t{b} * step.in_width;
                       float* frame_out = out + size_t{b} * step.out_width;
                       if (conv.strategy == plan::ConvStrategy::kHopsOnOutputs) {
                         kernels::GraphConvHopsOnOutputs(conv, frame, frame_out, scratch_);
                       } else {
                         kernels::GraphConvHopsOnInputs(conv, frame, frame_out, scratch_);
                       }
                     }
                   },
                   // CheckPlan admits no spiking-only op into a static plan.
                   [](const plan::TemporalMaxPoolOp&) {},
                   [](const plan::ChannelAffineOp&) {},
                   [](const plan::LifOp&) {},
                   [](const plan::LinearOp&) {},
                   [](const plan::SpikeRateOp&) {},
                   [](const plan::VotingOp&) {},
               },
               step.op);
  }
  const float* result = value(p.output);
  std::copy(result, result + size_t{batch} * p.num_outputs(), scores);
}

Expected<StaticSession> Executor::NewStaticSession(uint32_t capacity, bool keep_all_values) const {
  if (!plan_->is_static) return Status::Error("a static session needs a static plan; this plan is spiking");
  // The packed weights are blocked for batches of kStaticBlock; larger batches run block by block.
  if (capacity == 0 || capacity > kStaticBlock) {
    return Status::Error("static session: expected a capacity of 1.." + std::to_string(kStaticBlock) +
                         " samples, found " + std::to_string(capacity) + " (RunStatic takes any batch)");
  }
  TAXEL_RETURN_IF_ERROR(CheckSessionSize(*plan_, *packed_, capacity, keep_all_values));
  return StaticSession(plan_, packed_, capacity, keep_all_values);
}

Expected<uint32_t> Executor::CheckStaticInputs(const std::vector<InputView>& inputs, size_t* failed_input) const {
  const plan::Plan& p = *plan_;
  if (!p.is_static) return Status::Error("input: this plan is spiking; use RunBatch");
  if (inputs.size() != p.inputs.size()) {
    return Status::Error("inputs: expected " + std::to_string(p.inputs.size()) + " arrays, found " +
                         std::to_string(inputs.size()));
  }
  int64_t batch = -1;
  // One input's shape, batch and values; the caller learns which input failed.
  auto check = [&](size_t k) -> Status {
    const plan::InputSpec& in = p.inputs[k];
    std::vector<int64_t> want = in.taxels != 0 ? std::vector<int64_t>{in.taxels, in.channels}
                                               : std::vector<int64_t>{in.features};
    const std::vector<int64_t>& shape = inputs[k].shape;
    int64_t b = -1;
    if (shape == want) b = 1;
    if (shape.size() == want.size() + 1 && std::equal(want.begin(), want.end(), shape.begin() + 1)) b = shape[0];
    if (b < 1 || b > (int64_t{1} << 24)) {
      return Status::Error("input '" + in.name + "': expected shape " + InputShapeText(in) + ", found " +
                           ShapeToString(shape));
    }
    if (batch >= 0 && b != batch) {
      return Status::Error("input '" + in.name + "': expected a batch of " + std::to_string(batch) +
                           " (as input '" + p.inputs[0].name + "'), found " + std::to_string(b));
    }
    batch = b;
    if (inputs[k].data == nullptr) return Status::Error("input '" + in.name + "': no data");
    const size_t n = static_cast<size_t>(b) * in.width();
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(inputs[k].data[i])) {
        const size_t s = i / in.width(), r = i % in.width();
        return Status::Error("input '" + in.name + "': expected finite values, found " +
                             std::to_string(inputs[k].data[i]) + " at sample " + std::to_string(s) +
                             (in.taxels != 0 ? ", taxel " + std::to_string(r / in.channels) + ", channel " +
                                                   std::to_string(r % in.channels)
                                             : ", feature " + std::to_string(r)));
      }
    }
    return Status::Ok();
  };
  for (size_t k = 0; k < inputs.size(); ++k) {
    if (Status s = check(k); !s.ok()) {
      if (failed_input) *failed_input = k;
      return s;
    }
  }
  return static_cast<uint32_t>(batch);
}

Expected<BatchResult> Executor::RunStatic(const std::vector<InputView>& inputs, const BatchOptions& options) const {
  TAXEL_ASSIGN_OR_RETURN(const uint32_t batch, CheckStaticInputs(inputs));
  if (options.threads < 1 || options.threads > 256) {
    return Status::Error("threads: expected 1..256, found " + std::to_string(options.threads));
  }
  const plan::Plan& p = *plan_;
  TAXEL_RETURN_IF_ERROR(CheckSessionSize(p, *packed_, std::min(batch, kStaticBlock), options.trace));
  if (options.trace) {
    uint64_t floats = 0;
    for (const plan::Step& step : p.steps) floats += uint64_t{step.out_width} * batch;
    if (floats > kMaxSessionFloats) {
      return Status::Error("trace: " + std::to_string(batch) + " samples of every step's output need " +
                           std::to_string(floats * 4 >> 20) + " MiB, over the " +
                           std::to_string(kMaxSessionFloats * 4 >> 20) + " MiB limit; trace fewer samples");
    }
  }
  if (uint64_t{batch} * p.num_outputs() > kMaxSessionFloats) {
    return Status::Error("inputs: " + std::to_string(batch) + " samples of " + std::to_string(p.num_outputs()) +
                         " outputs are over the " + std::to_string(kMaxSessionFloats) + "-score limit; run fewer at a time");
  }
  BatchResult result;
  result.batch = batch;
  result.num_outputs = p.num_outputs();
  result.scores.assign(size_t{batch} * result.num_outputs, 0.f);
  if (options.trace) {
    for (const plan::Step& step : p.steps) {
      StepTrace t;
      t.name = step.name;
      t.width = step.out_width;
      t.first_output.assign(size_t{batch} * t.width, 0.f);
      result.trace.push_back(std::move(t));
    }
  }
  const uint32_t blocks = (batch + kStaticBlock - 1) / kStaticBlock;
  // Each thread holds its own session: as many as fit in the session budget together.
  const uint64_t per_session = std::max<uint64_t>(1, SessionFloats(p, *packed_, std::min(batch, kStaticBlock), options.trace));
  const uint32_t affordable = static_cast<uint32_t>(std::max<uint64_t>(1, kMaxSessionFloats / per_session));
  const uint32_t threads = std::min({static_cast<uint32_t>(options.threads), blocks, affordable});
  auto run_blocks = [&](uint32_t first, uint32_t last) {
    StaticSession session(plan_, packed_, std::min(batch, kStaticBlock), options.trace);
    std::vector<const float*> views(inputs.size());
    for (uint32_t block = first; block < last; ++block) {
      const uint32_t begin = block * kStaticBlock, count = std::min(kStaticBlock, batch - begin);
      for (size_t k = 0; k < inputs.size(); ++k) views[k] = inputs[k].data + size_t{begin} * p.inputs[k].width();
      session.RunUnchecked(views.data(), count, result.scores.data() + size_t{begin} * result.num_outputs);
      for (size_t s = 0; s < result.trace.size(); ++s) {
        StepTrace& t = result.trace[s];
        const float* v = session.value(static_cast<uint32_t>(p.inputs.size() + s));
        std::copy(v, v + size_t{count} * t.width, t.first_output.begin() + static_cast<long>(size_t{begin} * t.width));
      }
    }
  };
  std::vector<std::thread> workers;
  for (uint32_t w = 1; w < threads; ++w) {
    workers.emplace_back(run_blocks, blocks * w / threads, blocks * (w + 1) / threads);
  }
  run_blocks(0, blocks / threads);
  for (std::thread& t : workers) t.join();
  result.predictions.resize(batch);
  result.labels.resize(size_t{batch} * result.num_outputs);
  for (uint32_t b = 0; b < batch; ++b) {
    const float* s = result.scores.data() + size_t{b} * result.num_outputs;
    result.predictions[b] = static_cast<uint32_t>(std::max_element(s, s + result.num_outputs) - s);
    for (uint32_t o = 0; o < result.num_outputs; ++o) result.labels[size_t{b} * result.num_outputs + o] = s[o] > 0.5f;
  }
  return result;
}

}  // namespace taxel::executor
