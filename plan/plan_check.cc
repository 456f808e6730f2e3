#include <algorithm>
#include <climits>
#include <cmath>
#include <string>
#include <vector>

#include "plan/plan_io.h"
#include "support/overloaded.h"
#include "support/time_clocks.h"

namespace taxel::plan {
namespace {

constexpr uint64_t kMaxWidth = uint64_t{1} << 24;
constexpr uint64_t kMaxTimeBins = uint64_t{1} << 20;
constexpr uint64_t kMaxScratchFloats = uint64_t{1} << 26;
constexpr uint64_t kMaxNodes = uint64_t{1} << 20;
constexpr uint64_t kMaxDenseOperator = uint64_t{1} << 26;
constexpr uint64_t kMaxBuffers = 4096;
constexpr uint64_t kMaxBufferFloats = uint64_t{1} << 28;  // per sample, all buffers together
// What one Stream allocates, all steps together (4-byte units): 1 GiB.
constexpr uint64_t kMaxStreamFloats = uint64_t{1} << 28;

// Weights and constants must be numbers: a NaN or inf would run and poison every score.
Status CheckFinite(const std::string& where, const char* what, const std::vector<float>& values) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return Status::Error(where + ", " + what + "[" + std::to_string(i) + "]: expected a finite number, found " +
                           std::to_string(values[i]));
    }
  }
  return Status::Ok();
}

// Floats one Stream allocates for a step (Stream::Stream's buffers; doubles count twice).
uint64_t StreamFloats(const Step& step) {
  const uint64_t output = 2 * uint64_t{step.out_width};  // output and its event list
  return output + std::visit(Overloaded{
                                 [&](const LifOp&) { return uint64_t{step.out_width}; },  // membranes
                                 [&](const TemporalMaxPoolOp& pool) { return uint64_t{pool.window} * step.in_width; },
                                 [&](const GraphConvOp& conv) {
                                   return (uint64_t{conv.pool_window} + 2) * step.in_width +
                                          (uint64_t{conv.hops} + 1) * conv.in_channels * conv.padded_nodes() +
                                          uint64_t{conv.nodes} * conv.out_channels;
                                 },
                                 [&](const SpikeRateOp&) { return 2 * uint64_t{step.out_width}; },  // double sums
                                 [](const ChannelAffineOp&) { return uint64_t{0}; },
                                 [&](const LinearOp& linear) {  // int8: an int32 accumulator per output
                                   return linear.precision == WeightPrecision::kInt8 ? uint64_t{linear.out_features} : 0;
                                 },
                                 [](const VotingOp&) { return uint64_t{0}; },
                                 [](const ConcatOp&) { return uint64_t{0}; },
                                 // Its per-step scratch (executor::kernels::StaticGraphConvScratchSize):
                                 // the operands, the accumulator and the factored form's hyperedge rows,
                                 // plus 2^16 floats for the GEMM blocking space, which the cache
                                 // sizes bound (the plan library cannot ask Eigen for it).
                                 [](const StaticGraphConvOp& conv) {
                                   const uint64_t n = conv.nodes, wide = std::max(conv.in_channels, conv.out_channels);
                                   const uint64_t edges = conv.form == PropagationForm::kFactored ? conv.right.rows : 0;
                                   return n * wide + n * conv.out_channels + edges * wide + 2 * n * wide +
                                          uint64_t{conv.in_channels} * conv.out_channels + (uint64_t{1} << 16);
                                 },
                                 // Not in a spiking plan (CheckPlan): no stream state.
                                 [](const FullyConnectedOp&) { return uint64_t{0}; },
                                 [](const ActivationOp&) { return uint64_t{0}; },
                                 [](const FeatureMaxPoolOp&) { return uint64_t{0}; },
                             },
                             step.op);
}

// Steps a 1-D max pool of `window` and `stride` emits from `steps` inputs (0 if none).
uint64_t PooledSteps(uint64_t steps, uint64_t window, uint64_t stride) {
  return steps < window ? 0 : (steps - window) / stride + 1;
}

struct OpChecker {
  const Step& step;
  std::string where;
  uint64_t time_steps_in;  // of the step's input

  Status Size(const std::string& field, uint64_t expected, uint64_t found) const {
    if (expected == found) return Status::Ok();
    return Status::Error(where + ", " + field + ": expected " + std::to_string(expected) +
                         " values, found " + std::to_string(found));
  }
  Status Width(uint64_t expected_in, uint64_t expected_out) const {
    TAXEL_RETURN_IF_ERROR(Size("input width", expected_in, step.in_width));
    return Size("output width", expected_out, step.out_width);
  }

  Status Window(uint32_t window, uint32_t stride) const {
    if (time_steps_in == 0) {  // a static plan's frame: nothing to pool over
      if (window == 1 && stride == 1) return Status::Ok();
      return Status::Error(where + ": expected no temporal pooling in a static plan (window 1, stride 1), found window " +
                           std::to_string(window) + ", stride " + std::to_string(stride));
    }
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
    if (op.strategy != ConvStrategy::kHopsOnInputs && op.strategy != ConvStrategy::kHopsOnOutputs &&
        op.strategy != ConvStrategy::kEventColumns) {
      return Status::Error(where + ": expected an evaluation order 1..3, found " +
                           std::to_string(static_cast<uint32_t>(op.strategy)));
    }
    if (op.strategy != ConvStrategy::kEventColumns && !op.event_columns.empty()) {
      return Status::Error(where + ": expected no event columns for the " + ConvStrategyName(op.strategy) +
                           " order, found " + std::to_string(op.event_columns.size()) + " values");
    }
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "bias", op.bias));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "value", op.propagation.value));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "hop weights", op.hop_weights));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "hop columns", op.hop_columns));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "event columns", op.event_columns));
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
    const CsrMatrix& p = op.propagation;
    if (p.rows != n || p.cols != n) {
      return Status::Error(where + ": propagation: expected " + std::to_string(n) + " x " + std::to_string(n) +
                           ", found " + std::to_string(p.rows) + " x " + std::to_string(p.cols));
    }
    TAXEL_RETURN_IF_ERROR(Size("row_begin", n + 1, p.row_begin.size()));
    TAXEL_RETURN_IF_ERROR(Size("value", p.column.size(), p.value.size()));
    if (p.row_begin[0] != 0 || p.row_begin[n] != p.column.size()) {
      return Status::Error(where + ": row_begin does not span the column array");
    }
    for (uint64_t i = 0; i < n; ++i) {
      if (p.row_begin[i] > p.row_begin[i + 1]) return Status::Error(where + ": row_begin decreases");
    }
    for (uint32_t c : p.column) {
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
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "scale", op.scale));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "shift", op.shift));
    return Width(step.in_width, step.in_width);
  }
  Status operator()(const LifOp& op) const {
    // The membrane decays (0 <= decay <= 1) and fires at a positive threshold.
    if (!(op.decay >= 0.f && op.decay <= 1.f) || !(op.threshold > 0.f) || !std::isfinite(op.threshold)) {
      return Status::Error(where + ": expected a decay in [0, 1] and a finite threshold > 0, found decay " +
                           std::to_string(op.decay) + ", threshold " + std::to_string(op.threshold));
    }
    if (op.reset != LifReset::kToZero && op.reset != LifReset::kSubtract) {
      return Status::Error(where + ": expected a reset mode 1..2, found " + std::to_string(static_cast<uint32_t>(op.reset)));
    }
    return Width(step.in_width, step.in_width);
  }
  // The weight matrix in the step's precision: the float matrix, or the narrower one and (int8)
  // its scales, the other forms empty.
  Status CheckWeights(WeightPrecision precision, const std::vector<float>& weight, const LowPrecisionWeights& low,
                      uint32_t in, uint32_t out) const {
    const uint64_t entries = uint64_t{in} * out;
    const bool f32 = precision == WeightPrecision::kF32, bf16 = precision == WeightPrecision::kBf16,
               int8 = precision == WeightPrecision::kInt8;
    if (!f32 && !bf16 && !int8) {
      return Status::Error(where + ": expected a weight precision 0..2 (f32, bf16, int8), found " +
                           std::to_string(static_cast<uint32_t>(precision)));
    }
    // A form the step does not use is named with the precision it was stored in.
    auto label = [&](const char* field, bool used) {
      return used ? std::string(field) : std::string(field) + " of a step stored as " + WeightPrecisionName(precision);
    };
    TAXEL_RETURN_IF_ERROR(Size(label("weight", f32), f32 ? entries : 0, weight.size()));
    TAXEL_RETURN_IF_ERROR(Size(label("bf16 weight", bf16), bf16 ? entries : 0, low.bf16.size()));
    TAXEL_RETURN_IF_ERROR(Size(label("int8 weight", int8), int8 ? entries : 0, low.int8.size()));
    TAXEL_RETURN_IF_ERROR(Size(label("int8 scale", int8), int8 ? out : 0, low.scale.size()));
    if (f32) return CheckFinite(where, "weight", weight);
    if (bf16) {
      for (size_t i = 0; i < low.bf16.size(); ++i) {
        if ((low.bf16[i] & 0x7f80u) == 0x7f80u) {  // exponent all ones: inf or NaN
          return Status::Error(where + ": expected finite bf16 weights, found a non-finite one at " + std::to_string(i));
        }
      }
      return Status::Ok();
    }
    // Sums of up to `in` entries must fit the kernels' int32 accumulators.
    if (uint64_t{in} * 127 > uint64_t{INT32_MAX}) {
      return Status::Error(where + ": expected at most " + std::to_string(INT32_MAX / 127) +
                           " inputs to an int8 layer, found " + std::to_string(in));
    }
    for (size_t i = 0; i < low.int8.size(); ++i) {
      if (low.int8[i] == -128) {
        return Status::Error(where + ": expected int8 weights in [-127, 127] (symmetric), found -128 at " +
                             std::to_string(i));
      }
    }
    for (size_t o = 0; o < low.scale.size(); ++o) {
      if (!(low.scale[o] >= 0.f) || !std::isfinite(low.scale[o])) {
        return Status::Error(where + ": expected finite int8 scales >= 0, found " + std::to_string(low.scale[o]) +
                             " for output " + std::to_string(o));
      }
    }
    return Status::Ok();
  }
  Status operator()(const LinearOp& op) const {
    TAXEL_RETURN_IF_ERROR(Width(op.in_features, op.out_features));
    TAXEL_RETURN_IF_ERROR(CheckWeights(op.precision, op.weight_by_input, op.low, op.in_features, op.out_features));
    TAXEL_RETURN_IF_ERROR(Size("bias", op.out_features, op.bias.size()));
    return CheckFinite(where, "bias", op.bias);
  }
  Status operator()(const SpikeRateOp&) const { return Width(step.in_width, step.in_width); }
  Status operator()(const VotingOp& op) const {
    if (op.num_classes == 0 || op.group_size == 0) return Status::Error(where + ": empty voting groups");
    return Width(uint64_t{op.num_classes} * op.group_size, op.num_classes);
  }

  Status CheckActivation(Activation a, bool none_allowed) const {
    if ((none_allowed && a == Activation::kNone) || a == Activation::kRelu || a == Activation::kSigmoid) {
      return Status::Ok();
    }
    return Status::Error(where + ": expected an activation " + (none_allowed ? "0" : "1") + "..2, found " +
                         std::to_string(static_cast<uint32_t>(a)));
  }
  Status CheckEpilogue(const Epilogue& e, uint64_t channels) const {
    TAXEL_RETURN_IF_ERROR(CheckActivation(e.activation, true));
    if (e.pool_ratio == 0 || channels % e.pool_ratio != 0) {
      return Status::Error(where + ": expected a pool ratio that divides " + std::to_string(channels) +
                           ", found " + std::to_string(e.pool_ratio));
    }
    return Status::Ok();
  }
  Status CheckCsr(const char* what, const CsrMatrix& m, uint64_t rows, uint64_t cols) const {
    const std::string at = where + ", " + what;
    if (m.rows != rows || (cols != 0 && m.cols != cols) || m.cols == 0 || m.cols > kMaxWidth) {
      return Status::Error(at + ": expected " + std::to_string(rows) + " x " +
                           (cols ? std::to_string(cols) : std::string("1..") + std::to_string(kMaxWidth)) +
                           ", found " + std::to_string(m.rows) + " x " + std::to_string(m.cols));
    }
    // The kernels read the CSR arrays as Eigen's int indices.
    if (m.column.size() >= (uint64_t{1} << 31)) {
      return Status::Error(at + ": expected fewer than 2^31 nonzeros, found " + std::to_string(m.column.size()));
    }
    TAXEL_RETURN_IF_ERROR(Size((std::string(what) + " row_begin").c_str(), rows + 1, m.row_begin.size()));
    TAXEL_RETURN_IF_ERROR(Size((std::string(what) + " value").c_str(), m.column.size(), m.value.size()));
    if (m.row_begin[0] != 0 || m.row_begin[rows] != m.column.size()) {
      return Status::Error(at + ": row_begin does not span the column array");
    }
    for (uint64_t i = 0; i < rows; ++i) {
      if (m.row_begin[i] > m.row_begin[i + 1]) return Status::Error(at + ": row_begin decreases");
    }
    for (uint32_t c : m.column) {
      if (c >= m.cols) return Status::Error(at + ": column index " + std::to_string(c) + " out of range");
    }
    return CheckFinite(at, "value", m.value);
  }
  Status operator()(const StaticGraphConvOp& op) const {
    const uint64_t n = op.nodes, in = op.in_channels, out = op.out_channels;
    if (n == 0 || in == 0 || out == 0 || n * in > kMaxWidth || n * out > kMaxWidth || n > kMaxNodes) {
      return Status::Error(where + ": expected 1.." + std::to_string(kMaxNodes) + " nodes and nodes*channels <= " +
                           std::to_string(kMaxWidth) + ", found " + std::to_string(n) + " nodes, " +
                           std::to_string(in) + " -> " + std::to_string(out) + " channels");
    }
    TAXEL_RETURN_IF_ERROR(CheckEpilogue(op.epilogue, out));
    TAXEL_RETURN_IF_ERROR(Width(n * in, n * (out / op.epilogue.pool_ratio)));
    TAXEL_RETURN_IF_ERROR(Size("weight", in * out, op.weight.size()));
    TAXEL_RETURN_IF_ERROR(Size("bias", out, op.bias.size()));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "weight", op.weight));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "bias", op.bias));
    TAXEL_RETURN_IF_ERROR(CheckFinite(where, "dense operator", op.dense_g));
    switch (op.form) {
      case PropagationForm::kFactored:
        TAXEL_RETURN_IF_ERROR(CheckCsr("left factor", op.left, n, 0));
        return CheckCsr("right factor", op.right, op.left.cols, n);
      case PropagationForm::kSparse:
        return CheckCsr("operator", op.g, n, n);
      case PropagationForm::kDense:
        if (n * n > kMaxDenseOperator) {
          return Status::Error(where + ": expected a dense operator of at most " + std::to_string(kMaxDenseOperator) +
                               " values, found " + std::to_string(n) + " x " + std::to_string(n));
        }
        return Size("dense operator", n * n, op.dense_g.size());
    }
    return Status::Error(where + ": unknown propagation form");
  }
  Status operator()(const FullyConnectedOp& op) const {
    if (op.in_features == 0 || op.out_features == 0 || op.out_features > kMaxWidth) {
      return Status::Error(where + ": expected 1.." + std::to_string(kMaxWidth) + " features, found " +
                           std::to_string(op.in_features) + " -> " + std::to_string(op.out_features));
    }
    TAXEL_RETURN_IF_ERROR(CheckEpilogue(op.epilogue, op.out_features));
    TAXEL_RETURN_IF_ERROR(Width(op.in_features, op.out_features / op.epilogue.pool_ratio));
    TAXEL_RETURN_IF_ERROR(CheckWeights(op.precision, op.weight, op.low, op.in_features, op.out_features));
    TAXEL_RETURN_IF_ERROR(Size("bias", op.out_features, op.bias.size()));
    return CheckFinite(where, "bias", op.bias);
  }
  Status operator()(const ActivationOp& op) const {
    TAXEL_RETURN_IF_ERROR(CheckActivation(op.activation, false));
    return Width(step.in_width, step.in_width);
  }
  Status operator()(const FeatureMaxPoolOp& op) const {
    if (op.channels == 0 || op.ratio == 0 || op.channels % op.ratio != 0 || step.in_width % op.channels != 0) {
      return Status::Error(where + ": expected a ratio dividing the channels, which divide the width " +
                           std::to_string(step.in_width) + ", found ratio " + std::to_string(op.ratio) +
                           ", channels " + std::to_string(op.channels));
    }
    return Width(step.in_width, step.in_width / op.ratio);
  }
  Status operator()(const ConcatOp&) const { return Width(step.in_width, step.in_width); }
};

}  // namespace

Status CheckSpikingPlan(const Plan& plan, const std::string& name) {
  if (plan.inputs.size() != 1) {
    return Status::Error(name + ": expected one input for a spiking plan, found " + std::to_string(plan.inputs.size()));
  }
  const InputSpec& input = plan.inputs[0];
  const uint64_t input_width = uint64_t{input.taxels} * input.channels;
  if (input_width == 0 || input_width > kMaxWidth || input.time_bins == 0 || input.features != 0 ||
      input.time_bins > kMaxTimeBins) {
    return Status::Error(name + ": expected an input of 1.." + std::to_string(kMaxWidth) +
                         " values per bin and 1.." + std::to_string(kMaxTimeBins) + " bins, found " +
                         std::to_string(input.taxels) + " taxels x " + std::to_string(input.channels) +
                         " channels x " + std::to_string(input.time_bins) + " bins");
  }
  if (plan.steps.empty()) return Status::Error(name + ": expected at least one step, found none");
  if (!plan.buffer_floats.empty()) {
    return Status::Error(name + ": expected no planned buffers in a spiking plan, found " +
                         std::to_string(plan.buffer_floats.size()));
  }
  // What each value is, by value number: the input, then one per step.
  struct ValueFacts {
    uint64_t time_steps = 0;  // 0: a readout's rates or votes
    bool binary = false;
    uint32_t clock = TimeClocks::kEveryBin;
    bool rates = false;  // a spike-rate step's output
  };
  std::vector<ValueFacts> facts(plan.num_values());
  facts[0] = {input.time_bins, input.binary, TimeClocks::kEveryBin, false};
  TimeClocks clocks;
  uint64_t stream_floats = 2 * input_width;
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& step = plan.steps[i];
    const std::string where = name + ": step " + std::to_string(i) + " '" + step.name + "' (" +
                              OpName(step.op) + ")";
    if (FamilyOf(step.op) == OpFamily::kStatic) {
      return Status::Error(where + ": expected a spiking-plan op, found a static one");
    }
    const auto* concat_op = std::get_if<ConcatOp>(&step.op);
    if (step.operands.empty() || step.operands.size() > 64 || (!concat_op && step.operands.size() != 1)) {
      return Status::Error(where + ": expected " + (concat_op ? "1..64 operands" : "one operand") + ", found " +
                           std::to_string(step.operands.size()));
    }
    if (concat_op && concat_op->rows == 0) return Status::Error(where + ": expected rows >= 1, found 0");
    uint64_t in_width = 0;
    bool binary = true;
    const uint32_t first = step.operands[0];  // checked first in the loop below
    for (uint32_t v : step.operands) {
      if (v > i) {
        return Status::Error(where + ": expected operands defined before it (values below " +
                             std::to_string(i + 1) + "), found " + std::to_string(v));
      }
      // Joined values arrive together: one clock, hence one number of time steps.
      if (facts[v].clock != facts[first].clock) {
        return Status::Error(where + ": expected operands arriving in the time bins of value " + std::to_string(first) +
                             " (" + clocks.Describe(facts[first].clock) + "), found value " + std::to_string(v) +
                             " with " + clocks.Describe(facts[v].clock));
      }
      if (concat_op && (facts[v].time_steps == 0 || plan.ValueWidth(v) % concat_op->rows != 0)) {
        return Status::Error(where + ": operand " + std::to_string(v) + " of width " +
                             std::to_string(plan.ValueWidth(v)) + (facts[v].time_steps == 0 ? " has no time steps" :
                             " does not split into the concat's rows"));
      }
      in_width += plan.ValueWidth(v);
      binary = binary && facts[v].binary;
    }
    const uint64_t time_steps = facts[first].time_steps;
    const bool has_time = time_steps > 0;
    if (step.in_width != in_width) {
      return Status::Error(where + ": expected input width " + std::to_string(in_width) +
                           " (its operands' widths), found " + std::to_string(step.in_width));
    }
    if (step.out_width == 0 || step.out_width > kMaxWidth) {
      return Status::Error(where + ": expected an output width of 1.." + std::to_string(kMaxWidth) +
                           ", found " + std::to_string(step.out_width));
    }
    const bool voting = std::holds_alternative<VotingOp>(step.op);
    const bool readout = std::holds_alternative<SpikeRateOp>(step.op) || voting;
    if (voting && !facts[first].rates) {
      return Status::Error(where + ": voting needs rates (after spike_rate), found " +
                           (has_time ? "values over time" : "voting after voting"));
    }
    if (!voting && !has_time) return Status::Error(where + ": only voting may follow the readout");
    // Whether a step's input is binary follows from the steps before it; the stored flag must agree.
    if (step.binary_input != binary) {
      return Status::Error(where + ": expected a " + (binary ? "binary" : "real-valued") +
                           " input (from the steps before), found it marked " +
                           (step.binary_input ? "binary" : "real-valued"));
    }
    TAXEL_RETURN_IF_ERROR(std::visit(OpChecker{step, where, time_steps}, step.op));
    // Each step is bounded on its own; together they must fit too.
    stream_floats += StreamFloats(step);
    if (stream_floats > kMaxStreamFloats) {
      return Status::Error(where + ": the plan's streaming state passes " + std::to_string(kMaxStreamFloats * 4 >> 20) +
                           " MiB (the limit) at this step: " + std::to_string(stream_floats * 4 >> 20) + " MiB");
    }
    ValueFacts& out = facts[i + 1];
    out.clock = facts[first].clock;
    out.time_steps = readout ? 0 : time_steps;
    if (const auto* pool = std::get_if<TemporalMaxPoolOp>(&step.op)) {
      out.time_steps = PooledSteps(time_steps, pool->window, pool->stride);
      out.clock = clocks.Pooled(out.clock, pool->window, pool->stride);
    } else if (const auto* conv = std::get_if<GraphConvOp>(&step.op)) {
      out.time_steps = PooledSteps(time_steps, conv->pool_window, conv->pool_stride);
      out.clock = clocks.Pooled(out.clock, conv->pool_window, conv->pool_stride);
    }
    if (step.time_steps_out != out.time_steps) {
      return Status::Error(where + ": expected " + std::to_string(out.time_steps) + " output time steps, found " +
                           std::to_string(step.time_steps_out));
    }
    out.rates = std::holds_alternative<SpikeRateOp>(step.op);
    // LIF emits spikes, a max or a join of spikes stays spikes; every other op makes real values.
    out.binary = std::holds_alternative<LifOp>(step.op) ||
                 (binary && (std::holds_alternative<TemporalMaxPoolOp>(step.op) || concat_op));
  }
  // The stream's scores are the spike-rate readout's rates, or the vote over them.
  if (facts.back().time_steps != 0) {
    return Status::Error(name + ": expected the last step '" + plan.steps.back().name +
                         "' to be a readout (spike_rate or voting), found " + OpName(plan.steps.back().op));
  }
  if (plan.output != plan.num_values() - 1) {
    return Status::Error(name + ": expected the output to be the last step's value " +
                         std::to_string(plan.num_values() - 1) + ", found " + std::to_string(plan.output));
  }
  for (size_t i = 0; i + 1 < plan.steps.size(); ++i) {
    const bool feeds_output = plan.steps.back().operands[0] == i + 1;
    if (facts[i + 1].rates && !feeds_output) {
      return Status::Error(name + ": step " + std::to_string(i) + " '" + plan.steps[i].name +
                           "' (spike_rate): expected one readout (the output, or the voting output's operand), "
                           "found a second one");
    }
  }
  return Status::Ok();
}

Status CheckStaticPlan(const Plan& plan, const std::string& name) {
  if (plan.inputs.empty() || plan.inputs.size() > 16) {
    return Status::Error(name + ": expected 1..16 inputs, found " + std::to_string(plan.inputs.size()));
  }
  for (size_t i = 0; i < plan.inputs.size(); ++i) {
    const InputSpec& in = plan.inputs[i];
    const uint64_t width = in.taxels != 0 ? uint64_t{in.taxels} * in.channels : in.features;
    if (width == 0 || width > kMaxWidth || in.time_bins != 0 || (in.taxels != 0 && in.features != 0) || in.binary) {
      return Status::Error(name + ": input " + std::to_string(i) + " '" + in.name + "': expected 1.." +
                           std::to_string(kMaxWidth) + " real values per frame and no time bins, found " +
                           std::to_string(in.taxels) + " taxels x " + std::to_string(in.channels) + " channels, " +
                           std::to_string(in.features) + " features, " + std::to_string(in.time_bins) + " bins" +
                           (in.binary ? ", binary" : ""));
    }
  }
  if (plan.steps.empty()) return Status::Error(name + ": expected at least one step, found none");
  if (plan.buffer_floats.empty() || plan.buffer_floats.size() > kMaxBuffers) {
    return Status::Error(name + ": expected 1.." + std::to_string(kMaxBuffers) + " buffers, found " +
                         std::to_string(plan.buffer_floats.size()));
  }
  uint64_t total = 0;
  for (uint32_t f : plan.buffer_floats) total += f;
  if (total > kMaxBufferFloats) {
    return Status::Error(name + ": expected at most " + std::to_string(kMaxBufferFloats) +
                         " buffer floats per sample, found " + std::to_string(total));
  }
  const uint32_t inputs = static_cast<uint32_t>(plan.inputs.size());
  if (plan.output < inputs || plan.output >= plan.num_values()) {
    return Status::Error(name + ": expected the output to be a step's value (" + std::to_string(inputs) + ".." +
                         std::to_string(plan.num_values() - 1) + "), found " + std::to_string(plan.output));
  }
  // Where each value is read last; the output is needed to the end.
  std::vector<uint64_t> last_use(plan.num_values(), 0);
  last_use[plan.output] = plan.steps.size();
  std::vector<int64_t> owner(plan.buffer_floats.size(), -1);  // value held by each buffer
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& step = plan.steps[i];
    const std::string where = name + ": step " + std::to_string(i) + " '" + step.name + "' (" +
                              OpName(step.op) + ")";
    if (FamilyOf(step.op) == OpFamily::kSpiking) {
      return Status::Error(where + ": expected a static-plan op, found a spiking one");
    }
    const auto* concat_op = std::get_if<ConcatOp>(&step.op);
    const bool concat = concat_op != nullptr;
    if (step.operands.empty() || step.operands.size() > 64 || (!concat && step.operands.size() != 1)) {
      return Status::Error(where + ": expected " + (concat ? "1..64 operands" : "one operand") + ", found " +
                           std::to_string(step.operands.size()));
    }
    // Before the operands are split into the concat's rows (a zero would divide by zero).
    if (concat && concat_op->rows == 0) return Status::Error(where + ": expected rows >= 1, found 0");
    uint64_t in_width = 0;
    for (uint32_t v : step.operands) {
      if (v >= inputs + i) {
        return Status::Error(where + ": expected operands defined before it (values below " +
                             std::to_string(inputs + i) + "), found " + std::to_string(v));
      }
      in_width += plan.ValueWidth(v);
      last_use[v] = std::max<uint64_t>(last_use[v], i);
      if (concat && plan.ValueWidth(v) % concat_op->rows != 0) {
        return Status::Error(where + ": operand " + std::to_string(v) + " of width " +
                             std::to_string(plan.ValueWidth(v)) + " does not split into the concat's rows");
      }
    }
    if (step.in_width != in_width) {
      return Status::Error(where + ": expected input width " + std::to_string(in_width) +
                           " (its operands' widths), found " + std::to_string(step.in_width));
    }
    if (step.out_width == 0 || step.out_width > kMaxWidth || step.binary_input || step.time_steps_out != 0) {
      return Status::Error(where + ": expected an output width of 1.." + std::to_string(kMaxWidth) +
                           ", real values and no time steps, found width " + std::to_string(step.out_width));
    }
    TAXEL_RETURN_IF_ERROR(std::visit(OpChecker{step, where, 0}, step.op));
    if (step.buffer >= plan.buffer_floats.size() || plan.buffer_floats[step.buffer] < step.out_width) {
      return Status::Error(where + ": expected a buffer below " + std::to_string(plan.buffer_floats.size()) +
                           " holding at least " + std::to_string(step.out_width) + " floats, found buffer " +
                           std::to_string(step.buffer));
    }
  }
  // Replay the buffer assignment: no step may overwrite a value that is still to be read.
  for (size_t i = 0; i < plan.steps.size(); ++i) {
    const Step& step = plan.steps[i];
    const int64_t previous = owner[step.buffer];
    if (previous >= 0 && last_use[previous] >= i) {
      return Status::Error(name + ": step " + std::to_string(i) + " '" + step.name + "' writes buffer " +
                           std::to_string(step.buffer) + ", which holds value " + std::to_string(previous) +
                           " still read by step " + std::to_string(last_use[previous]));
    }
    owner[step.buffer] = inputs + static_cast<int64_t>(i);
  }
  return Status::Ok();
}

Status CheckPlan(const Plan& plan, const std::string& name) {
  return plan.is_static ? CheckStaticPlan(plan, name) : CheckSpikingPlan(plan, name);
}

}  // namespace taxel::plan
