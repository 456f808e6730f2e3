#include <CLI/CLI.hpp>

#include <string>

#include "cli/commands.h"
#include "ir/model.h"
#include "plan/plan.h"
#include "support/version.h"

int main(int argc, char** argv) {
  CLI::App app{"taxel: compile and run tactile graph networks (spiking and hypergraph)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("taxel ") + taxel::kVersion + " (model ir_version " +
                                        std::to_string(taxel::ir::kCurrentIrVersion) + ", plan version " +
                                        std::to_string(taxel::plan::kPlanVersion) + ")");
  int exit_code = 0;
  taxel::cli::AddCompileCommand(app, exit_code);
  taxel::cli::AddRunCommand(app, exit_code);
  taxel::cli::AddInspectCommand(app, exit_code);
  taxel::cli::AddBenchCommand(app, exit_code);
  taxel::cli::AddTrainCommand(app, exit_code);
  taxel::cli::AddSweepCommand(app, exit_code);
  taxel::cli::AddInitCommand(app, exit_code);
  taxel::cli::AddSimulateCommand(app, exit_code);
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
