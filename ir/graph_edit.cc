#include "ir/graph_edit.h"

#include <algorithm>

namespace taxel::ir {

Layer* FindLayer(Model& model, const std::string& name) {
  auto it = std::find_if(model.layers.begin(), model.layers.end(), [&](const Layer& l) { return l.name == name; });
  return it == model.layers.end() ? nullptr : &*it;
}

std::vector<size_t> Consumers(const Model& model, const std::string& name) {
  std::vector<size_t> readers;
  for (size_t i = 0; i < model.layers.size(); ++i) {
    const std::vector<std::string>& inputs = model.layers[i].inputs;
    if (std::find(inputs.begin(), inputs.end(), name) != inputs.end()) readers.push_back(i);
  }
  return readers;
}

bool HasSingleReader(const Model& model, const std::string& name) {
  return model.output != name && Consumers(model, name).size() == 1;
}

void ReplaceAllUses(Model& model, const std::string& from, const std::string& to) {
  for (Layer& layer : model.layers) std::replace(layer.inputs.begin(), layer.inputs.end(), from, to);
  if (model.output == from) model.output = to;
}

}  // namespace taxel::ir
