// Plan files: exact round trip of every op kind, refusal of damaged files (never a crash), the
// plan checker's rules, and atomic writes.
#include "plan/plan_io.h"

#include <gtest/gtest.h>

#include "tests/temp_dir.h"
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "support/tensor_io.h"

namespace taxel::plan {
namespace {

const std::string kName = "tiny.taxelplan";

std::vector<float> Pattern(size_t n, float start) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = start + 0.125f * static_cast<float>(i) * (i % 2 ? -1.f : 1.f);
  return v;
}

// A small plan that passes CheckPlan and holds every op kind (both conv strategies, a fused pool).
Plan SmallPlan() {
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
Plan OneStepPlan(Op op) {
  Plan plan;
  plan.inputs = {InputSpec{"", 1, 1, 1, false, 0, {}}};
  plan.steps = {Step{"", std::move(op), 1, 1, false, 0, {0}}};
  plan.output = 1;
  return plan;
}

// A static plan with every static op: x [2 nodes, 3 channels] and a feature input [2]:
// graph conv (factored) with relu+pool, standalone relu, pool, concat with the features, fully
// connected with sigmoid. Buffers planned by hand: values alternate between two buffers.
Plan SmallStaticPlan() {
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

void PutU32(std::string& bytes, size_t offset, uint32_t value) {
  ASSERT_LE(offset + 4, bytes.size());
  for (int i = 0; i < 4; ++i) bytes[offset + i] = static_cast<char>((value >> (8 * i)) & 0xff);
}

std::vector<uint32_t> Bits(const std::vector<float>& v) {
  std::vector<uint32_t> bits(v.size());
  if (!v.empty()) std::memcpy(bits.data(), v.data(), v.size() * sizeof(float));
  return bits;
}

void ExpectMessageHas(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "expected \"" << part << "\" in: " << message;
  }
}

std::string DeserializeError(const std::string& bytes) {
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

void ExpectSamePlan(const Plan& a, const Plan& b) {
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

// ---------------------------------------------------------------------------------------------
// Round trip.

TEST(PlanFile, SmallPlanHoldsEveryOpKind) {
  std::set<size_t> kinds;
  for (const Step& step : SmallPlan().steps) kinds.insert(step.op.index());
  for (const Step& step : SmallStaticPlan().steps) kinds.insert(step.op.index());
  EXPECT_EQ(kinds.size(), std::variant_size_v<Op>);
  const Status checked = CheckPlan(SmallPlan(), kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
  const Status checked_static = CheckPlan(SmallStaticPlan(), kName);
  EXPECT_TRUE(checked_static.ok()) << checked_static.message();
}

TEST(PlanFile, RoundTripIsExact) {
  const Plan original = SmallPlan();
  const std::string bytes = SerializePlan(original);
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
  EXPECT_EQ(SerializePlan(*read), bytes);
  const Status checked = CheckPlan(*read, kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
}

// The small plan's linear step (3 -> 4) in int8, or its static fully connected step in bf16.
void MakeLinearInt8(Plan& p) {
  auto& l = std::get<LinearOp>(p.steps[6].op);
  l.precision = WeightPrecision::kInt8;
  l.low.int8 = {1, -2, 3, -4, 5, -6, 7, -8, 9, -10, 127, -127};
  l.low.scale = {0.5f, 0.25f, 0.125f, 1.f};
  l.weight_by_input.clear();
}

TEST(PlanFile, LowPrecisionWeightsRoundTripExactly) {
  Plan original = SmallPlan();
  MakeLinearInt8(original);
  ASSERT_TRUE(CheckPlan(original, kName).ok()) << CheckPlan(original, kName).message();
  const std::string bytes = SerializePlan(original);
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
  EXPECT_EQ(SerializePlan(*read), bytes);
}

TEST(PlanFileRejects, BadWeightPrecision) {
  Plan plan = SmallPlan();
  std::get<LinearOp>(plan.steps[6].op).precision = static_cast<WeightPrecision>(3);
  ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                   {"expected a weight precision 0..2 (f32, bf16, int8), found 3"});
}

TEST(PlanFile, StartsWithMagicAndLittleEndianVersion) {
  const std::string bytes = SerializePlan(SmallPlan());
  ASSERT_GE(bytes.size(), 12u);
  EXPECT_EQ(bytes.substr(0, 8), "TAXELPLN");
  EXPECT_EQ(bytes.substr(8, 4), std::string("\x05\x00\x00\x00", 4));
}

TEST(PlanFile, EmptyStringsAndVectorsRoundTrip) {
  const Plan original = OneStepPlan(GraphConvOp{});
  auto read = DeserializePlan(SerializePlan(original), kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(original, *read);
}

// ---------------------------------------------------------------------------------------------
// Damaged files.

TEST(PlanFileRejects, BadMagic) {
  std::string flipped = SerializePlan(SmallPlan());
  flipped[3] = 'Q';
  for (const std::string& bytes : {std::string(), std::string("TAXEL"), flipped,
                                   std::string("\x93NUMPY\x01\x00", 8)}) {
    ExpectMessageHas(DeserializeError(bytes), {"not a taxel plan (expected the magic bytes TAXELPLN)"});
  }
}

TEST(PlanFileRejects, OtherVersionNamesBoth) {
  Plan newer = SmallPlan();
  newer.version = 6;
  ExpectMessageHas(DeserializeError(SerializePlan(newer)),
                   {"plan version 6, this executor reads version 5"});
  std::string zero = SerializePlan(SmallPlan());
  PutU32(zero, 8, 0);
  ExpectMessageHas(DeserializeError(zero), {"plan version 0, this executor reads version 5"});
  Plan older = SmallPlan();
  older.version = 1;  // the chain format before steps named their operands
  ExpectMessageHas(DeserializeError(SerializePlan(older)),
                   {"plan version 1, this executor reads version 5", "compile the model again"});
  Plan chain_only = SmallPlan();
  chain_only.version = 3;  // spiking plans were chains: plans written before then are compiled again
  ExpectMessageHas(DeserializeError(SerializePlan(chain_only)),
                   {"plan version 3, this executor reads version 5", "compile the model again"});
  Plan f32_only = SmallPlan();
  f32_only.version = 4;  // weights were f32 only: the linear records lack their precision
  ExpectMessageHas(DeserializeError(SerializePlan(f32_only)),
                   {"plan version 4, this executor reads version 5", "compile the model again"});
}

TEST(PlanFileRejects, EveryPrefixIsAnError) {
  const std::string bytes = SerializePlan(SmallPlan());
  for (size_t n = 0; n < bytes.size(); ++n) {
    const std::string message = DeserializeError(bytes.substr(0, n));
    ASSERT_FALSE(message.empty()) << "prefix of " << n << " bytes";
    ExpectMessageHas(message, {n < 8 ? "not a taxel plan" : "truncated plan"});
  }
}

// Offsets are file offsets: magic (8), version (4), then the model name's length (4) and bytes.
TEST(PlanFileRejects, TruncationNamesTheFileOffset) {
  Plan plan = SmallPlan();
  plan.model_name = "m";
  const std::string bytes = SerializePlan(plan);
  ExpectMessageHas(DeserializeError(bytes.substr(0, 10)),
                   {kName + ": at byte 8: truncated plan: version needs 4 bytes, 2 remain"});
  ExpectMessageHas(DeserializeError(bytes.substr(0, 14)),
                   {kName + ": at byte 12: truncated plan: model name needs 4 bytes, 2 remain"});
  ExpectMessageHas(DeserializeError(bytes.substr(0, 16)),
                   {kName + ": at byte 16: truncated plan: model name needs 1 bytes, 0 remain"});
}

TEST(PlanFileRejects, TrailingBytes) {
  const std::string bytes = SerializePlan(SmallPlan());
  for (const std::string& extra : {std::string(1, '\0'), std::string(4, '\0'), std::string("x")}) {
    ExpectMessageHas(DeserializeError(bytes + extra), {"unexpected bytes after the buffer sizes"});
  }
}

TEST(PlanFileRejects, UnknownOpTag) {
  // A lone spike_rate step's 4-byte op tag is followed by the output value and an empty
  // buffer-size vector (4 bytes each).
  const std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  ASSERT_TRUE(DeserializePlan(bytes, kName).ok());
  for (uint32_t tag : {0u, 13u, 0xffffffffu}) {
    std::string damaged = bytes;
    PutU32(damaged, damaged.size() - 12, tag);
    ExpectMessageHas(DeserializeError(damaged), {"expected an op tag 1..12, found " + std::to_string(tag)});
  }
}

TEST(PlanFileRejects, BadConvStrategy) {
  for (uint32_t strategy : {0u, 4u}) {
    Plan plan = SmallPlan();
    std::get<GraphConvOp>(plan.steps[1].op).strategy = static_cast<ConvStrategy>(strategy);
    ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                     {"expected a conv strategy 1..3, found " + std::to_string(strategy)});
  }
}

TEST(PlanFileRejects, BadLifReset) {
  for (uint32_t reset : {0u, 3u}) {
    Plan plan = SmallPlan();
    std::get<LifOp>(plan.steps[3].op).reset = static_cast<LifReset>(reset);
    ExpectMessageHas(DeserializeError(SerializePlan(plan)),
                     {"expected a LIF reset 1..2, found " + std::to_string(reset)});
  }
}

TEST(PlanFileRejects, AbsurdStepCount) {
  // Empty names: magic 8, version 4, two empty strings 8, static flag 4, input count 4, one
  // input (empty name 4, five fields 20, data-field count 4) -> step count at 56.
  std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(bytes, 56, 5000);
  ExpectMessageHas(DeserializeError(bytes), {"expected at most 4096 steps, found 5000"});
}

TEST(PlanFileRejects, AbsurdInputFieldCount) {
  std::string bytes = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(bytes, 52, 5000);
  ExpectMessageHas(DeserializeError(bytes), {"input '': expected at most 16 fields, found 5000"});
}

TEST(PlanFile, InputDataFieldsRoundTrip) {
  Plan plan = SmallPlan();
  plan.inputs[0].fields = {"tactile", "positions"};
  auto read = DeserializePlan(SerializePlan(plan), "fields.taxelplan");
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(read->inputs[0].fields, (std::vector<std::string>{"tactile", "positions"}));
}

TEST(PlanFileRejects, AbsurdLengthsAreTruncationNotAllocation) {
  std::string name = SerializePlan(OneStepPlan(SpikeRateOp{}));
  PutU32(name, 12, 0xffffffffu);
  ExpectMessageHas(DeserializeError(name), {"at byte 16: truncated plan: model name needs 4294967295 bytes"});

  // A linear step with no weights ends with the bias vector's element count, then its precision
  // and three empty low-precision vectors (16 bytes), then the output value and the empty
  // buffer-size vector.
  std::string bias = SerializePlan(OneStepPlan(LinearOp{}));
  PutU32(bias, bias.size() - 28, 0xffffffffu);
  ExpectMessageHas(DeserializeError(bias), {"truncated plan: bias needs 17179869180 bytes, 24 remain"});
}

// ---------------------------------------------------------------------------------------------
// CheckPlan: each rule, on a mutation of the small plan.

struct CheckCase {
  std::string name;
  std::function<void(Plan&)> mutate;
  std::vector<std::string> expected;
};

void PrintTo(const CheckCase& c, std::ostream* os) { *os << c.name; }

template <class T>
T& OpAt(Plan& plan, size_t step) {
  return std::get<T>(plan.steps[step].op);
}

std::vector<CheckCase> CheckCases() {
  const std::string conv1 = "step 1 'conv1' (graph_conv)";
  return {
      {"empty_plan", [](Plan& p) { p.steps.clear(); }, {"expected at least one step, found none"}},
      {"input_without_taxels", [](Plan& p) { p.inputs[0].taxels = 0; },
       {"expected an input of 1..16777216 values per bin and 1..1048576 bins, found 0 taxels x 2 channels x 8 bins"}},
      {"input_without_time_bins", [](Plan& p) { p.inputs[0].time_bins = 0; }, {"found 3 taxels x 2 channels x 0 bins"}},
      {"input_absurd_time_bins", [](Plan& p) { p.inputs[0].time_bins = 1u << 21; }, {"x 2097152 bins"}},
      {"first_width_not_input", [](Plan& p) { p.steps[0].in_width = 5; },
       {"step 0 'pool' (temporal_max_pool): expected input width 6 (its operands' widths), found 5"}},
      {"widths_not_chaining", [](Plan& p) { p.steps[2].in_width = 13; },
       {"step 2 'bn1' (batch_norm): expected input width 12 (its operands' widths), found 13"}},
      {"empty_output", [](Plan& p) { p.steps[3].out_width = 0; }, {"step 3 'spike1' (lif): expected an output width of 1..16777216, found 0"}},
      {"lif_changes_width", [](Plan& p) { p.steps[3].out_width = 11; },
       {"step 3 'spike1' (lif), output width: expected 12 values, found 11"}},
      {"pool_window_zero", [](Plan& p) { OpAt<TemporalMaxPoolOp>(p, 0).window = 0; },
       {"step 0 'pool' (temporal_max_pool): expected a window of 1..8 steps and a stride >= 1, found window 0, stride 2"}},
      {"pool_stride_zero", [](Plan& p) { OpAt<TemporalMaxPoolOp>(p, 0).stride = 0; },
       {"step 0 'pool' (temporal_max_pool): expected a window of 1..8 steps and a stride >= 1, found window 2, stride 0"}},
      {"pool_window_longer_than_input", [](Plan& p) { OpAt<TemporalMaxPoolOp>(p, 0).window = 9; },
       {"step 0 'pool' (temporal_max_pool): expected a window of 1..8 steps", "found window 9"}},
      {"time_steps_not_following", [](Plan& p) { p.steps[2].time_steps_out += 1; },
       {"step 2 'bn1' (batch_norm): expected 4 output time steps, found 5"}},
      {"binary_flag_contradicting", [](Plan& p) { p.steps[2].binary_input = true; },
       {"step 2 'bn1' (batch_norm): expected a real-valued input (from the steps before), found it marked binary"}},
      {"conv_nodes_not_matching_width", [](Plan& p) { OpAt<GraphConvOp>(p, 1).nodes = 4; },
       {conv1 + ", input width: expected 8 values, found 6"}},
      {"conv_too_many_hops", [](Plan& p) { OpAt<GraphConvOp>(p, 1).hops = 65; },
       {conv1 + ": expected nodes*channels <= 16777216, hops <= 64", "found 3 nodes, 2 -> 4 channels, 65 hops"}},
      {"conv_bias_size", [](Plan& p) { OpAt<GraphConvOp>(p, 1).bias.pop_back(); },
       {conv1 + ", bias: expected 4 values, found 3"}},
      {"conv_hop_weights_size", [](Plan& p) { OpAt<GraphConvOp>(p, 1).hop_weights.push_back(0); },
       {conv1 + ", hop weights: expected 16 values, found 17"}},
      {"propagation_not_nodes_square", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.cols = 2; },
       {conv1 + ": propagation: expected 3 x 3, found 3 x 2"}},
      {"csr_row_begin_size", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.row_begin.pop_back(); },
       {conv1 + ", row_begin: expected 4 values, found 3"}},
      {"csr_value_size", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.value.pop_back(); },
       {conv1 + ", value: expected 5 values, found 4"}},
      {"csr_not_starting_at_zero", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.row_begin[0] = 1; },
       {conv1 + ": row_begin does not span the column array"}},
      {"csr_not_ending_at_columns", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.row_begin[3] = 4; },
       {conv1 + ": row_begin does not span the column array"}},
      {"csr_row_begin_decreasing", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.row_begin = {0, 3, 2, 5}; },
       {conv1 + ": row_begin decreases"}},
      {"csr_column_out_of_range", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.column[4] = 3; },
       {conv1 + ": column index 3 out of range"}},
      {"fused_pool_stride_zero", [](Plan& p) { OpAt<GraphConvOp>(p, 4).pool_stride = 0; },
       {"step 4 'conv2' (pool+graph_conv): expected a window of 1..4 steps and a stride >= 1, found window 2, stride 0"}},
      {"event_columns_size", [](Plan& p) { OpAt<GraphConvOp>(p, 4).event_columns.pop_back(); },
       {"step 4 'conv2' (pool+graph_conv), event columns: expected 36 values, found 35"}},
      {"affine_scale_size", [](Plan& p) { OpAt<ChannelAffineOp>(p, 2).scale.pop_back(); },
       {"step 2 'bn1' (batch_norm), scale: expected 4 values, found 3"}},
      {"affine_shift_size", [](Plan& p) { OpAt<ChannelAffineOp>(p, 2).shift.push_back(0); },
       {"step 2 'bn1' (batch_norm), shift: expected 4 values, found 5"}},
      {"affine_channels_not_dividing_width", [](Plan& p) { OpAt<ChannelAffineOp>(p, 2).channels = 5; },
       {"step 2 'bn1' (batch_norm): width 12 is not a multiple of the channels"}},
      {"affine_zero_channels", [](Plan& p) { OpAt<ChannelAffineOp>(p, 2).channels = 0; },
       {"step 2 'bn1' (batch_norm): width 12 is not a multiple of the channels"}},
      {"linear_in_features", [](Plan& p) { OpAt<LinearOp>(p, 6).in_features = 4; },
       {"step 6 'fc' (linear), input width: expected 4 values, found 3"}},
      {"linear_weight_size", [](Plan& p) { OpAt<LinearOp>(p, 6).weight_by_input.pop_back(); },
       {"step 6 'fc' (linear), weight: expected 12 values, found 11"}},
      {"linear_bias_size", [](Plan& p) { OpAt<LinearOp>(p, 6).bias.pop_back(); },
       {"step 6 'fc' (linear), bias: expected 4 values, found 3"}},
      {"int8_linear_keeping_f32_weights",
       [](Plan& p) {
         const std::vector<float> w = OpAt<LinearOp>(p, 6).weight_by_input;
         MakeLinearInt8(p);
         OpAt<LinearOp>(p, 6).weight_by_input = w;
       },
       {"step 6 'fc' (linear), weight of a step stored as int8: expected 0 values, found 12"}},
      {"int8_linear_weight_size", [](Plan& p) { MakeLinearInt8(p), OpAt<LinearOp>(p, 6).low.int8.pop_back(); },
       {"step 6 'fc' (linear), int8 weight: expected 12 values, found 11"}},
      {"int8_linear_scale_size", [](Plan& p) { MakeLinearInt8(p), OpAt<LinearOp>(p, 6).low.scale.pop_back(); },
       {"step 6 'fc' (linear), int8 scale: expected 4 values, found 3"}},
      {"int8_linear_minus_128", [](Plan& p) { MakeLinearInt8(p), OpAt<LinearOp>(p, 6).low.int8[5] = -128; },
       {"step 6 'fc' (linear): expected int8 weights in [-127, 127] (symmetric), found -128 at 5"}},
      {"int8_linear_nan_scale", [](Plan& p) { MakeLinearInt8(p), OpAt<LinearOp>(p, 6).low.scale[2] = std::nanf(""); },
       {"step 6 'fc' (linear): expected finite int8 scales >= 0, found nan for output 2"}},
      {"int8_linear_negative_scale", [](Plan& p) { MakeLinearInt8(p), OpAt<LinearOp>(p, 6).low.scale[0] = -1.f; },
       {"step 6 'fc' (linear): expected finite int8 scales >= 0, found -1.000000 for output 0"}},
      {"f32_linear_with_bf16_weights", [](Plan& p) { OpAt<LinearOp>(p, 6).low.bf16.assign(12, 0); },
       {"step 6 'fc' (linear), bf16 weight of a step stored as f32: expected 0 values, found 12"}},
      {"bf16_linear_infinite_weight",
       [](Plan& p) {
         auto& l = OpAt<LinearOp>(p, 6);
         l.precision = WeightPrecision::kBf16;
         l.weight_by_input.clear();
         l.low.bf16.assign(12, 0x3f80);  // 1.0
         l.low.bf16[7] = 0x7f80;         // +inf
       },
       {"step 6 'fc' (linear): expected finite bf16 weights, found a non-finite one at 7"}},
      {"linear_precision_out_of_range",
       [](Plan& p) { OpAt<LinearOp>(p, 6).precision = static_cast<WeightPrecision>(9); },
       {"step 6 'fc' (linear): expected a weight precision 0..2 (f32, bf16, int8), found 9"}},
      {"no_readout", [](Plan& p) { p.steps.resize(8); },
       {"expected the last step 'spike3' to be a readout (spike_rate or voting), found lif"}},
      {"voting_not_after_spike_rate",
       [](Plan& p) {
         p.steps.erase(p.steps.begin() + 8);
         p.steps[8].operands = {8};  // spike3's spikes
       },
       {"step 8 'vote' (voting): voting needs rates (after spike_rate)"}},
      {"voting_after_voting",
       [](Plan& p) { p.steps.push_back(Step{"vote2", VotingOp{2, 1}, 2, 2, false, 0, {10}}); },
       {"step 10 'vote2' (voting): voting needs rates (after spike_rate), found voting after voting"}},
      {"spike_rate_after_readout",
       [](Plan& p) { p.steps.insert(p.steps.begin() + 9, Step{"rate2", SpikeRateOp{}, 4, 4, false, 0, {9}}); },
       {"step 9 'rate2' (spike_rate): only voting may follow the readout"}},
      {"lif_after_readout",
       [](Plan& p) { p.steps.push_back(Step{"late", LifOp{0.5f, 1.f, LifReset::kToZero}, 2, 2, false, 0, {10}}); },
       {"step 10 'late' (lif): only voting may follow the readout"}},
      {"voting_empty_groups", [](Plan& p) { OpAt<VotingOp>(p, 9).group_size = 0; },
       {"step 9 'vote' (voting): empty voting groups"}},
      {"voting_groups_not_covering_rates", [](Plan& p) { OpAt<VotingOp>(p, 9) = VotingOp{1, 2}; },
       {"step 9 'vote' (voting), input width: expected 2 values, found 4"}},
      // A hop-order conv carrying event columns would be read by the fan-out count past its end.
      {"event_columns_on_a_hop_order", [](Plan& p) { OpAt<GraphConvOp>(p, 1).event_columns = {1.f, 2.f}; },
       {conv1 + ": expected no event columns for the hops-on-inputs order, found 2 values"}},
      {"lif_nan_threshold", [](Plan& p) { OpAt<LifOp>(p, 3).threshold = std::nanf(""); },
       {"step 3 'spike1' (lif): expected a decay in [0, 1] and a finite threshold > 0, found decay 0.250000, threshold nan"}},
      {"lif_infinite_threshold", [](Plan& p) { OpAt<LifOp>(p, 3).threshold = INFINITY; },
       {"step 3 'spike1' (lif): expected a decay in [0, 1] and a finite threshold > 0", "threshold inf"}},
      {"lif_negative_threshold", [](Plan& p) { OpAt<LifOp>(p, 3).threshold = -1.f; },
       {"step 3 'spike1' (lif): expected a decay in [0, 1]", "threshold -1.000000"}},
      {"lif_decay_above_one", [](Plan& p) { OpAt<LifOp>(p, 5).decay = 1.5f; },
       {"step 5 'spike2' (lif): expected a decay in [0, 1]", "found decay 1.500000"}},
      {"lif_nan_decay", [](Plan& p) { OpAt<LifOp>(p, 5).decay = std::nanf(""); }, {"found decay nan"}},
      {"nan_linear_weight", [](Plan& p) { OpAt<LinearOp>(p, 6).weight_by_input[5] = std::nanf(""); },
       {"step 6 'fc' (linear), weight[5]: expected a finite number, found nan"}},
      {"infinite_hop_weight", [](Plan& p) { OpAt<GraphConvOp>(p, 1).hop_weights[0] = -INFINITY; },
       {conv1 + ", hop weights[0]: expected a finite number, found -inf"}},
      {"nan_graph_value", [](Plan& p) { OpAt<GraphConvOp>(p, 1).propagation.value[2] = std::nanf(""); },
       {conv1 + ", value[2]: expected a finite number, found nan"}},
      {"nan_event_column", [](Plan& p) { OpAt<GraphConvOp>(p, 4).event_columns[7] = std::nanf(""); },
       {"step 4 'conv2' (pool+graph_conv), event columns[7]: expected a finite number"}},
      {"infinite_affine_shift", [](Plan& p) { OpAt<ChannelAffineOp>(p, 2).shift[1] = INFINITY; },
       {"step 2 'bn1' (batch_norm), shift[1]: expected a finite number, found inf"}},
  };
}

class CheckPlanRejects : public ::testing::TestWithParam<CheckCase> {};

TEST_P(CheckPlanRejects, NamesStepAndValues) {
  Plan plan = SmallPlan();
  GetParam().mutate(plan);
  const Status status = CheckPlan(plan, kName);
  ASSERT_FALSE(status.ok()) << "accepted a plan that breaks the rule";
  EXPECT_EQ(status.message().rfind(kName + ": ", 0), 0u) << status.message();
  ExpectMessageHas(status.message(), GetParam().expected);
}

INSTANTIATE_TEST_SUITE_P(Rules, CheckPlanRejects, ::testing::ValuesIn(CheckCases()),
                         [](const auto& info) { return info.param.name; });

// Each step within its own bounds, all of them together beyond what a stream may allocate: a
// 167 KB plan once asked NewStream for 786 GB.
TEST(CheckPlan, WholeStreamStateIsBounded) {
  Plan plan;
  plan.model_name = "huge";
  plan.inputs = {InputSpec{"events", 1u << 23, 2, 1u << 20, true, 0, {}}};
  const uint32_t width = 1u << 24;
  plan.steps = {Step{"pool", TemporalMaxPoolOp{1024, 1}, width, width, true, (1u << 20) - 1023, {0}, 0}};
  plan.output = 1;
  ExpectMessageHas(CheckPlan(plan, kName).message(),
                   {"step 0 'pool' (temporal_max_pool): the plan's streaming state passes 1024 MiB (the limit)"});
}

TEST(CheckPlan, ReadoutWithoutVotingIsComplete) {
  Plan plan = SmallPlan();
  plan.steps.pop_back();
  plan.output = plan.num_values() - 1;
  const Status status = CheckPlan(plan, kName);
  EXPECT_TRUE(status.ok()) << status.message();
  EXPECT_EQ(plan.num_outputs(), 4u);
}

// ---------------------------------------------------------------------------------------------
// Plan files on disk.

using testing::TempDir;

TEST(PlanFileOnDisk, WriteThenRead) {
  TempDir dir;
  const Status written = WritePlanFile(SmallPlan(), dir.file("tiny.taxelplan"));
  ASSERT_TRUE(written.ok()) << written.message();
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"tiny.taxelplan"}));  // no temporary left
  auto read = ReadPlanFile(dir.file("tiny.taxelplan"));
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(SmallPlan(), *read);
}

TEST(PlanFileOnDisk, LargeVectorsAreWrittenAsTheBytesSerializePlanGives) {
  // The file is written in pieces (views of vectors of 4 KiB and more, small fields in between):
  // its bytes must be SerializePlan's, for weights of every element size.
  Plan plan = SmallPlan();
  auto& l = std::get<LinearOp>(plan.steps[6].op);
  l.precision = WeightPrecision::kBf16;
  l.weight_by_input.clear();
  l.low.bf16.assign(12, 0x3f80);
  plan.steps[6].name = std::string(5000, 'n');  // a long string field between the views
  auto& conv = std::get<GraphConvOp>(plan.steps[1].op);
  conv.hop_weights.resize(4000, 0.5f);  // mismatched sizes are the checker's business, not the writer's
  TempDir dir;
  ASSERT_TRUE(WritePlanFile(plan, dir.file("big.taxelplan")).ok());
  std::ifstream in(dir.file("big.taxelplan"), std::ios::binary);
  const std::string on_disk((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(on_disk, SerializePlan(plan));
}

TEST(PlanFileOnDisk, OverwriteReplacesTheWholeFile) {
  TempDir dir;
  ASSERT_TRUE(WritePlanFile(SmallPlan(), dir.file("p")).ok());
  const Plan smaller = OneStepPlan(SpikeRateOp{});
  ASSERT_TRUE(WritePlanFile(smaller, dir.file("p")).ok());
  auto read = ReadPlanFile(dir.file("p"));
  ASSERT_TRUE(read.ok()) << read.status().message();
  ExpectSamePlan(smaller, *read);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"p"}));
}

TEST(PlanFileOnDisk, MissingDirectoryFailsWithoutCreatingFiles) {
  TempDir dir;
  const Status status = WritePlanFile(SmallPlan(), dir.file("missing/tiny.taxelplan"));
  ASSERT_FALSE(status.ok());
  ExpectMessageHas(status.message(), {dir.file("missing/tiny.taxelplan")});
  EXPECT_TRUE(dir.entries().empty());
}

TEST(PlanFileOnDisk, FailedRenameLeavesNoTemporary) {
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "p");  // a directory where the file should go
  ASSERT_FALSE(WritePlanFile(SmallPlan(), dir.file("p")).ok());
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"p"}));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path() / "p"));
}

TEST(PlanFileOnDisk, ReadErrorsNameThePath) {
  TempDir dir;
  auto missing = ReadPlanFile(dir.file("absent"));
  ASSERT_FALSE(missing.ok());
  ExpectMessageHas(missing.status().message(), {dir.file("absent")});

  ASSERT_TRUE(WriteFileAtomically(dir.file("cut"), SerializePlan(SmallPlan()).substr(0, 30)).ok());
  auto cut = ReadPlanFile(dir.file("cut"));
  ASSERT_FALSE(cut.ok());
  ExpectMessageHas(cut.status().message(), {dir.file("cut") + ": at byte ", "truncated plan"});
}

// ---------------------------------------------------------------------------------------------
// Static plans.

TEST(StaticPlanFile, RoundTripIsExact) {
  const std::string bytes = SerializePlan(SmallStaticPlan());
  auto read = DeserializePlan(bytes, kName);
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_TRUE(read->is_static);
  EXPECT_EQ(read->inputs.size(), 2u);
  EXPECT_EQ(read->inputs[1].features, 2u);
  EXPECT_EQ(read->buffer_floats, (std::vector<uint32_t>{4, 4}));
  EXPECT_EQ(read->steps[3].operands, (std::vector<uint32_t>{4, 1}));
  EXPECT_EQ(SerializePlan(*read), bytes);
  const Status checked = CheckPlan(*read, kName);
  EXPECT_TRUE(checked.ok()) << checked.message();
}

TEST(StaticPlanFile, BadEnumsAreRejected) {
  Plan form = SmallStaticPlan();
  std::get<StaticGraphConvOp>(form.steps[0].op).form = static_cast<PropagationForm>(7);
  ExpectMessageHas(DeserializeError(SerializePlan(form)), {"expected a propagation form 1..3, found 7"});
  Plan act = SmallStaticPlan();
  std::get<ActivationOp>(act.steps[1].op).activation = static_cast<Activation>(5);
  ExpectMessageHas(DeserializeError(SerializePlan(act)), {"expected an activation 0..2, found 5"});
}

class StaticCheckPlanRejects : public ::testing::TestWithParam<CheckCase> {};

TEST_P(StaticCheckPlanRejects, NamesStepAndValues) {
  const CheckCase& c = GetParam();
  Plan plan = SmallStaticPlan();
  c.mutate(plan);
  const Status status = CheckPlan(plan, kName);
  ASSERT_FALSE(status.ok()) << "accepted a plan that breaks the rule";
  ExpectMessageHas(status.message(), c.expected);
}

std::vector<CheckCase> StaticCheckCases() {
  return {
      {"operand_not_yet_defined", [](Plan& p) { p.steps[1].operands = {3}; },
       {"step 1 'relu' (relu): expected operands defined before it (values below 3), found 3"}},
      {"no_operand", [](Plan& p) { p.steps[1].operands.clear(); }, {"step 1 'relu' (relu): expected one operand, found 0"}},
      {"two_operands_not_concat", [](Plan& p) { p.steps[1].operands = {2, 2}; },
       {"step 1 'relu' (relu): expected one operand, found 2"}},
      {"in_width_not_operands", [](Plan& p) { p.steps[3].in_width = 3; },
       {"step 3 'cat' (concat): expected input width 4 (its operands' widths), found 3"}},
      {"overwrites_live_value", [](Plan& p) { p.steps[2].buffer = 1; },
       {"step 2 'pool' writes buffer 1, which holds value 3 still read by step 2"}},
      {"output_overwritten", [](Plan& p) { p.output = 4, p.steps[4].buffer = 0; },
       {"writes buffer 0, which holds value 4"}},
      {"buffer_too_small", [](Plan& p) { p.buffer_floats[0] = 1; },
       {"step 0 'conv' (static_graph_conv): expected a buffer below 2 holding at least 4 floats, found buffer 0"}},
      {"buffer_out_of_range", [](Plan& p) { p.steps[0].buffer = 9; }, {"expected a buffer below 2"}},
      {"no_buffers", [](Plan& p) { p.buffer_floats.clear(); }, {"expected 1..4096 buffers, found 0"}},
      {"absurd_buffers", [](Plan& p) { p.buffer_floats[0] = 0xffffffffu, p.buffer_floats[1] = 0xffffffffu; },
       {"buffer floats per sample, found 8589934590"}},
      {"output_is_input", [](Plan& p) { p.output = 1; }, {"expected the output to be a step's value (2..6), found 1"}},
      {"weight_size", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).weight.pop_back(); },
       {"step 0 'conv' (static_graph_conv), weight: expected 12 values, found 11"}},
      {"pool_ratio_not_divisor", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).epilogue.pool_ratio = 3; },
       {"expected a pool ratio that divides 4, found 3"}},
      {"csr_column_out_of_range", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).right.column[1] = 2; },
       {"right factor: column index 2 out of range"}},
      {"csr_row_begin_decreases",
       [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).left.row_begin = {0, 3, 2}; },
       {"left factor: row_begin decreases"}},
      {"factor_shapes_disagree", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).right.rows = 2; },
       {"right factor: expected 1 x 2, found 2 x 2"}},
      {"dense_wrong_size",
       [](Plan& p) {
         auto& c = std::get<StaticGraphConvOp>(p.steps[0].op);
         c.form = PropagationForm::kDense;
         c.dense_g = {1, 0, 0};
       },
       {"dense operator: expected 4 values, found 3"}},
      {"fc_weight_size", [](Plan& p) { std::get<FullyConnectedOp>(p.steps[4].op).weight.resize(3); },
       {"step 4 'fc' (fully_connected), weight: expected 8 values, found 3"}},
      {"int8_fc_without_scales",
       [](Plan& p) {
         auto& f = std::get<FullyConnectedOp>(p.steps[4].op);
         f.precision = WeightPrecision::kInt8;
         f.weight.clear();
         f.low.int8.assign(8, 1);
       },
       {"step 4 'fc' (fully_connected), int8 scale: expected 2 values, found 0"}},
      {"bf16_fc_weight_size",
       [](Plan& p) {
         auto& f = std::get<FullyConnectedOp>(p.steps[4].op);
         f.precision = WeightPrecision::kBf16;
         f.weight.clear();
         f.low.bf16.assign(7, 0);
       },
       {"step 4 'fc' (fully_connected), bf16 weight: expected 8 values, found 7"}},
      {"concat_zero_rows", [](Plan& p) { std::get<ConcatOp>(p.steps[3].op).rows = 0; },
       {"step 3 'cat' (concat): expected rows >= 1, found 0"}},
      {"concat_rows_do_not_split", [](Plan& p) { std::get<ConcatOp>(p.steps[3].op).rows = 3; },
       {"does not split into the concat's rows"}},
      {"spiking_op_in_static_plan", [](Plan& p) { p.steps[1].op = LifOp{0.5f, 1.f, LifReset::kToZero}; },
       {"step 1 'relu' (lif): expected a static-plan op, found a spiking one"}},
      {"time_bins_in_static_input", [](Plan& p) { p.inputs[0].time_bins = 4; },
       {"input 0 'x': expected 1..", "no time bins", "4 bins"}},
      {"nan_fc_bias", [](Plan& p) { std::get<FullyConnectedOp>(p.steps[4].op).bias[0] = std::nanf(""); },
       {"step 4 'fc' (fully_connected), bias[0]: expected a finite number, found nan"}},
      {"infinite_theta", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).weight[3] = INFINITY; },
       {"step 0 'conv' (static_graph_conv), weight[3]: expected a finite number, found inf"}},
      {"nan_operator_value", [](Plan& p) { std::get<StaticGraphConvOp>(p.steps[0].op).left.value[0] = std::nanf(""); },
       {"left factor, value[0]: expected a finite number, found nan"}},
  };
}

INSTANTIATE_TEST_SUITE_P(Rules, StaticCheckPlanRejects, ::testing::ValuesIn(StaticCheckCases()),
                         [](const auto& info) { return info.param.name; });

TEST(CheckPlan, StaticOpInSpikingPlanIsRejected) {
  Plan plan = SmallPlan();
  plan.steps[3].op = ActivationOp{Activation::kRelu};
  ExpectMessageHas(CheckPlan(plan, kName).message(), {"step 3 'spike1' (relu): expected a spiking-plan op, found a static one"});
  Plan later = SmallPlan();
  later.steps[4].operands = {6};
  ExpectMessageHas(CheckPlan(later, kName).message(),
                   {"step 4 'conv2' (pool+graph_conv): expected operands defined before it (values below 5), found 6"});
}

}  // namespace
}  // namespace taxel::plan
