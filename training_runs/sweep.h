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
};

// Trains every run not finished in args.out, writes <out>/summary.md and returns its text;
// `report`, when given, receives one line per finished run (from one thread at a time).
Expected<std::string> RunSweep(const SweepRequest& args, const std::function<void(const std::string& line)>& report);

}  // namespace taxel::runs
