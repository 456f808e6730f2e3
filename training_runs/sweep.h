// The SGCN paper's ablation as a library call: one model trained in several compression
// configurations (temporal max-pool window-stride), with and without tdBN, over several seeds,
// runs in parallel; one summary table gives each configuration's best-epoch test accuracy (and,
// with a validation part, the test accuracy at the validation-chosen epoch) as mean +- std over
// the seeds. Every run keeps its own folder, so a stopped sweep resumes.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "training_runs/spiking_run.h"
#include "training_runs/train_request.h"
#include "support/status.h"

namespace taxel::runs {

struct SweepRequest {
  std::string model;
  std::string data;
  std::string out = "runs/sweep";
  std::vector<std::string> configs = {"2-2", "3-3", "4-2", "4-3", "4-4", "5-2", "5-3", "5-5"};
  std::vector<std::string> tdbn = {"on", "off"};
  uint32_t seeds = 5;
  uint32_t jobs = 2;
  TrainSettings common;
  // false: common.batch_size is the family's default, as `taxel train` has it (1 for spiking
  // models, 32 for static ones); RunSweep and SubmitSweep settle it before writing sweep.json.
  bool batch_size_given = true;
};

// The request with the family's default batch size where none was given.
Expected<SweepRequest> WithDefaultBatchSize(const SweepRequest& args);

// Runs a sweep may have (a job array's size bounds it too).
inline constexpr size_t kMaxSweepRuns = 10000;

// Trains every run not finished in args.out (on args.jobs threads), writes <out>/summary.md and
// returns its text; `report`, when given, receives one line per finished run (from one thread at
// a time). The local backend.
Expected<std::string> RunSweep(const SweepRequest& args, const std::function<void(const std::string& line)>& report);

// <out>/sweep.json: what the sweep is (model and data as absolute paths, configurations, tdBN,
// seeds, training options), so that a task on another node, `status` and `collect` rebuild it.
// Callers check first that the folder holds no other sweep (CheckSweepFolder).
nlohmann::json SweepJson(const SweepRequest& args);
Status WriteSweepFile(const SweepRequest& args);
// `name`: sweep.json (the latest run or submission) or a submission's own copy.
Expected<SweepRequest> ReadSweepFile(const std::string& out, const std::string& name = "sweep.json");
// An error when out holds a sweep of another model, data set or training options (configurations
// and seeds may be added), or a run folder whose run.json differs.
Status CheckSweepFolder(const SweepRequest& args);
// An error when the data set, the model or one of its variants would fail every task.
Status CheckSweepInputs(const SweepRequest& args);

// Each run as its folder shows it, in task order.
struct SweepRunState {
  std::string name;  // the run's folder under out
  enum Kind { kNotStarted, kStarted, kFailed, kDone } kind = kNotStarted;
  uint32_t epochs_done = 0, epochs = 0;
  std::string failure;  // kFailed: failed.txt
};
Expected<std::vector<SweepRunState>> SweepRunStates(const SweepRequest& args);

// Trains run `index` of the sweep (one task of a job array), resuming its folder; on failure it
// leaves the message in the run's failed.txt.
Expected<RunSummary> TrainSweepRun(const SweepRequest& args, size_t index);

// The tables of the finished runs (and which are not), written to <out>/summary.md.
Expected<std::string> CollectSweep(const SweepRequest& args);

}  // namespace taxel::runs
