#include "training_runs/slurm_sweep.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>
#include <sstream>

#include "support/tensor_io.h"
#include "training_runs/run_folder.h"

namespace taxel::runs {
namespace {

namespace fs = std::filesystem;

// 'text' for the shell, quotes inside it escaped.
std::string Quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// The first `name` on PATH, or empty.
std::string FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const fs::path candidate = fs::path(dir.empty() ? "." : dir) / name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return "";
}

// Runs argv (no shell) and returns its standard output and exit status.
struct Ran {
  std::string out;
  int status = -1;
};
// quiet: stderr to /dev/null (a query whose failure only means "unknown"); otherwise stderr is
// captured with stdout, so that sbatch's complaint reaches the caller's message.
Ran Run(const std::vector<std::string>& argv, bool quiet) {
  Ran ran;
  std::vector<char*> args;  // built before the fork: the child only calls async-signal-safe functions
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0) return ran;
  const int null_fd = quiet ? ::open("/dev/null", O_WRONLY | O_CLOEXEC) : -1;
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(pipe_fds[0]), ::close(pipe_fds[1]);
    if (null_fd >= 0) ::close(null_fd);
    return ran;
  }
  if (pid == 0) {
    ::dup2(pipe_fds[1], STDOUT_FILENO);
    ::dup2(quiet ? null_fd : pipe_fds[1], STDERR_FILENO);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  if (null_fd >= 0) ::close(null_fd);
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(pipe_fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    if (ran.out.size() < (size_t{1} << 24)) ran.out.append(buffer, static_cast<size_t>(n));
  }
  ::close(pipe_fds[0]);
  int status = 0;
  pid_t waited;
  do {
    waited = ::waitpid(pid, &status, 0);
  } while (waited < 0 && errno == EINTR);
  if (waited == pid && WIFEXITED(status)) ran.status = WEXITSTATUS(status);
  return ran;
}

std::string NewToken() {
  std::random_device device;
  char token[33];
  std::snprintf(token, sizeof token, "%08x%08x%08x%08x", device(), device(), device(), device());
  return token;
}

std::string BatchScript(const SweepRequest& args, const SlurmOptions& options, const std::vector<size_t>& tasks,
                        const std::string& token) {
  const fs::path slurm_dir = fs::path(args.out) / "slurm";
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "#SBATCH --job-name=taxel-sweep\n"
    << "#SBATCH --array=" << ArrayRanges(tasks) << (options.throttle > 0 ? "%" + std::to_string(options.throttle) : "")
    << "\n"
    << "#SBATCH --cpus-per-task=" << (options.cpus_per_task > 0 ? options.cpus_per_task : std::max(1u, args.common.threads))
    << "\n"
    << "#SBATCH --output=" << (slurm_dir / "%A_%a.out").string() << "\n"
    << "#SBATCH --chdir=" << args.out << "\n";
  if (!options.partition.empty()) s << "#SBATCH --partition=" << options.partition << "\n";
  if (!options.time_limit.empty()) s << "#SBATCH --time=" << options.time_limit << "\n";
  for (const std::string& flag : options.sbatch_flags) s << "#SBATCH " << flag << "\n";
  s << "# One run of the sweep in " << args.out << " per task; see sweep.json there.\n"
    << "exec " << Quoted(options.taxel) << " sweep task " << Quoted(args.out) << " \"$SLURM_ARRAY_TASK_ID\" --token "
    << token << "\n";
  return s.str();
}

}  // namespace

std::string ArrayRanges(const std::vector<size_t>& indices) {
  std::string out;
  for (size_t i = 0; i < indices.size();) {
    size_t j = i;
    while (j + 1 < indices.size() && indices[j + 1] == indices[j] + 1) ++j;
    if (!out.empty()) out += ",";
    out += std::to_string(indices[i]);
    if (j > i) out += "-" + std::to_string(indices[j]);
    i = j + 1;
  }
  return out;
}

Expected<SlurmSubmission> SubmitSweep(const SweepRequest& given, const SlurmOptions& options) {
  auto settled = WithDefaultBatchSize(given);
  if (!settled.ok()) return settled.status();
  SweepRequest args = *settled;
  args.out = AbsolutePath(given.out);
  args.model = AbsolutePath(given.model);
  args.data = AbsolutePath(given.data);
  if (options.taxel.empty() || !fs::path(options.taxel).is_absolute()) {
    return Status::Error("internal: the Slurm backend needs the taxel executable's absolute path");
  }
  for (const std::string& flag : options.sbatch_flags) {
    if (flag.find('\n') != std::string::npos) {
      return Status::Error("--sbatch-flag: expected one sbatch option per flag, found a line break in '" + flag + "'");
    }
  }
  for (const std::string* field : {&options.partition, &options.time_limit}) {
    if (field->find_first_of(" \t\r\n'\"\\") != std::string::npos) {
      return Status::Error("--partition/--time: expected one word, found '" + *field + "'");
    }
  }
  // The folder goes into #SBATCH lines, which sbatch splits on blanks and expands % in.
  for (const std::string* path : {&args.out}) {
    if (path->find_first_of(" \t\r\n%'\"\\") != std::string::npos) {
      return Status::Error(*path + ": expected a sweep folder path without blanks, quotes, backslashes or %");
    }
  }
  const std::string sbatch = FindOnPath("sbatch");
  if (sbatch.empty() && !options.dry_run) {
    return Status::Error("sbatch: not found on PATH; run on a Slurm login node (slurm-client), or use --backend local");
  }
  TAXEL_RETURN_IF_ERROR(CheckTrainSettings(args.common));
  TAXEL_RETURN_IF_ERROR(CheckSweepFolder(args));
  TAXEL_RETURN_IF_ERROR(CheckSweepInputs(args));
  auto states = SweepRunStates(args);
  if (!states.ok()) return states.status();
  if (states->size() > kMaxSweepRuns) {
    return Status::Error("expected at most " + std::to_string(kMaxSweepRuns) + " runs, found " +
                         std::to_string(states->size()));
  }
  // Runs another submission still has queued or running are not sent twice.
  auto queued_or_error = QueuedRunStates(args.out);
  if (!queued_or_error.ok() && !options.dry_run) return queued_or_error.status();
  const std::map<std::string, std::string> queued =
      queued_or_error.ok() ? *queued_or_error : std::map<std::string, std::string>();
  SlurmSubmission submission;
  for (size_t i = 0; i < states->size(); ++i) {
    if ((*states)[i].kind == SweepRunState::kDone || queued.count((*states)[i].name)) continue;
    submission.tasks.push_back(i);
  }
  if (submission.tasks.empty()) return submission;
  if (const std::string scontrol = FindOnPath("scontrol"); !scontrol.empty() && !options.dry_run) {
    const Ran config = Run({scontrol, "show", "config"}, true);
    if (config.status == 0) TAXEL_RETURN_IF_ERROR(CheckArrayFits(submission.tasks, MaxArraySizeFrom(config.out)));
  }
  const std::string token = NewToken();
  submission.script = BatchScript(args, options, submission.tasks, token);
  if (options.dry_run) return submission;

  TAXEL_RETURN_IF_ERROR(WriteSweepFile(args));
  const fs::path slurm_dir = fs::path(args.out) / "slurm";
  std::error_code ec;
  fs::create_directories(slurm_dir, ec);
  if (ec) return Status::Error(slurm_dir.string() + ": cannot create: " + ec.message());
  // The submission's own description (its task indices refer to it) and the marker its tasks check.
  TAXEL_RETURN_IF_ERROR(
      WriteFileAtomically((slurm_dir / ("sweep-" + token + ".json")).string(), JsonText(SweepJson(args)) + "\n"));
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically((slurm_dir / ("marker-" + token)).string(), token + "\n"));
  submission.script_path = (slurm_dir / ("sweep-" + token + ".sbatch")).string();
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically(submission.script_path, submission.script));
  const Ran ran = Run({sbatch, "--parsable", submission.script_path}, false);
  // --parsable prints "JOBID" or "JOBID;CLUSTER" as its last line; warnings may come before it.
  std::string last = ran.out;
  while (!last.empty() && last.back() == '\n') last.pop_back();
  last = last.substr(last.find_last_of('\n') == std::string::npos ? 0 : last.find_last_of('\n') + 1);
  std::string job = last.substr(0, last.find(';'));
  if (ran.status != 0 || job.empty() || job.size() > 18 || job.find_first_not_of("0123456789") != std::string::npos) {
    return Status::Error("sbatch " + submission.script_path + ": failed (exit status " + std::to_string(ran.status) +
                         "): " + ran.out.substr(0, 2000));
  }
  submission.job_id = job;
  std::string jobs;
  if (auto old = ReadFileToString((slurm_dir / "jobs.txt").string()); old.ok()) jobs = *old;
  jobs += job + " " + token + " " + ArrayRanges(submission.tasks) + "\n";
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically((slurm_dir / "jobs.txt").string(), jobs));
  return submission;
}

uint64_t MaxArraySizeFrom(const std::string& text) {
  // A line "MaxArraySize            = 1001".
  for (size_t at = text.find("MaxArraySize"); at != std::string::npos; at = text.find("MaxArraySize", at + 1)) {
    if (at > 0 && text[at - 1] != '\n') continue;
    const size_t equals = text.find('=', at), end = text.find('\n', at);
    if (equals == std::string::npos || (end != std::string::npos && equals > end)) continue;
    const std::string value = text.substr(equals + 1, end == std::string::npos ? std::string::npos : end - equals - 1);
    uint64_t n = 0;
    bool digits = false;
    for (char c : value) {
      if (c == ' ' || c == '\t' || c == '\r') continue;
      if (c < '0' || c > '9' || n > (uint64_t{1} << 40)) return 0;
      n = 10 * n + static_cast<uint64_t>(c - '0');
      digits = true;
    }
    return digits ? n : 0;
  }
  return 0;
}

Status CheckArrayFits(const std::vector<size_t>& tasks, uint64_t max_array_size) {
  if (max_array_size == 0 || tasks.empty()) return Status::Ok();
  const size_t highest = *std::max_element(tasks.begin(), tasks.end());
  if (highest < max_array_size) return Status::Ok();
  return Status::Error("Slurm's MaxArraySize is " + std::to_string(max_array_size) + " (task indices 0.." +
                       std::to_string(max_array_size - 1) + "), and this sweep's array needs index " +
                       std::to_string(highest) + ": split the sweep over several --out folders (fewer "
                       "configurations or seeds each), or ask for a larger MaxArraySize");
}

Status CheckSubmissionMarker(const std::string& out, const std::string& token) {
  const fs::path marker = fs::path(out) / "slurm" / ("marker-" + token);
  char host[256] = "";
  ::gethostname(host, sizeof host - 1);
  if (token.empty() || token.find_first_not_of("0123456789abcdef") != std::string::npos || !fs::exists(marker)) {
    return Status::Error(marker.string() + ": expected the marker of submission " + token + ", found none on host '" +
                         host + "'; the sweep folder must be on a filesystem every node mounts at the same path");
  }
  return Status::Ok();
}

Expected<std::map<std::string, std::string>> QueuedRunStates(const std::string& out) {
  std::map<std::string, std::string> states;
  auto jobs = ReadFileToString((fs::path(out) / "slurm" / "jobs.txt").string());
  if (!jobs.ok()) return states;  // never submitted: nothing queued
  const std::string squeue = FindOnPath("squeue");
  if (squeue.empty()) {
    return Status::Error(out + ": its jobs (slurm/jobs.txt) may still be queued, and squeue is not on PATH to tell");
  }
  // Each job's task indices name the runs of its own submission's sweep file.
  std::map<std::string, std::vector<std::string>> runs_of_job;
  std::string ids;
  std::stringstream lines(*jobs);
  for (std::string line; std::getline(lines, line);) {
    std::stringstream fields(line);
    std::string id, token;
    fields >> id >> token;
    if (id.empty() || id.size() > 18 || id.find_first_not_of("0123456789") != std::string::npos || token.empty() ||
        token.find_first_not_of("0123456789abcdef") != std::string::npos || runs_of_job.count(id)) {
      continue;
    }
    auto submitted = ReadSweepFile(out, "slurm/sweep-" + token + ".json");
    if (!submitted.ok()) continue;
    auto runs = SweepRunStates(*submitted);
    if (!runs.ok()) continue;
    for (const SweepRunState& run : *runs) runs_of_job[id].push_back(run.name);
    ids += (ids.empty() ? "" : ",") + id;
  }
  if (ids.empty()) return states;
  const Ran ran = Run({squeue, "-h", "-r", "-j", ids, "-o", "%i %T"}, true);
  // squeue refuses ids it no longer knows only when none of them is known: then none is queued.
  if (ran.status != 0) {
    const Ran check = Run({squeue, "-h", "-o", "%i"}, true);
    if (check.status != 0) return Status::Error(out + ": squeue cannot say which of its jobs are still queued");
    return states;
  }
  std::stringstream rows(ran.out);
  for (std::string row; std::getline(rows, row);) {
    const size_t underscore = row.find('_'), space = row.find(' ');
    if (underscore == std::string::npos || space == std::string::npos || space < underscore) continue;
    const std::string job = row.substr(0, underscore), index = row.substr(underscore + 1, space - underscore - 1);
    if (index.empty() || index.find_first_not_of("0123456789") != std::string::npos || index.size() > 9) continue;
    const size_t i = std::stoul(index);
    const auto names = runs_of_job.find(job);
    if (names != runs_of_job.end() && i < names->second.size()) states[names->second[i]] = row.substr(space + 1);
  }
  return states;
}

}  // namespace taxel::runs
