// The taxel command-line verbs. Each Add*Command registers a subcommand whose callback stores
// the process exit code in `exit_code` (0 ok, 1 failure on the user's input).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "executor/executor.h"
#include "support/status.h"

namespace taxel::cli {

void AddCompileCommand(CLI::App& app, int& exit_code);
void AddRunCommand(CLI::App& app, int& exit_code);
void AddInspectCommand(CLI::App& app, int& exit_code);
void AddBenchCommand(CLI::App& app, int& exit_code);

// A plan file (.plan), or a model file compiled in memory with the default passes.
Expected<executor::Executor> LoadExecutor(const std::string& path, const std::string& weights_override);

// Prints "taxel: error: ..." to stderr and returns 1.
int ReportError(const Status& status);

}  // namespace taxel::cli
