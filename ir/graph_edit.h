// Use-def edits of a model's layer graph, for the compiler's rewrites and the sweep's variants:
// who produces a value, who reads it, and moving every read of one value to another. Layers name
// their inputs, so a rewrite that changes a value must change every reader (and the model's
// output), not only the first.
#pragma once

#include <string>
#include <vector>

#include "ir/model.h"

namespace taxel::ir {

// The layer named `name`, or null (a model input, or no such layer).
Layer* FindLayer(Model& model, const std::string& name);
// Indices of the layers that read `name`, ascending; a layer that reads it twice is listed once.
std::vector<size_t> Consumers(const Model& model, const std::string& name);
// Whether `name` is read by exactly one layer and is not the model's output: a producer that
// can be rewritten for that one reader without changing what anything else sees.
bool HasSingleReader(const Model& model, const std::string& name);
// Every read of `from` (each input of each layer, and the model's output) now reads `to`.
void ReplaceAllUses(Model& model, const std::string& from, const std::string& to);

}  // namespace taxel::ir
