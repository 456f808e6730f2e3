// lint_model.cc: what is legal but almost surely a mistake, reported as warnings (the CLI prints
// them on every compile). The model is the validated input, with its graph materialized.
#include <map>

#include "compiler/passes.h"
#include "ir/validate.h"

namespace taxel::compiler {

std::vector<std::string> LintModel(const ir::Model& model, const ir::ModelAnalysis& analysis, size_t graph_edges) {
  std::vector<std::string> warnings;
  std::map<std::string, const ir::ValueShape*> shape_of;
  for (size_t i = 0; i < model.inputs.size(); ++i) shape_of[model.inputs[i].name] = &analysis.input_shapes[i];
  for (size_t index : analysis.order) shape_of[model.layers[index].name] = &analysis.shapes[index];
  bool has_graph_conv = false;
  for (const ir::Layer& layer : model.layers) {
    const std::string where = "layer '" + layer.name + "'";
    if (const auto* conv = std::get_if<ir::TagConv>(&layer.kind)) {
      has_graph_conv = true;
      if (conv->k == 0) {
        warnings.push_back(where + ": K = 0, so the graph conv uses no neighbours (a per-taxel linear map)");
      }
    } else if (std::holds_alternative<ir::GcnConv>(layer.kind)) {
      has_graph_conv = true;
    } else if (const auto* pool = std::get_if<ir::TemporalMaxPool>(&layer.kind)) {
      const auto in = shape_of.find(layer.inputs.empty() ? "" : layer.inputs[0]);
      if (in != shape_of.end() && pool->stride > in->second->time_steps) {
        warnings.push_back(where + ": stride " + std::to_string(pool->stride) + " is larger than the " +
                           std::to_string(in->second->time_steps) + " time steps it pools, so it emits one step");
      }
    }
  }
  if (has_graph_conv && graph_edges == 0) {
    warnings.push_back("sensor: the graph has no edges, so every graph conv sees each taxel alone");
  }
  return warnings;
}

}  // namespace taxel::compiler
