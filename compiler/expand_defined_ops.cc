#include "compiler/passes.h"
#include "ir/defined_op.h"

namespace taxel::compiler {

Status ExpandDefinedOps(ir::Model& model, ir::DefinitionTensors tensors, PassLog& log) {
  for (ir::Layer& layer : model.layers) {
    // A definition may itself be a defined op: expand until it is not.
    for (auto* defined = std::get_if<ir::DefinedLayer>(&layer.kind); defined != nullptr;
         defined = std::get_if<ir::DefinedLayer>(&layer.kind)) {
      const std::string kind = defined->op().kind();
      ir::LayerKind definition = defined->op().Define(tensors);
      layer.kind = std::move(definition);
      log.push_back("expand_defined_ops: " + layer.name + ": " + kind + " as " + ir::LayerKindName(layer.kind));
    }
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
