// A static producer (graph conv, fully connected) absorbs the ReLU or sigmoid and the feature
// max-pool that follow it, when it is their only input and nothing else reads it: the values go
// from the accumulator through bias, activation and pooling to their buffer in one pass.
// Activation and max-pool commute (both activations are monotone), so either order fuses.
#include "compiler/passes.h"
#include "ir/graph_edit.h"

namespace taxel::compiler {
namespace {

// Whether `next` can become part of `epilogue`, and does so.
bool Absorb(const ir::LayerKind& next, ir::Epilogue& epilogue) {
  if (std::holds_alternative<ir::Relu>(next) || std::holds_alternative<ir::Sigmoid>(next)) {
    if (epilogue.activation != ir::Activation::kNone) return false;
    epilogue.activation = std::holds_alternative<ir::Relu>(next) ? ir::Activation::kRelu : ir::Activation::kSigmoid;
    return true;
  }
  if (const auto* pool = std::get_if<ir::FeatureMaxPool>(&next)) {
    if (epilogue.pool_ratio != 1) return false;
    epilogue.pool_ratio = pool->ratio;
    return true;
  }
  return false;
}

}  // namespace

Status FuseEpilogue(ir::Model& model, PassLog& log) {
  if (!model.is_static()) return Status::Ok();
  for (size_t p = 0; p < model.layers.size(); ++p) {
    ir::Epilogue* epilogue = ir::EpilogueOf(model.layers[p].kind);
    if (epilogue == nullptr) continue;
    for (;;) {
      const std::string producer = model.layers[p].name;
      if (!ir::HasSingleReader(model, producer)) break;
      const size_t c = ir::Consumers(model, producer)[0];
      if (model.layers[c].inputs.size() != 1 || !Absorb(model.layers[c].kind, *epilogue)) break;
      const std::string absorbed = model.layers[c].name;
      ir::ReplaceAllUses(model, absorbed, producer);
      epilogue->fused_layers.push_back(absorbed);
      model.layers.erase(model.layers.begin() + static_cast<long>(c));
      if (c < p) --p;
      epilogue = ir::EpilogueOf(model.layers[p].kind);
      log.push_back("fuse_epilogue: " + absorbed + " into " + producer);
    }
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
