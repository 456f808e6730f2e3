#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <new>
#include <string>

#include "cli/commands.h"
#include "ir/model.h"
#include "plan/plan.h"
#include "support/tensor_io.h"
#include "support/version.h"

namespace {

// An interrupted command removes the temporary files it was writing, then dies of the signal.
void RemoveTemporariesAndDie(int signal_number) {
  taxel::RemoveTemporaryFiles();
  std::signal(signal_number, SIG_DFL);
  std::raise(signal_number);
}

int Run(int argc, char** argv) {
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

}  // namespace

int main(int argc, char** argv) {
  for (int s : {SIGINT, SIGTERM, SIGHUP}) std::signal(s, RemoveTemporariesAndDie);
  // Sizes from files are bounded before anything is allocated; this is the last resort for
  // what remains (a machine short of memory), reported as an error instead of an abort.
  try {
    return Run(argc, argv);
  } catch (const std::bad_alloc&) {  // temporary files were removed while unwinding
    std::fprintf(stderr, "taxel: error: out of memory (an allocation failed)\n");
    return 1;
  }
}
