// The taxel command-line verbs. Each Add*Command registers a subcommand whose callback stores
// the process exit code in `exit_code` (0 ok, 1 failure on the user's input).
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "executor/executor.h"
#include "tools/load_executor.h"
#include "ir/model.h"
#include "training_runs/run_folder.h"
#include "training_runs/train_request.h"
#include "support/status.h"

namespace taxel::cli {

void AddCompileCommand(CLI::App& app, int& exit_code);
void AddRunCommand(CLI::App& app, int& exit_code);
void AddInspectCommand(CLI::App& app, int& exit_code);
void AddBenchCommand(CLI::App& app, int& exit_code);
void AddTrainCommand(CLI::App& app, int& exit_code);
void AddSweepCommand(CLI::App& app, int& exit_code);
void AddInitCommand(CLI::App& app, int& exit_code);
void AddSimulateCommand(CLI::App& app, int& exit_code);

// run_static.cc: `taxel run` on a static plan: one .npy per plan input, optional 0/1 labels.
struct StaticRunArgs {
  std::vector<std::string> inputs;
  std::string labels;
  std::string predictions;
  int threads = 1;
  bool json = false;
  std::string expect;  // .npy of reference scores [samples, outputs]: a difference above atol fails
  double atol = 1e-5;
};
int RunStaticPlan(const executor::Executor& exec, const StaticRunArgs& args);

// bench_static.cc: `taxel bench` on a static plan.
struct StaticBenchArgs {
  std::vector<std::string> inputs;  // one .npy per plan input, or none for seeded random frames
  std::string json_path;
  int warmup = 5, runs = 50, threads = 1, batch = 1;
};
int BenchStaticPlan(const executor::Executor& exec, const StaticBenchArgs& args);

// Prints "taxel: error: ..." to stderr and returns 1.
int ReportError(const Status& status);

using runs::JsonText;
using tools::IsPlanFile;
using tools::LoadExecutor;

// The options of `taxel train` and `taxel sweep` that set runs::TrainSettings.
void AddTrainOptions(CLI::App& cmd, runs::TrainSettings& settings);

}  // namespace taxel::cli
