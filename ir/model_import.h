// The one place that reads the protobuf authoring format into the IR.
#pragma once

#include <string>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::ir {

// Reads a model file (.pbtxt text format, or binary .pb), refuses unknown newer versions, and
// loads every tensor (inline or from safetensors files relative to the model file). Tensor
// shapes are checked against their declaration here; against the layers in ValidateModel.
struct ImportOptions {
  // Replaces the model's weights_file (external tensors naming no file of their own), e.g. to
  // run one architecture with several trained weight files.
  std::string weights_file_override;
  // Reads no weights file: external tensors are left absent (present == false) for a trainer
  // to initialize. Inline tensors are still read.
  bool architecture_only = false;
};

Expected<Model> ImportModelFile(const std::string& path, const ImportOptions& options = {});

// Same from text already in memory; `path` names it in messages and anchors relative files.
Expected<Model> ImportModelText(const std::string& text, const std::string& path,
                                const ImportOptions& options = {});

}  // namespace taxel::ir
