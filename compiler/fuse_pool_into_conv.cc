#include "compiler/passes.h"
#include "ir/graph_edit.h"

namespace taxel::compiler {

Status FusePoolIntoConv(ir::Model& model, PassLog& log) {
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const auto* pool = std::get_if<ir::TemporalMaxPool>(&model.layers[i].kind);
    if (!pool) continue;
    // The pooled tensor is never stored once fused: only where one conv is all that reads it.
    if (!ir::HasSingleReader(model, model.layers[i].name)) continue;
    ir::Layer* consumer = &model.layers[ir::Consumers(model, model.layers[i].name)[0]];
    auto* conv = std::get_if<ir::TagConv>(&consumer->kind);
    if (!conv || conv->fused_input_pool) continue;
    // The conv is linear per step, so it can read each pooled step straight from the window
    // of raw steps without the pooled tensor ever being stored.
    conv->fused_input_pool = *pool;
    consumer->inputs[0] = model.layers[i].inputs[0];
    log.push_back("fuse_pool_into_conv: " + model.layers[i].name + " (window " +
                  std::to_string(pool->window) + ", stride " + std::to_string(pool->stride) +
                  ") fused into " + consumer->name);
    model.layers.erase(model.layers.begin() + static_cast<long>(i));
    --i;
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
