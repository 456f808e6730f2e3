// The one place that builds the compiler pipeline: validate, materialize the graph, normalize
// it, fold batch norm, fuse pooling into the conv, choose evaluation orders, lower to a plan,
// store weights in the chosen precision.
#pragma once

#include <optional>
#include <string>

#include "compiler/passes.h"
#include "ir/model.h"
#include "plan/plan.h"

namespace taxel::compiler {

struct CompileOptions {
  bool fold_batch_norm = true;
  bool fuse_pool_into_conv = true;
  // When set, every TAGConv uses this order instead of the cost model's choice.
  std::optional<ir::ConvOrder> force_conv_order;
  ConvCostModel cost_model;
  // Static models.
  bool fuse_epilogue = true;
  std::optional<ir::PropagationForm> force_propagation;  // every static graph conv uses this form
  std::optional<bool> force_theta_first;
  PropagationCostModel propagation_cost_model;
  // How linear and fully connected weights are stored (f32 unless asked).
  PrecisionChoice precision;
  // When false, linear layers' weight matrices move from the model into the plan, so a compile
  // holds them once; CompileResult::optimized then has those tensors empty.
  bool keep_model_weights = true;
};

struct CompileResult {
  plan::Plan plan;
  ir::Model optimized;  // the IR after every pass, as lowered
  PassLog log;
  std::vector<std::string> warnings;  // legal but almost surely a mistake (LintModel)
};

Expected<CompileResult> CompileModel(ir::Model model, const CompileOptions& options);
// The operators graph layers read, as the compiler builds them: rule graphs materialized,
// hypergraphs resolved, each TAGConv's P (and powers), each hypergraph and GCN conv's G. The
// trainers build their networks from these, so that they train the operators the plan runs.
// Defined ops are replaced by their definitions first, with `defined_tensors` (the trainers
// take them unmixed).
Status BuildLayerOperators(ir::Model& model, PassLog& log,
                           ir::DefinitionTensors defined_tensors = ir::DefinitionTensors::kMixed);
Expected<CompileResult> CompileModelFile(const std::string& path, const CompileOptions& options,
                                         const std::string& weights_file_override = "");

}  // namespace taxel::compiler
