#include <string>

#include "plan/plan_io.h"

namespace taxel::plan {
namespace {

constexpr uint64_t kMaxWidth = uint64_t{1} << 24;
constexpr uint64_t kMaxTimeBins = uint64_t{1} << 20;
constexpr uint64_t kMaxScratchFloats = uint64_t{1} << 26;

// Steps a 1-D max pool of `window` and `stride` emits from `steps` inputs (0 if none).
uint64_t PooledSteps(uint64_t steps, uint64_t window, uint64_t stride) {
  return steps < window ? 0 : (steps - window) / stride + 1;
}

struct OpChecker {
  const Step& step;
  std::string where;
  uint64_t time_steps_in;  // of the step's input

  Status Size(const char* field, uint64_t expected, uint64_t found) const {
    if (expected == found) return Status::Ok();
    return Status::Error(where + ", " + field + ": expected " + std::to_string(expected) +
                         " values, found " + std::to_string(found));
  }
  Status Width(uint64_t expected_in, uint64_t expected_out) const {
    TAXEL_RETURN_IF_ERROR(Size("input width", expected_in, step.in_width));
    return Size("output width", expected_out, step.out_width);
  }

  Status Window(uint32_t window, uint32_t stride) const {
    if (window == 0 || stride == 0 || window > time_steps_in) {
      return Status::Error(where + ": expected a window of 1.." + std::to_string(time_steps_in) +
                           " steps and a stride >= 1, found window " + std::to_string(window) +
                           ", stride " + std::to_string(stride));
    }
    return Status::Ok();
  }

  Status operator()(const TemporalMaxPoolOp& op) const {
    TAXEL_RETURN_IF_ERROR(Window(op.window, op.stride));
    return Width(step.in_width, step.in_width);
  }
  Status operator()(const GraphConvOp& op) const {
    TAXEL_RETURN_IF_ERROR(Window(op.pool_window, op.pool_stride));
    const uint64_t n = op.nodes, in = op.in_channels, out = op.out_channels;
    if (n * in > kMaxWidth || n * out > kMaxWidth || op.hops > 64 ||
        (op.hops + 1) * in * op.padded_nodes() > kMaxScratchFloats) {
      return Status::Error(where + ": expected nodes*channels <= " + std::to_string(kMaxWidth) +
                           ", hops <= 64 and (hops+1)*in_channels*nodes <= " + std::to_string(kMaxScratchFloats) +
                           ", found " + std::to_string(n) + " nodes, " + std::to_string(in) + " -> " +
                           std::to_string(out) + " channels, " + std::to_string(op.hops) + " hops");
    }
    if (op.strategy == ConvStrategy::kEventColumns && !step.binary_input) {
      return Status::Error(where + ": the event-columns order needs binary input, found real values");
    }
    TAXEL_RETURN_IF_ERROR(Width(n * in, n * out));
    TAXEL_RETURN_IF_ERROR(Size("bias", out, op.bias.size()));
    if (op.strategy == ConvStrategy::kEventColumns) {
      return Size("event columns", n * in * n * out, op.event_columns.size());
    }
    TAXEL_RETURN_IF_ERROR(Size("hop weights", (op.hops + 1) * in * out, op.hop_weights.size()));
    if (!op.hop_columns.empty()) {
      TAXEL_RETURN_IF_ERROR(Size("hop columns", (op.hops + 1) * n * op.padded_nodes(), op.hop_columns.size()));
    }
    TAXEL_RETURN_IF_ERROR(Size("row_begin", n + 1, op.row_begin.size()));
    TAXEL_RETURN_IF_ERROR(Size("value", op.column.size(), op.value.size()));
    if (op.row_begin[0] != 0 || op.row_begin[n] != op.column.size()) {
      return Status::Error(where + ": row_begin does not span the column array");
    }
    for (uint64_t i = 0; i < n; ++i) {
      if (op.row_begin[i] > op.row_begin[i + 1]) return Status::Error(where + ": row_begin decreases");
    }
    for (uint32_t c : op.column) {
      if (c >= n) return Status::Error(where + ": column index " + std::to_string(c) + " out of range");
    }
    return Status::Ok();
  }
  Status operator()(const ChannelAffineOp& op) const {
    if (op.channels == 0 || step.in_width % op.channels != 0) {
      return Status::Error(where + ": width " + std::to_string(step.in_width) +
                           " is not a multiple of the channels");
    }
    TAXEL_RETURN_IF_ERROR(Size("scale", op.channels, op.scale.size()));
    TAXEL_RETURN_IF_ERROR(Size("shift", op.channels, op.shift.size()));
    return Width(step.in_width, step.in_width);
  }
  Status operator()(const LifOp&) const { return Width(step.in_width, step.in_width); }
  Status operator()(const LinearOp& op) const {
    TAXEL_RETURN_IF_ERROR(Width(op.in_features, op.out_features));
    TAXEL_RETURN_IF_ERROR(Size("weight", uint64_t{op.in_features} * op.out_features,
                               op.weight_by_input.size()));
    return Size("bias", op.out_features, op.bias.size());
  }
  Status operator()(const SpikeRateOp&) const { return Width(step.in_width, step.in_width); }
  Status operator()(const VotingOp& op) const {
    if (op.num_classes == 0 || op.group_size == 0) return Status::Error(where + ": empty voting groups");
    return Width(uint64_t{op.num_classes} * op.group_size, op.num_classes);
  }
};

}  // namespace

Status CheckPlan(const Plan& plan, const std::string& name) {
  const uint64_t input_width = uint64_t{plan.input.taxels} * plan.input.channels;
  if (input_width == 0 || input_width > kMaxWidth || plan.input.time_bins == 0 ||
      plan.input.time_bins > kMaxTimeBins) {
    return Status::Error(name + ": expected an input of 1.." + std::to_string(kMaxWidth) +
                         " values per bin and 1.." + std::to_string(kMaxTimeBins) + " bins, found " +
                         std::to_string(plan.input.taxels) + " taxels x " + std::to_string(plan.input.channels) +
                         " channels x " + std::to_string(plan.input.time_bins) + " bins");
  }
  if (plan.steps.empty()) return Status::Error(name + ": expected at least one step, found none");
  uint64_t width = input_width, time_steps = plan.input.time_bins;
  bool binary = plan.input.binary, has_time = true;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& step = plan.steps[i];
    const std::string where = name + ": step " + std::to_string(i) + " '" + step.name + "' (" +
                              OpName(step.op) + ")";
    if (step.in_width != width) {
      return Status::Error(where + ": expected input width " + std::to_string(width) +
                           " (previous step's output), found " + std::to_string(step.in_width));
    }
    if (step.out_width == 0 || step.out_width > kMaxWidth) {
      return Status::Error(where + ": expected an output width of 1.." + std::to_string(kMaxWidth) +
                           ", found " + std::to_string(step.out_width));
    }
    const bool readout = std::holds_alternative<SpikeRateOp>(step.op) ||
                         std::holds_alternative<VotingOp>(step.op);
    if (i > 0 && std::holds_alternative<VotingOp>(step.op) &&
        std::holds_alternative<VotingOp>(plan.steps[i - 1].op)) {
      return Status::Error(where + ": voting needs rates (after spike_rate), found voting after voting");
    }
    if (has_time == std::holds_alternative<VotingOp>(step.op)) {
      return Status::Error(where + (has_time ? ": voting needs rates (after spike_rate)"
                                             : ": only voting may follow the readout"));
    }
    // Whether a step's input is binary follows from the steps before it; the stored flag must agree.
    if (step.binary_input != binary) {
      return Status::Error(where + ": expected a " + (binary ? "binary" : "real-valued") +
                           " input (from the steps before), found it marked " +
                           (step.binary_input ? "binary" : "real-valued"));
    }
    TAXEL_RETURN_IF_ERROR(std::visit(OpChecker{step, where, time_steps}, step.op));
    uint64_t steps_out = readout ? 0 : time_steps;
    if (const auto* pool = std::get_if<TemporalMaxPoolOp>(&step.op)) {
      steps_out = PooledSteps(time_steps, pool->window, pool->stride);
    } else if (const auto* conv = std::get_if<GraphConvOp>(&step.op)) {
      steps_out = PooledSteps(time_steps, conv->pool_window, conv->pool_stride);
    }
    if (step.time_steps_out != steps_out) {
      return Status::Error(where + ": expected " + std::to_string(steps_out) + " output time steps, found " +
                           std::to_string(step.time_steps_out));
    }
    width = step.out_width;
    time_steps = steps_out;
    if (readout) has_time = false;
    if (std::holds_alternative<LifOp>(step.op)) {
      binary = true;
    } else if (!std::holds_alternative<TemporalMaxPoolOp>(step.op)) {
      binary = false;  // a max over binary values stays binary; every other op makes real values
    }
  }
  if (has_time) {
    return Status::Error(name + ": expected the last step '" + plan.steps.back().name +
                         "' to be a readout (spike_rate or voting), found " + OpName(plan.steps.back().op));
  }
  return Status::Ok();
}

}  // namespace taxel::plan
