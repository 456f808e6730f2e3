// The one place that writes the IR back to the protobuf authoring format.
#pragma once

#include <map>
#include <string>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::ir {

// Writes `model` as text format to `model_path` and every tensor to the safetensors file
// `weights_name` beside it (keys "<layer>.<field>", as a state_dict would name them). Both files
// are written atomically; the model file last, so it never references missing weights.
Status ExportModel(const Model& model, const std::string& model_path, const std::string& weights_name);

// Text format of the model with tensors referencing `weights_name`; used by ExportModel.
Expected<std::string> ModelToText(const Model& model, const std::string& weights_name,
                                  std::map<std::string, FloatTensor>* tensors_out);

}  // namespace taxel::ir
