#include "compiler/pipeline.h"

#include "compiler/lower_to_plan.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "plan/plan_io.h"

namespace taxel::compiler {

Status BuildLayerOperators(ir::Model& model, PassLog& log, ir::DefinitionTensors defined_tensors) {
  TAXEL_RETURN_IF_ERROR(ExpandDefinedOps(model, defined_tensors, log));
  TAXEL_RETURN_IF_ERROR(MaterializeGraph(model, log));
  TAXEL_RETURN_IF_ERROR(MaterializeHypergraphs(model, log));
  TAXEL_RETURN_IF_ERROR(NormalizeGraph(model, log));
  return BuildGraphOperators(model, log);
}

Expected<CompileResult> CompileModel(ir::Model model, const CompileOptions& options) {
  const std::string where = model.source_path.empty() ? "<model>" : model.source_path;
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();

  CompileResult result;
  PassLog& log = result.log;
  auto run = [&](Status status) { return status.WithContext(where); };
  TAXEL_RETURN_IF_ERROR(run(BuildLayerOperators(model, log)));
  {
    const auto* edges = std::get_if<ir::EdgeList>(&model.sensor.graph);
    for (const std::string& w : LintModel(model, *analysis, edges ? edges->source.size() : 0)) {
      result.warnings.push_back(where + ": " + w);
    }
  }
  TAXEL_RETURN_IF_ERROR(run(ChoosePropagation(model, options.propagation_cost_model, options.force_propagation,
                                              options.force_theta_first, log)));
  if (options.fuse_epilogue) TAXEL_RETURN_IF_ERROR(run(FuseEpilogue(model, log)));
  if (options.fold_batch_norm) TAXEL_RETURN_IF_ERROR(run(FoldBatchNorm(model, log)));
  if (options.fuse_pool_into_conv) TAXEL_RETURN_IF_ERROR(run(FusePoolIntoConv(model, log)));
  TAXEL_RETURN_IF_ERROR(run(ChooseConvOrder(model, options.cost_model, log)));
  if (options.force_conv_order) {
    for (ir::Layer& layer : model.layers) {
      if (auto* conv = std::get_if<ir::TagConv>(&layer.kind)) conv->order = *options.force_conv_order;
    }
    log.push_back(std::string("conv order forced to ") + ir::ConvOrderName(*options.force_conv_order));
  }
  auto plan = LowerToPlan(model, !options.keep_model_weights);
  if (!plan.ok()) return plan.status().WithContext(where);
  if (!options.precision.all_f32()) {
    TAXEL_RETURN_IF_ERROR(run(QuantizeWeights(*plan, options.precision, log)));
  }
  // A plan the compiler writes must pass the executor's own checks.
  TAXEL_RETURN_IF_ERROR(plan::CheckPlan(*plan, where));
  result.plan = std::move(plan).value();
  result.optimized = std::move(model);
  return result;
}

Expected<CompileResult> CompileModelFile(const std::string& path, const CompileOptions& options,
                                         const std::string& weights_file_override) {
  auto model = ir::ImportModelFile(path, ir::ImportOptions{weights_file_override});
  if (!model.ok()) return model.status();
  return CompileModel(std::move(model).value(), options);
}

}  // namespace taxel::compiler
