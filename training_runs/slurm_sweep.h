// The Slurm backend of a sweep: one job array, one task per run not finished, into the sweep's
// folder, which every node must see at the same path (a shared filesystem). Each task runs
// `taxel sweep task OUT INDEX`, which trains that run and resumes its folder, so a task that is
// killed (scancel, a lost node, a time limit) continues from its last finished epoch when the
// sweep is submitted again, and ends with the bytes an uninterrupted run writes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "support/status.h"
#include "training_runs/sweep.h"

namespace taxel::runs {

struct SlurmOptions {
  std::string partition;   // empty: the cluster's default
  std::string time_limit;  // sbatch --time, e.g. 4:00:00; empty: the partition's
  uint32_t cpus_per_task = 0;  // 0: the runs' --threads
  uint32_t throttle = 0;       // at most this many tasks at once (%N); 0: no limit
  std::vector<std::string> sbatch_flags;  // more sbatch options, each one argument
  bool dry_run = false;        // print the batch script; submit and write nothing
  std::string taxel;           // the executable the tasks run (an absolute path)
};

struct SlurmSubmission {
  std::vector<size_t> tasks;  // the runs submitted, by index; empty when all are finished
  std::string script;         // the batch script
  std::string script_path;    // where it was written (not in a dry run)
  std::string job_id;         // sbatch's, when submitted
};

Expected<SlurmSubmission> SubmitSweep(const SweepRequest& args, const SlurmOptions& options);

// What a task checks before training: the marker its submission wrote into the sweep folder
// (slurm/marker-TOKEN). A missing one means this node does not see the folder the submitter did.
// The task then reads its submission's sweep description, slurm/sweep-TOKEN.json.
Status CheckSubmissionMarker(const std::string& out, const std::string& token);

// Slurm's view of the sweep's jobs (squeue), by run name: "RUNNING", "PENDING", ...; empty when
// none was submitted or none is queued; an error when jobs were submitted and squeue cannot tell.
Expected<std::map<std::string, std::string>> QueuedRunStates(const std::string& out);

// "0-3,5,7-9": indices as a job array's ranges.
std::string ArrayRanges(const std::vector<size_t>& indices);

// MaxArraySize from `scontrol show config` output (task indices must stay below it); 0 when the
// text does not say.
uint64_t MaxArraySizeFrom(const std::string& scontrol_config);
// An error, before anything is submitted, when a task index would reach the cluster's limit.
Status CheckArrayFits(const std::vector<size_t>& tasks, uint64_t max_array_size);

}  // namespace taxel::runs
