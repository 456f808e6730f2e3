#include <cmath>

#include "compiler/passes.h"
#include "ir/graph_edit.h"

namespace taxel::compiler {

Status FoldBatchNorm(ir::Model& model, PassLog& log) {
  for (size_t i = 0; i < model.layers.size(); ++i) {
    auto* bn = std::get_if<ir::BatchNorm>(&model.layers[i].kind);
    if (!bn) continue;
    ir::Layer* producer = ir::FindLayer(model, model.layers[i].inputs[0]);
    auto* conv = producer ? std::get_if<ir::TagConv>(&producer->kind) : nullptr;
    // Folding changes what the conv outputs: only where the tdBN is all that reads it.
    if (!conv || !ir::HasSingleReader(model, producer->name)) continue;
    // y = s * (conv(x) - mean) + beta with s = alpha*V_th*gamma/sqrt(var+eps): scaling every
    // hop's weights by s and mapping the bias gives the same y; computed in double.
    const uint32_t channels = conv->out_channels;
    if (!conv->bias.present) {
      conv->bias = ir::Tensor{{channels}, std::vector<float>(channels, 0.f), "folded", true};
    }
    for (uint32_t c = 0; c < channels; ++c) {
      const double s = bn->scale(c);
      for (ir::Tensor& w : conv->hop_weights) {
        for (uint32_t k = 0; k < conv->in_channels; ++k) {
          float& v = w.values[c * conv->in_channels + k];
          v = static_cast<float>(s * v);
        }
      }
      float& b = conv->bias.values[c];
      b = static_cast<float>(s * (double{b} - bn->running_mean.values[c]) + bn->beta.values[c]);
    }
    conv->folded_batch_norm = true;
    const std::string bn_name = model.layers[i].name, conv_name = producer->name;
    ir::ReplaceAllUses(model, bn_name, conv_name);
    model.layers.erase(model.layers.begin() + static_cast<long>(i));
    --i;
    log.push_back("fold_batch_norm: " + bn_name + " folded into " + conv_name);
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
