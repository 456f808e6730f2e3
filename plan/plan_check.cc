#include <string>

#include "plan/plan_io.h"

namespace taxel::plan {
namespace {

constexpr uint64_t kMaxWidth = uint64_t{1} << 24;

struct OpChecker {
  const Step& step;
  std::string where;

  Status Size(const char* field, uint64_t expected, uint64_t found) const {
    if (expected == found) return Status::Ok();
    return Status::Error(where + ", " + field + ": expected " + std::to_string(expected) +
                         " values, found " + std::to_string(found));
  }
  Status Width(uint64_t expected_in, uint64_t expected_out) const {
    TAXEL_RETURN_IF_ERROR(Size("input width", expected_in, step.in_width));
    return Size("output width", expected_out, step.out_width);
  }

  Status operator()(const TemporalMaxPoolOp& op) const {
    if (op.window == 0 || op.stride == 0) return Status::Error(where + ": window and stride must be >= 1");
    return Width(step.in_width, step.in_width);
  }
  Status operator()(const GraphConvOp& op) const {
    if (op.pool_window == 0 || op.pool_stride == 0) {
      return Status::Error(where + ": pool window and stride must be >= 1");
    }
    const uint64_t n = op.nodes, in = op.in_channels, out = op.out_channels;
    if (n * in > kMaxWidth || n * out > kMaxWidth || op.hops > 64) {
      return Status::Error(where + ": dimensions out of range");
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
  if (input_width == 0 || input_width > kMaxWidth || plan.input.time_bins == 0) {
    return Status::Error(name + ": input dimensions out of range");
  }
  if (plan.steps.empty()) return Status::Error(name + ": plan has no steps");
  uint64_t width = input_width;
  bool has_time = true;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& step = plan.steps[i];
    const std::string where = name + ": step " + std::to_string(i) + " '" + step.name + "' (" +
                              OpName(step.op) + ")";
    if (step.in_width != width) {
      return Status::Error(where + ": expected input width " + std::to_string(width) +
                           " (previous step's output), found " + std::to_string(step.in_width));
    }
    if (step.out_width == 0 || step.out_width > kMaxWidth) return Status::Error(where + ": empty output");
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
    TAXEL_RETURN_IF_ERROR(std::visit(OpChecker{step, where}, step.op));
    width = step.out_width;
    if (readout) has_time = false;
  }
  if (has_time) return Status::Error(name + ": plan does not end in a readout");
  return Status::Ok();
}

}  // namespace taxel::plan
