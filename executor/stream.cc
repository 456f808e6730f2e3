#include <algorithm>
#include <string>

#include "executor/executor.h"
#include "executor/kernels.h"
#include "executor/low_precision_kernels.h"
#include "executor/static_kernels.h"
#include "support/overloaded.h"

namespace taxel::executor {
namespace {

// Appends one step of `width` values to a pooling ring buffer; when a pooled step is due
// (window filled, then every `stride` steps) writes the max over the window and returns true.
bool PushWindow(const float* x, uint32_t width, uint32_t window, uint32_t stride,
                std::vector<float>& ring, uint64_t& raw_steps, float* pooled) {
  std::copy(x, x + width, ring.begin() + static_cast<long>((raw_steps % window) * width));
  ++raw_steps;
  if (raw_steps < window || (raw_steps - window) % stride != 0) return false;
  std::copy(ring.begin(), ring.begin() + width, pooled);
  for (uint32_t w = 1; w < window; ++w) {
    const float* slot = ring.data() + size_t{w} * width;
    for (uint32_t i = 0; i < width; ++i) pooled[i] = std::max(pooled[i], slot[i]);
  }
  return true;
}

bool Pools(const plan::GraphConvOp& conv) { return conv.pool_window > 1 || conv.pool_stride > 1; }

}  // namespace

Stream::Stream(std::shared_ptr<const plan::Plan> plan) : plan_(std::move(plan)) {
  const plan::Plan& p = *plan_;
  input_active_.resize(p.inputs[0].width());
  states_.resize(p.steps.size());
  for (size_t i = 0; i < p.steps.size(); ++i) {
    const plan::Step& step = p.steps[i];
    StepState& s = states_[i];
    s.out.assign(step.out_width, 0.f);
    s.active.assign(step.out_width, 0);
    if (std::holds_alternative<plan::LifOp>(step.op)) s.membrane.assign(step.out_width, 0.f);
    if (const auto* pool = std::get_if<plan::TemporalMaxPoolOp>(&step.op)) {
      s.window.assign(size_t{pool->window} * step.in_width, 0.f);
    }
    if (const auto* conv = std::get_if<plan::GraphConvOp>(&step.op)) {
      if (Pools(*conv)) {
        s.window.assign(size_t{conv->pool_window} * step.in_width, 0.f);
        s.pooled.assign(step.in_width, 0.f);
        s.pooled_active.assign(step.in_width, 0);
      }
      s.scratch.assign(kernels::GraphConvScratchSize(*conv), 0.f);
    }
    if (const auto* conv = std::get_if<plan::StaticGraphConvOp>(&step.op)) {
      s.scratch.assign(kernels::StaticGraphConvScratchSize(*conv), 0.f);
    }
    if (const auto* linear = std::get_if<plan::LinearOp>(&step.op)) {
      if (linear->precision == plan::WeightPrecision::kInt8) s.int_sums.assign(linear->out_features, 0);
    }
    if (std::holds_alternative<plan::SpikeRateOp>(step.op)) {
      s.rate_sums.assign(step.out_width, 0.0);
      rate_step_ = i;
    }
  }
  scores_.assign(p.num_outputs(), 0.f);
  ran_.assign(p.steps.size(), 0);
  // The input's event list is needed unless every step reading it makes its own: a pooling step
  // lists the pooled events, a concat those of what it joined.
  bool events_read = false;
  size_t most_operands = 0;
  is_chain_ = true;
  for (size_t i = 0; i < p.steps.size(); ++i) {
    const plan::Step& step = p.steps[i];
    most_operands = std::max(most_operands, step.operands.size());
    is_chain_ = is_chain_ && step.operands.size() == 1 && step.operands[0] == i;
    if (std::holds_alternative<plan::ConcatOp>(step.op)) {
      for (uint32_t v : step.operands) states_[i].operand_widths.push_back(p.ValueWidth(v));
    }
    if (step.operands[0] != 0 || std::holds_alternative<plan::ConcatOp>(step.op)) continue;
    const auto* conv = std::get_if<plan::GraphConvOp>(&step.op);
    const bool pools = std::holds_alternative<plan::TemporalMaxPoolOp>(step.op) || (conv && Pools(*conv));
    events_read = events_read || !pools;
  }
  operand_ptrs_.resize(most_operands);
  gather_input_ = p.inputs[0].binary && events_read;
}

size_t Stream::state_bytes() const {
  size_t bytes = input_active_.size() * sizeof(uint32_t) + scores_.size() * sizeof(float);
  for (const StepState& s : states_) {
    bytes += (s.out.size() + s.membrane.size() + s.window.size() + s.pooled.size() + s.scratch.size()) * sizeof(float) +
             (s.active.size() + s.pooled_active.size()) * sizeof(uint32_t) + s.rate_sums.size() * sizeof(double) +
             s.int_sums.size() * sizeof(int32_t);
  }
  return bytes;
}

void Stream::Reset() {
  for (StepState& s : states_) {
    std::fill(s.out.begin(), s.out.end(), 0.f);
    std::fill(s.membrane.begin(), s.membrane.end(), 0.f);
    std::fill(s.rate_sums.begin(), s.rate_sums.end(), 0.0);
    s.raw_steps = 0;
    s.rate_steps = 0;
    s.active_count = 0;
  }
  std::fill(scores_.begin(), scores_.end(), 0.f);
  scores_fresh_ = true;
  bins_seen_ = 0;
  steps_run_ = 0;
}

Status Stream::Push(const float* bin, size_t size) {
  const plan::InputSpec& in = plan_->inputs[0];
  if (size != in.width()) {
    return Status::Error("stream input: expected one time bin of " + std::to_string(in.taxels) +
                         " taxels x " + std::to_string(in.channels) + " channels = " +
                         std::to_string(in.width()) + " values, found " + std::to_string(size));
  }
  if (in.binary) {
    for (uint32_t i = 0; i < in.width(); ++i) {
      if (bin[i] != 0.f && bin[i] != 1.f) {
        return Status::Error("stream input: the model takes binary spikes, found " +
                             std::to_string(bin[i]) + " at taxel " + std::to_string(i / in.channels) +
                             ", channel " + std::to_string(i % in.channels) + " of bin " +
                             std::to_string(bins_seen_));
      }
    }
  }
  PushUnchecked(bin);
  return Status::Ok();
}

void Stream::PushUnchecked(const float* bin) {
  const plan::InputSpec& in = plan_->inputs[0];
  const uint32_t active_count = gather_input_ ? kernels::GatherActive(bin, in.width(), input_active_.data()) : 0;
  ++bins_seen_;
  scores_fresh_ = false;
  steps_run_ = 0;
  bin_ = bin;
  if (is_chain_) {
    // Each step reads the one before: the chain stops at the first step that emits nothing (a
    // pooling window still filling). The same as the loop below, without its bookkeeping.
    const float* x = bin;
    const uint32_t* active = input_active_.data();
    uint32_t count = active_count;
    for (size_t i = 0; i < states_.size(); ++i) {
      if (!RunStep(i, x, active, count)) break;
      ++steps_run_;
      const StepState& s = states_[i];
      x = s.out.data();
      active = s.active.data();
      count = s.active_count;
    }
    return;
  }
  // A step runs when all its operands arrived this bin (a pooling step emits only when a window
  // is due); the plan's order puts every operand first.
  const plan::Plan& p = *plan_;
  for (size_t i = 0; i < states_.size(); ++i) {
    const std::vector<uint32_t>& operands = p.steps[i].operands;
    bool arrived = true;
    for (uint32_t v : operands) arrived = arrived && (v == 0 || ran_[v - 1]);
    if (!arrived) {
      ran_[i] = 0;
      continue;
    }
    const uint32_t v = operands[0];
    const bool ran = v == 0 ? RunStep(i, bin, input_active_.data(), active_count)
                            : RunStep(i, states_[v - 1].out.data(), states_[v - 1].active.data(),
                                      states_[v - 1].active_count);
    ran_[i] = ran;
    steps_run_ += ran;
  }
}

const float* Stream::ValueNow(uint32_t value) const {
  return value == 0 ? bin_ : states_[value - 1].out.data();
}

bool Stream::RunStep(size_t index, const float* x, const uint32_t* active, uint32_t active_count) {
  // A binary input always arrives with its event list (CheckPlan makes binary_input follow from
  // the steps before; LIF, pooling and concat of binary values list their outputs, and the
  // stream lists the model input unless every step reading it lists its own).
  const plan::Step& step = plan_->steps[index];
  StepState& s = states_[index];
  return std::visit(
      Overloaded{
          [&](const plan::TemporalMaxPoolOp& pool) {
            if (!PushWindow(x, step.in_width, pool.window, pool.stride, s.window, s.raw_steps, s.out.data())) {
              return false;
            }
            if (step.binary_input) s.active_count = kernels::GatherActive(s.out.data(), step.out_width, s.active.data());
            return true;
          },
          [&](const plan::GraphConvOp& conv) {
            if (Pools(conv)) {
              if (!PushWindow(x, step.in_width, conv.pool_window, conv.pool_stride, s.window, s.raw_steps,
                              s.pooled.data())) {
                return false;
              }
              x = s.pooled.data();
              if (step.binary_input) {
                active_count = kernels::GatherActive(x, step.in_width, s.pooled_active.data());
                active = s.pooled_active.data();
              }
            }
            switch (conv.strategy) {
              case plan::ConvStrategy::kEventColumns:  // binary input only (CheckPlan)
                kernels::GraphConvEventColumns(conv, active, active_count, s.out.data());
                break;
              case plan::ConvStrategy::kHopsOnInputs:
                if (step.binary_input && !conv.hop_columns.empty()) {
                  kernels::GraphConvHopsOnInputsEvents(conv, active, active_count, s.out.data(), s.scratch.data());
                } else {
                  kernels::GraphConvHopsOnInputs(conv, x, s.out.data(), s.scratch.data());
                }
                break;
              case plan::ConvStrategy::kHopsOnOutputs:
                if (step.binary_input) {
                  kernels::GraphConvHopsOnOutputsEvents(conv, active, active_count, s.out.data(), s.scratch.data());
                } else {
                  kernels::GraphConvHopsOnOutputs(conv, x, s.out.data(), s.scratch.data());
                }
                break;
            }
            return true;
          },
          [&](const plan::ChannelAffineOp& affine) {
            kernels::ChannelAffine(affine, x, step.in_width, s.out.data());
            return true;
          },
          [&](const plan::LifOp& lif) {
            s.active_count = kernels::LifStep(lif, x, step.in_width, s.membrane.data(), s.out.data(), s.active.data());
            return true;
          },
          [&](const plan::LinearOp& linear) {
            const bool f32 = linear.precision == plan::WeightPrecision::kF32;
            if (step.binary_input && f32) {
              std::copy(linear.bias.begin(), linear.bias.end(), s.out.begin());
              kernels::AddRows(linear.weight_by_input.data(), linear.out_features, active, active_count, s.out.data());
            } else if (step.binary_input) {
              kernels::LinearEventsLowPrecision(linear, active, active_count, s.out.data(), s.int_sums.data());
            } else if (f32) {
              kernels::LinearDense(linear, x, s.out.data());
            } else {
              kernels::LinearDenseLowPrecision(linear, x, s.out.data());
            }
            return true;
          },
          [&](const plan::SpikeRateOp&) {
            if (step.binary_input) {
              for (uint32_t a = 0; a < active_count; ++a) s.rate_sums[active[a]] += x[active[a]];
            } else {
              for (uint32_t i = 0; i < step.in_width; ++i) s.rate_sums[i] += x[i];
            }
            ++s.rate_steps;
            return true;
          },
          [&](const plan::ConcatOp& concat) {
            const std::vector<uint32_t>& operands = step.operands;
            for (size_t k = 0; k < operands.size(); ++k) operand_ptrs_[k] = ValueNow(operands[k]);
            kernels::Concat(operand_ptrs_.data(), s.operand_widths.data(), operands.size(), concat.rows, 1,
                            s.out.data());
            if (step.binary_input) s.active_count = kernels::GatherActive(s.out.data(), step.out_width, s.active.data());
            return true;
          },
          // Voting works on the readout, in scores(): the stream stops before it.
          [](const plan::VotingOp&) { return false; },
          [&](const plan::StaticGraphConvOp& conv) {
            kernels::StaticGraphConv(conv, x, 1, s.out.data(), s.scratch.data());  // one step, dense
            return true;
          },
          // CheckPlan admits no static-only op into a spiking plan.
          [](const plan::FullyConnectedOp&) { return false; },
          [](const plan::ActivationOp&) { return false; },
          [](const plan::FeatureMaxPoolOp&) { return false; },
      },
      step.op);
}

const std::vector<float>& Stream::scores() {
  if (scores_fresh_) return scores_;
  const plan::Plan& p = *plan_;
  // Rates from the spike-rate step, then the population vote if the plan ends in one.
  StepState& s = states_[rate_step_];
  std::vector<float>& rates = s.out;
  for (size_t k = 0; k < rates.size(); ++k) {
    rates[k] = s.rate_steps ? static_cast<float>(s.rate_sums[k] / static_cast<double>(s.rate_steps)) : 0.f;
  }
  if (const auto* vote_op = std::get_if<plan::VotingOp>(&p.steps.back().op)) {  // it reads the rates (CheckPlan)
    const plan::VotingOp& vote = *vote_op;
    for (uint32_t c = 0; c < vote.num_classes; ++c) {
      double sum = 0.0;
      for (uint32_t g = 0; g < vote.group_size; ++g) sum += rates[c * vote.group_size + g];
      scores_[c] = static_cast<float>(sum / vote.group_size);
    }
  } else {
    std::copy(rates.begin(), rates.end(), scores_.begin());
  }
  scores_fresh_ = true;
  return scores_;
}

uint32_t Stream::predicted_class() {
  const std::vector<float>& s = scores();
  return static_cast<uint32_t>(std::max_element(s.begin(), s.end()) - s.begin());
}

}  // namespace taxel::executor
