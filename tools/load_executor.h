// Opening what a user names on the command line or in Python: a compiled plan, or a model file
// compiled in memory with the default passes.
#pragma once

#include <string>

#include "executor/executor.h"
#include "support/status.h"

namespace taxel::tools {

// Whether the file is named .plan or starts with the plan format's magic bytes (else it is taken
// as a model file).
bool IsPlanFile(const std::string& path);

// A plan file (.plan), or a model file compiled in memory; `weights_override`, when not empty,
// replaces a model file's weights_file (refused for a plan).
Expected<executor::Executor> LoadExecutor(const std::string& path, const std::string& weights_override);

}  // namespace taxel::tools
