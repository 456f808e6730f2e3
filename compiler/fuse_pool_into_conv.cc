#include "compiler/passes.h"

namespace taxel::compiler {

Status FusePoolIntoConv(ir::Model& model, PassLog& log) {
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const auto* pool = std::get_if<ir::TemporalMaxPool>(&model.layers[i].kind);
    if (!pool) continue;
    ir::Layer* consumer = nullptr;
    for (ir::Layer& l : model.layers) {
      if (l.inputs[0] == model.layers[i].name) consumer = &l;
    }
    auto* conv = consumer ? std::get_if<ir::TagConv>(&consumer->kind) : nullptr;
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
