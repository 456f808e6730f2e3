// `taxel sweep`: the options of runs::RunSweep (local) and runs::SubmitSweep (Slurm), their
// progress lines and summary table; `sweep status`, `sweep collect`, and `sweep task`, the
// command a Slurm task runs.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "training_runs/slurm_sweep.h"
#include "training_runs/sweep.h"

namespace taxel::cli {
namespace {

struct SweepArgs {
  runs::SweepRequest request;
  std::string backend = "local";
  runs::SlurmOptions slurm;
};

// The executable running now, for the tasks to run: the same build on every node.
Expected<std::string> ThisExecutable() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return Status::Error("cannot find the taxel executable (/proc/self/exe): " + ec.message());
  return self.string();
}

int Submit(const SweepArgs& args) {
  runs::SlurmOptions slurm = args.slurm;
  auto self = ThisExecutable();
  if (!self.ok()) return ReportError(self.status());
  slurm.taxel = *self;
  auto submitted = runs::SubmitSweep(args.request, slurm);
  if (!submitted.ok()) return ReportError(submitted.status());
  if (submitted->tasks.empty()) {
    std::printf("every run of the sweep in %s is finished; `taxel sweep collect %s` writes its tables\n",
                args.request.out.c_str(), args.request.out.c_str());
    return 0;
  }
  if (slurm.dry_run) {
    std::printf("%s", submitted->script.c_str());
    return 0;
  }
  std::printf("submitted job %s: %zu runs (tasks %s), script %s\n`taxel sweep status %s` follows them\n",
              submitted->job_id.c_str(), submitted->tasks.size(), runs::ArrayRanges(submitted->tasks).c_str(),
              submitted->script_path.c_str(), args.request.out.c_str());
  return 0;
}

int ShowStatus(const std::string& out) {
  auto request = runs::ReadSweepFile(out);
  if (!request.ok()) return ReportError(request.status());
  auto states = runs::SweepRunStates(*request);
  if (!states.ok()) return ReportError(states.status());
  auto queued_or_error = runs::QueuedRunStates(out);
  if (!queued_or_error.ok()) std::printf("(Slurm's view missing: %s)\n", queued_or_error.status().message().c_str());
  const std::map<std::string, std::string> queued =
      queued_or_error.ok() ? *queued_or_error : std::map<std::string, std::string>();
  size_t done = 0, running = 0, failed = 0, pending = 0, interrupted = 0;
  std::printf("%-5s %-28s %-12s %-9s %s\n", "task", "run", "state", "epochs", "slurm");
  for (size_t i = 0; i < states->size(); ++i) {
    const runs::SweepRunState& s = (*states)[i];
    const auto queued_state = queued.find(s.name);
    const std::string slurm = queued_state == queued.end() ? "" : queued_state->second;
    std::string state;
    if (s.kind == runs::SweepRunState::kDone) {
      state = "done", ++done;
    } else if (slurm == "RUNNING" || slurm == "COMPLETING") {
      state = "running", ++running;
    } else if (slurm == "PENDING" || slurm == "CONFIGURING") {
      state = "pending", ++pending;
    } else if (s.kind == runs::SweepRunState::kFailed) {
      state = "failed", ++failed;
    } else if (s.kind == runs::SweepRunState::kStarted) {
      state = "interrupted", ++interrupted;
    } else {
      state = "not started", ++pending;
    }
    char epochs[32];
    std::snprintf(epochs, sizeof epochs, "%u/%u", s.epochs_done, s.epochs);
    std::printf("%-5zu %-28s %-12s %-9s %s\n", i, s.name.c_str(), state.c_str(), epochs, slurm.c_str());
    if (s.kind == runs::SweepRunState::kFailed) std::printf("      %s", s.failure.c_str());
  }
  std::printf("%zu done, %zu running, %zu failed, %zu interrupted, %zu pending or not started%s\n", done, running,
              failed, interrupted, pending,
              done == states->size() ? "" : "; submit the sweep again to send what is not done");
  return 0;
}

int Collect(const std::string& out) {
  auto request = runs::ReadSweepFile(out);
  if (!request.ok()) return ReportError(request.status());
  auto tables = runs::CollectSweep(*request);
  if (!tables.ok()) return ReportError(tables.status());
  std::printf("%s\nwrote %s\n", tables->c_str(), (std::filesystem::path(out) / "summary.md").string().c_str());
  return 0;
}

int Task(const std::string& out, size_t index, const std::string& token) {
  const taxel::Status marker = runs::CheckSubmissionMarker(out, token);
  if (!marker.ok()) return ReportError(marker);
  auto request = runs::ReadSweepFile(out, "slurm/sweep-" + token + ".json");
  if (!request.ok()) return ReportError(request.status());
  auto summary = runs::TrainSweepRun(*request, index);
  if (!summary.ok()) return ReportError(summary.status());
  // A static model's accuracy here is its exact match.
  std::printf("task %zu: %u epochs, best test accuracy (exact match for a static model) %.2f%% at epoch %u, final "
              "%.2f%%\n", index, summary->epochs,
              100 * summary->best_accuracy, summary->best_epoch, 100 * summary->final_accuracy);
  return 0;
}

}  // namespace

void AddSweepCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SweepArgs>();
  runs::SweepRequest& request = args->request;
  CLI::App* cmd = app.add_subcommand("sweep", "Train a model over compression configurations, with and without tdBN, "
                                              "and seeds, here or as a Slurm job array");
  cmd->add_option("model", request.model,
                  "Model file: spiking with a temporal_max_pool layer (e.g. models/sgcn_objects.pbtxt), or static "
                  "with --configs model");
  cmd->add_option("--data", request.data, "Folder with train/ and test/ sample folders, or a frames folder");
  cmd->add_option("-o,--out", request.out, "Output folder: one subfolder per run, sweep.json and summary.md");
  cmd->add_option("--configs", request.configs, "Window-stride pairs (default: the paper's Table 1), or model: the model as it is, over seeds")->delimiter(',');
  cmd->add_option("--tdbn", request.tdbn, "With tdBN (on), without (off), or both")
      ->delimiter(',')
      ->check(CLI::IsMember({"on", "off"}));
  cmd->add_option("--seeds", request.seeds, "Seeds per configuration (seed, seed + 1, ...)")->check(CLI::Range(1u, 1000u));
  cmd->add_option("-j,--jobs", request.jobs, "Local backend: runs trained at once (each on --threads threads)")
      ->check(CLI::Range(1u, 256u));
  cmd->add_option("--backend", args->backend, "local (this machine, the default) or slurm (one job array)")
      ->check(CLI::IsMember({"local", "slurm"}));
  cmd->add_option("--partition", args->slurm.partition, "Slurm: the partition (default: the cluster's)");
  cmd->add_option("--time", args->slurm.time_limit, "Slurm: each task's time limit, as sbatch --time (e.g. 4:00:00)");
  cmd->add_option("--cpus-per-task", args->slurm.cpus_per_task, "Slurm: CPUs per task (default: --threads)")
      ->check(CLI::Range(1u, 1024u));
  cmd->add_option("--throttle", args->slurm.throttle, "Slurm: at most this many tasks at once (the array's %N)")
      ->check(CLI::Range(1u, 100000u));
  cmd->add_option("--sbatch-flag", args->slurm.sbatch_flags,
                  "Slurm: one more sbatch option, e.g. --sbatch-flag=--account=lab (repeatable)");
  cmd->add_flag("--dry-run", args->slurm.dry_run, "Slurm: print the batch script; submit and write nothing");
  AddTrainOptions(*cmd, request.common);

  auto out_dir = std::make_shared<std::string>();
  CLI::App* status = cmd->add_subcommand("status", "Show each run of a sweep: done, running, failed, interrupted or pending");
  status->add_option("out", *out_dir, "The sweep's output folder")->required();
  status->callback([out_dir, &exit_code] { exit_code = ShowStatus(*out_dir); });
  CLI::App* collect = cmd->add_subcommand("collect", "Write the tables of a sweep's finished runs to its summary.md");
  collect->add_option("out", *out_dir, "The sweep's output folder")->required();
  collect->callback([out_dir, &exit_code] { exit_code = Collect(*out_dir); });
  auto index = std::make_shared<size_t>(0);
  auto token = std::make_shared<std::string>();
  CLI::App* task = cmd->add_subcommand("task", "Train one run of a submitted sweep (what each Slurm task runs)");
  task->add_option("out", *out_dir, "The sweep's output folder")->required();
  task->add_option("index", *index, "The run's index (SLURM_ARRAY_TASK_ID)")->required()->check(CLI::Range(size_t{0}, runs::kMaxSweepRuns));
  task->add_option("--token", *token, "The submission's token (its marker in OUT/slurm/marker)")->required();
  task->callback([out_dir, index, token, &exit_code] { exit_code = Task(*out_dir, *index, *token); });

  cmd->callback([cmd, args, &exit_code] {
    if (!cmd->get_subcommands().empty()) return;  // status, collect or task ran
    args->request.batch_size_given = cmd->count("--batch-size") > 0;
    if (args->request.model.empty() || args->request.data.empty()) {
      exit_code = ReportError(taxel::Status::Error("sweep: expected a MODEL and --data (or one of status, collect, task)"));
      return;
    }
    if (args->backend == "slurm") {
      exit_code = Submit(*args);
      return;
    }
    if (args->slurm.dry_run || !args->slurm.partition.empty() || !args->slurm.time_limit.empty() ||
        args->slurm.cpus_per_task != 0 || args->slurm.throttle != 0 || !args->slurm.sbatch_flags.empty()) {
      exit_code = ReportError(taxel::Status::Error("--partition, --time, --cpus-per-task, --throttle, --sbatch-flag and "
                                            "--dry-run are for --backend slurm"));
      return;
    }
    auto tables = runs::RunSweep(args->request, [](const std::string& line) {
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    });
    if (!tables.ok()) {
      exit_code = ReportError(tables.status());
      return;
    }
    std::printf("%s\nwrote %s\n", tables->c_str(), (std::filesystem::path(args->request.out) / "summary.md").string().c_str());
    exit_code = 0;
  });
}

}  // namespace taxel::cli
