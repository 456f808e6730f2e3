#include <cmath>
#include <cstdio>

#include "compiler/passes.h"
#include "ir/validate.h"

namespace taxel::compiler {

bool HasAllPowers(const ir::TagConv& conv) { return conv.k < 2 || conv.propagation_powers.size() == conv.k - 1; }

double PowersBytes(const ir::TagConv& conv, uint32_t nodes) {
  return (conv.k + 1.0) * nodes * nodes * sizeof(double);
}

bool HopColumnsFit(const ir::TagConv& conv, uint32_t nodes) {
  return HasAllPowers(conv) && PowersBytes(conv, nodes) <= kMaxDenseTableBytes;
}

ConvCosts EstimateConvCosts(const ir::TagConv& conv, uint32_t nodes, bool binary_input,
                            const ConvCostModel& model) {
  const double n = nodes, in = conv.in_channels, out = conv.out_channels, k = conv.k;
  const double nnz = conv.propagation ? static_cast<double>(conv.propagation->column.size()) : n;
  double density = model.expected_input_density;
  // A max over a window of bins has an event when any bin has one (independent bins: an
  // upper bound, since events cluster in time).
  if (conv.fused_input_pool) density = 1.0 - std::pow(1.0 - density, conv.fused_input_pool->window);
  // A float read from a table too large for L1 costs about one more operation (measured with
  // bench/ BM_GraphConv: the event-columns table streams from L2, the others stay in L1).
  const double l1 = static_cast<double>(model.l1_bytes);
  auto streamed = [&](double table_floats, double floats_read) {
    return table_floats * sizeof(float) > l1 ? floats_read : 0.0;
  };
  ConvCosts costs;
  const double projection = n * (k + 1) * in * out;  // sum_k Z_k W_k^T, every term
  if (binary_input && HopColumnsFit(conv, nodes)) {
    // Each input event adds column j of P^0..P^K (n floats each).
    const double column_adds = density * n * in * (k + 1) * n;
    costs.hops_on_inputs = column_adds + streamed((k + 1) * n * n, column_adds) + projection;
  } else {
    costs.hops_on_inputs = k * nnz * in + projection;
  }
  costs.hops_on_outputs = projection + k * nnz * out;
  const double column_floats = n * in * n * out;
  if (binary_input && column_floats * sizeof(float) <= static_cast<double>(model.max_event_column_bytes)) {
    const double adds = density * column_floats;  // one row of n*out per active input
    costs.event_columns = adds + streamed(column_floats, adds) + n * out;
  }
  return costs;
}

Status ChooseConvOrder(ir::Model& model, const ConvCostModel& cost_model, PassLog& log) {
  auto analysis = ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  for (size_t index : analysis->order) {
    ir::Layer& layer = model.layers[index];
    auto* conv = std::get_if<ir::TagConv>(&layer.kind);
    if (!conv) continue;
    bool binary_input = analysis->input_shape.binary;
    for (const ir::Layer& l : model.layers) {
      if (l.name == layer.inputs[0]) binary_input = analysis->shapes[&l - model.layers.data()].binary;
    }
    const ConvCosts costs = EstimateConvCosts(*conv, model.sensor.num_taxels, binary_input, cost_model);
    conv->order = costs.hops_on_outputs < costs.hops_on_inputs ? ir::ConvOrder::kHopsOnOutputs
                                                               : ir::ConvOrder::kHopsOnInputs;
    const double best_hops = std::min(costs.hops_on_inputs, costs.hops_on_outputs);
    if (costs.event_columns >= 0 && costs.event_columns < best_hops) {
      conv->order = ir::ConvOrder::kEventColumns;
    }
    char line[256];
    std::snprintf(line, sizeof line,
                  "choose_conv_order: %s: hops-on-inputs %.0f, hops-on-outputs %.0f, "
                  "event-columns %s ops/step -> %s",
                  layer.name.c_str(), costs.hops_on_inputs, costs.hops_on_outputs,
                  costs.event_columns < 0 ? "n/a" : std::to_string(std::lround(costs.event_columns)).c_str(),
                  ir::ConvOrderName(conv->order));
    log.push_back(line);
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
