// The plans the plan file and plan checker tests are made of: a small spiking plan holding every
// spiking op kind, a small static plan, one-step plans, and field-by-field comparison (floats by
// bit pattern).
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "plan/plan.h"
#include "plan/plan_io.h"

namespace taxel::plan {

inline const std::string kName = "tiny.taxelplan";

inline std::vector<float> Pattern(size_t n, float start) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = start + 0.125f * static_cast<float>(i) * (i % 2 ? -1.f : 1.f);
  return v;
}

// A small plan that passes CheckPlan and holds every op kind (both conv strategies, a fused pool).
inline Plan SmallPlan() {
  Plan plan;
  plan.model_name = "tiny";
  plan.producer = "taxel test";
  plan.inputs = {InputSpec{"events", 3, 2, 8, true, 0, {}}};

  GraphConvOp conv1;
  conv1.nodes = 3;
  conv1.in_channels = 2;
  conv1.out_channels = 4;
  conv1.hops = 1;
  conv1.strategy = ConvStrategy::kHopsOnInputs;
  conv1.propagation.rows = conv1.propagation.cols = 3;
  conv1.propagation.row_begin = {0, 2, 3, 5};
  conv1.propagation.column = {1, 2, 0, 0, 1};
  conv1.propagation.value = {0.5f, -0.f, 1.f, 1e-40f, 3e38f};  // a negative zero and a subnormal, kept exactly
  conv1.hop_weights = Pattern(2 * 2 * 4, -1);
  conv1.bias = {0.1f, 0.2f, 0.3f, 0.4f};

  GraphConvOp conv2;
  conv2.nodes = 3;
  conv2.in_channels = 4;
  conv2.out_channels = 1;
  conv2.hops = 2;
  conv2.pool_window = 2;
  conv2.pool_stride = 1;
  conv2.strategy = ConvStrategy::kEventColumns;
  conv2.hop_weights = Pattern(3 * 4 * 1, 2);
  conv2.bias = {-0.5f};
  conv2.event_columns = Pattern(12 * 3, 0.25f);

  auto step = [](std::string name, Op op, uint32_t in, uint32_t out, bool binary, uint32_t t) {
    return Step{std::move(name), std::move(op), in, out, binary, t, {}, 0};
  };
  plan.steps = {
      step("pool", TemporalMaxPoolOp{2, 2}, 6, 6, true, 4),
      step("conv1", conv1, 6, 12, true, 4),
      step("bn1", ChannelAffineOp{4, {1, 2, 3, 4}, {-1, -2, -3, -4}}, 12, 12, false, 4),
      step("spike1", LifOp{0.25f, 0.5f, LifReset::kSubtract}, 12, 12, false, 4),
      step("conv2", conv2, 12, 3, true, 3),
      step("spike2", LifOp{0.5f, 1.f, LifReset::kToZero}, 3, 3, false, 3),
      step("fc", LinearOp{3, 4, Pattern(12, -0.75f), {0, 1, 2, 3}, WeightPrecision::kF32, {}}, 3, 4, true, 3),
      step("spike3", LifOp{0.125f, 0.75f, LifReset::kToZero}, 4, 4, false, 3),
      step("rate", SpikeRateOp{}, 4, 4, true, 0),
      step("vote", VotingOp{2, 2}, 4, 2, false, 0),
  };
  for (uint32_t i = 0; i < plan.steps.size(); ++i) plan.steps[i].operands = {i};  // a chain
  plan.output = plan.num_values() - 1;
  return plan;
}

// A plan of one step, for byte-level surgery at known offsets (need not pass CheckPlan).
inline Plan OneStepPlan(Op op) {
  Plan plan;
  plan.inputs = {InputSpec{"", 1, 1, 1, false, 0, {}}};
  plan.steps = {Step{"", std::move(op), 1, 1, false, 0, {0}}};
  plan.output = 1;
  return plan;
}

// A static plan with every static op: x [2 nodes, 3 channels] and a feature input [2]:
// graph conv (factored) with relu+pool, standalone relu, pool, concat with the features, fully
// connected with sigmoid. Buffers planned by hand: values alternate between two buffers.
inline Plan SmallStaticPlan() {
  Plan plan;
  plan.is_static = true;
  plan.inputs = {InputSpec{"x", 2, 3, 0, false, 0, {}}, InputSpec{"joints", 0, 0, 0, false, 2, {}}};
  StaticGraphConvOp conv;
  conv.nodes = 2, conv.in_channels = 3, conv.out_channels = 4;
  conv.form = PropagationForm::kFactored;
  conv.left = CsrMatrix{2, 1, {0, 1, 2}, {0, 0}, {0.5f, 0.5f}};
  conv.right = CsrMatrix{1, 2, {0, 2}, {0, 1}, {1.f, 1.f}};
  conv.weight = Pattern(12, 0.5f);
  conv.bias = {0.f, 0.1f, 0.2f, 0.3f};
  conv.epilogue = Epilogue{Activation::kRelu, 2};
  FullyConnectedOp fc{4, 2, Pattern(8, -0.25f), {0.f, 1.f}, Epilogue{Activation::kSigmoid, 1}, WeightPrecision::kF32, {}};
  auto step = [](std::string name, Op op, uint32_t in, uint32_t out, std::vector<uint32_t> operands, uint32_t buffer) {
    return Step{std::move(name), std::move(op), in, out, false, 0, std::move(operands), buffer};
  };
  plan.steps = {
      step("conv", conv, 6, 4, {0}, 0),
      step("relu", ActivationOp{Activation::kRelu}, 4, 4, {2}, 1),
      step("pool", FeatureMaxPoolOp{2, 2}, 4, 2, {3}, 0),
      step("cat", ConcatOp{1}, 4, 4, {4, 1}, 1),
      step("fc", fc, 4, 2, {5}, 0),
  };
  plan.output = 6;
  plan.buffer_floats = {4, 4};
  return plan;
}

inline void PutU32(std::string& bytes, size_t offset, uint32_t value) {
  ASSERT_LE(offset + 4, bytes.size());
  for (int i = 0; i < 4; ++i) bytes[offset + i] = static_cast<char>((value >> (8 * i)) & 0xff);
}

inline std::vector<uint32_t> Bits(const std::vector<float>& v) {
  std::vector<uint32_t> bits(v.size());
  if (!v.empty()) std::memcpy(bits.data(), v.data(), v.size() * sizeof(float));
  return bits;
}

inline void ExpectMessageHas(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "expected \"" << part << "\" in: " << message;
  }
}

inline std::string DeserializeError(const std::string& bytes) {
  auto plan = DeserializePlan(bytes, kName);
  EXPECT_FALSE(plan.ok()) << "accepted " << bytes.size() << " bytes";
  if (plan.ok()) return "";
  EXPECT_EQ(plan.status().message().rfind(kName + ": ", 0), 0u) << plan.status().message();
  return plan.status().message();
}

// Field-by-field, floats by bit pattern.
template <class T>
constexpr bool IsStaticOpType = std::is_same_v<T, StaticGraphConvOp> || std::is_same_v<T, FullyConnectedOp> ||
                                std::is_same_v<T, ActivationOp> || std::is_same_v<T, FeatureMaxPoolOp> ||
                                std::is_same_v<T, ConcatOp>;

struct SameOp {
  const Op& other;
  std::string what;

  template <class T>
  const T* Other() const {
    const T* b = std::get_if<T>(&other);
    EXPECT_NE(b, nullptr) << what << ": op changed to " << OpName(other);
    return b;
  }
  // Static ops: the same alternative here; their fields are compared byte for byte by the
  // static round-trip test (serialize, read, serialize again).
  template <class T, std::enable_if_t<IsStaticOpType<T>, int> = 0>
  void operator()(const T&) const { Other<T>(); }
  void operator()(const TemporalMaxPoolOp& a) const {
    if (const auto* b = Other<TemporalMaxPoolOp>()) {
      EXPECT_EQ(a.window, b->window) << what;
      EXPECT_EQ(a.stride, b->stride) << what;
    }
  }
  void operator()(const GraphConvOp& a) const {
    const auto* b = Other<GraphConvOp>();
    if (!b) return;
    EXPECT_EQ(a.nodes, b->nodes) << what;
    EXPECT_EQ(a.in_channels, b->in_channels) << what;
    EXPECT_EQ(a.out_channels, b->out_channels) << what;
    EXPECT_EQ(a.hops, b->hops) << what;
    EXPECT_EQ(a.pool_window, b->pool_window) << what;
    EXPECT_EQ(a.pool_stride, b->pool_stride) << what;
    EXPECT_EQ(a.strategy, b->strategy) << what;
    EXPECT_EQ(a.propagation.rows, b->propagation.rows) << what;
    EXPECT_EQ(a.propagation.cols, b->propagation.cols) << what;
    EXPECT_EQ(a.propagation.row_begin, b->propagation.row_begin) << what;
    EXPECT_EQ(a.propagation.column, b->propagation.column) << what;
    EXPECT_EQ(Bits(a.propagation.value), Bits(b->propagation.value)) << what;
    EXPECT_EQ(Bits(a.hop_weights), Bits(b->hop_weights)) << what;
    EXPECT_EQ(Bits(a.bias), Bits(b->bias)) << what;
    EXPECT_EQ(Bits(a.event_columns), Bits(b->event_columns)) << what;
  }
  void operator()(const ChannelAffineOp& a) const {
    if (const auto* b = Other<ChannelAffineOp>()) {
      EXPECT_EQ(a.channels, b->channels) << what;
      EXPECT_EQ(Bits(a.scale), Bits(b->scale)) << what;
      EXPECT_EQ(Bits(a.shift), Bits(b->shift)) << what;
    }
  }
  void operator()(const LifOp& a) const {
    if (const auto* b = Other<LifOp>()) {
      EXPECT_EQ(Bits({a.decay, a.threshold}), Bits({b->decay, b->threshold})) << what;
      EXPECT_EQ(a.reset, b->reset) << what;
    }
  }
  void operator()(const LinearOp& a) const {
    if (const auto* b = Other<LinearOp>()) {
      EXPECT_EQ(a.in_features, b->in_features) << what;
      EXPECT_EQ(a.out_features, b->out_features) << what;
      EXPECT_EQ(Bits(a.weight_by_input), Bits(b->weight_by_input)) << what;
      EXPECT_EQ(Bits(a.bias), Bits(b->bias)) << what;
      EXPECT_EQ(a.precision, b->precision) << what;
      EXPECT_EQ(a.low.bf16, b->low.bf16) << what;
      EXPECT_EQ(a.low.int8, b->low.int8) << what;
      EXPECT_EQ(Bits(a.low.scale), Bits(b->low.scale)) << what;
    }
  }
  void operator()(const SpikeRateOp&) const { Other<SpikeRateOp>(); }
  void operator()(const VotingOp& a) const {
    if (const auto* b = Other<VotingOp>()) {
      EXPECT_EQ(a.num_classes, b->num_classes) << what;
      EXPECT_EQ(a.group_size, b->group_size) << what;
    }
  }
};

inline void ExpectSamePlan(const Plan& a, const Plan& b) {
  EXPECT_EQ(a.version, b.version);
  EXPECT_EQ(a.model_name, b.model_name);
  EXPECT_EQ(a.producer, b.producer);
  EXPECT_EQ(a.inputs[0].name, b.inputs[0].name);
  EXPECT_EQ(a.inputs[0].taxels, b.inputs[0].taxels);
  EXPECT_EQ(a.inputs[0].channels, b.inputs[0].channels);
  EXPECT_EQ(a.inputs[0].time_bins, b.inputs[0].time_bins);
  EXPECT_EQ(a.inputs[0].binary, b.inputs[0].binary);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t i = 0; i < a.steps.size(); ++i) {
    const std::string what = "step " + std::to_string(i) + " '" + a.steps[i].name + "'";
    EXPECT_EQ(a.steps[i].name, b.steps[i].name) << what;
    EXPECT_EQ(a.steps[i].in_width, b.steps[i].in_width) << what;
    EXPECT_EQ(a.steps[i].out_width, b.steps[i].out_width) << what;
    EXPECT_EQ(a.steps[i].binary_input, b.steps[i].binary_input) << what;
    EXPECT_EQ(a.steps[i].time_steps_out, b.steps[i].time_steps_out) << what;
    std::visit(SameOp{b.steps[i].op, what}, a.steps[i].op);
  }
}

// The small plan with its linear layer stored as int8 (one scale per output).
inline void MakeLinearInt8(Plan& p) {
  auto& l = std::get<LinearOp>(p.steps[6].op);
  l.precision = WeightPrecision::kInt8;
  l.low.int8 = {1, -2, 3, -4, 5, -6, 7, -8, 9, -10, 127, -127};
  l.low.scale = {0.5f, 0.25f, 0.125f, 1.f};
  l.weight_by_input.clear();
}

}  // namespace taxel::plan
