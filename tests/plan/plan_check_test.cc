// The plan checker's rules, each on a mutation of a small spiking or static plan.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "plan/plan_io.h"
#include "tests/plan/plan_fixtures.h"

namespace taxel::plan {
namespace {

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
