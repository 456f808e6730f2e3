#include <CLI/CLI.hpp>

#include "cli/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"taxel: compile and run tactile graph networks (spiking and hypergraph)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "taxel 0.1.0 (model ir_version 2, plan version 2)");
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
