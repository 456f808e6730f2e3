// taxel.train and taxel.inspect: the CLI's `train` and `inspect --json` as calls returning dicts.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <optional>
#include <vector>
#include <string>

#include "training_runs/run_folder.h"
#include "training_runs/slurm_sweep.h"
#include "training_runs/sweep.h"
#include "training_runs/train_request.h"
#include "tools/inspect.h"
#include "python/bindings.h"

namespace py = pybind11;

namespace taxel::python {
namespace {

// JSON to Python through the json module: exact for every value taxel writes (numbers
// round-trip, bytes that are not UTF-8 were already replaced by JsonText).
py::object ToPython(const nlohmann::json& value) {
  return py::module_::import("json").attr("loads")(runs::JsonText(value));
}

py::object Inspect(const std::string& path) {
  auto report = WithoutGil([&] { return tools::InspectJson(path); });
  ThrowIfError(report.status());
  return ToPython(*report);
}

py::object Train(const std::string& model, const std::string& data, const std::optional<std::string>& out,
                 uint32_t epochs, uint64_t seed, std::optional<uint32_t> batch_size, double lr, uint32_t lr_step,
                 double lr_factor, bool shuffle, unsigned threads, bool init_from_model, bool restart,
                 const std::string& loss, bool verbose, const std::optional<py::function>& on_epoch,
                 const std::optional<std::string>& validation, uint64_t validation_seed, const std::string& lr_schedule,
                 double weight_decay, float surrogate_half_width, uint32_t augment_shift, uint32_t augment_jitter,
                 double augment_taxel_dropout, double augment_polarity_flip, const std::string& augment_mirror, bool learn_lif) {
  runs::TrainRequest request;
  request.model = model;
  request.data = data;
  request.out = out.value_or("");
  request.common.epochs = epochs;
  request.common.seed = seed;
  request.batch_size_given = batch_size.has_value();
  request.common.batch_size = batch_size.value_or(1);
  request.common.learning_rate = lr;
  request.common.lr_step_epochs = lr_step;
  request.common.lr_step_factor = lr_factor;
  request.common.shuffle = shuffle;
  request.common.threads = threads;
  request.common.init_from_model = init_from_model;
  request.common.validation = validation.value_or("");
  request.common.validation_seed = validation_seed;
  request.common.lr_schedule = lr_schedule;
  request.common.weight_decay = weight_decay;
  request.common.surrogate_half_width = surrogate_half_width;
  request.common.augment_shift = augment_shift;
  request.common.augment_jitter = augment_jitter;
  request.common.augment_taxel_dropout = augment_taxel_dropout;
  request.common.augment_polarity_flip = augment_polarity_flip;
  request.common.augment_mirror = augment_mirror;
  request.common.learn_lif = learn_lif;
  request.restart = restart;
  request.loss = loss;
  request.verbose = verbose;
  // The callback runs with the GIL held. An exception in it (or a pending Ctrl-C) stops the run
  // after the epoch's files are written, and is raised to the caller unchanged.
  std::optional<py::error_already_set> raised;
  request.on_epoch = [&](const nlohmann::json& epoch) -> Status {
    py::gil_scoped_acquire acquire;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (on_epoch) (*on_epoch)(ToPython(epoch));
    } catch (py::error_already_set& e) {
      raised.emplace(std::move(e));
      return Status::Error("stopped by the on_epoch callback");
    }
    return Status::Ok();
  };
  auto summary = WithoutGil([&] { return runs::TrainModel(request); });
  if (raised) throw std::move(*raised);
  ThrowIfError(summary.status());
  return ToPython(*summary);
}

// taxel.sweep: `taxel sweep`'s options, the training ones given as a dict of `taxel train`'s
// keyword names (train_options) to keep one list of them.
runs::TrainSettings SettingsFrom(const py::dict& options) {
  runs::TrainSettings s;
  for (const auto& [key, value] : options) {
    const std::string name = py::str(key);
    if (name == "epochs") s.epochs = value.cast<uint32_t>();
    else if (name == "seed") s.seed = value.cast<uint64_t>();
    else if (name == "batch_size") s.batch_size = value.cast<uint32_t>();
    else if (name == "lr") s.learning_rate = value.cast<double>();
    else if (name == "lr_step") s.lr_step_epochs = value.cast<uint32_t>();
    else if (name == "lr_factor") s.lr_step_factor = value.cast<double>();
    else if (name == "shuffle") s.shuffle = value.cast<bool>();
    else if (name == "threads") s.threads = value.cast<unsigned>();
    else if (name == "validation") s.validation = value.cast<std::string>();
    else if (name == "validation_seed") s.validation_seed = value.cast<uint64_t>();
    else if (name == "lr_schedule") s.lr_schedule = value.cast<std::string>();
    else if (name == "weight_decay") s.weight_decay = value.cast<double>();
    else if (name == "surrogate_half_width") s.surrogate_half_width = value.cast<float>();
    else if (name == "augment_shift") s.augment_shift = value.cast<uint32_t>();
    else if (name == "augment_jitter") s.augment_jitter = value.cast<uint32_t>();
    else if (name == "augment_taxel_dropout") s.augment_taxel_dropout = value.cast<double>();
    else if (name == "augment_polarity_flip") s.augment_polarity_flip = value.cast<double>();
    else if (name == "augment_mirror") s.augment_mirror = value.cast<std::string>();
    else if (name == "learn_lif") s.learn_lif = value.cast<bool>();
    else throw py::value_error("train_options: expected taxel.train's option names, found '" + name + "'");
  }
  return s;
}

py::object Sweep(const std::string& model, const std::string& data, const std::string& out,
                 const std::vector<std::string>& configs, const std::vector<std::string>& tdbn, uint32_t seeds,
                 uint32_t jobs, const py::dict& train_options, const std::string& backend,
                 const std::optional<std::string>& executable, const std::string& partition, const std::string& time,
                 uint32_t cpus_per_task, uint32_t throttle, const std::vector<std::string>& sbatch_flags, bool dry_run) {
  runs::SweepRequest request;
  request.model = model, request.data = data, request.out = out;
  request.configs = configs, request.tdbn = tdbn, request.seeds = seeds, request.jobs = jobs;
  request.common = SettingsFrom(train_options);
  request.batch_size_given = train_options.contains("batch_size");
  for (const std::string& bn : tdbn) {
    if (bn != "on" && bn != "off") throw py::value_error("tdbn: expected 'on' or 'off', found '" + bn + "'");
  }
  if (backend == "local") {
    if (dry_run) throw py::value_error("dry_run: only with backend='slurm'");
    auto tables = WithoutGil([&] { return runs::RunSweep(request, nullptr); });
    ThrowIfError(tables.status());
    return py::dict(py::arg("backend") = "local", py::arg("summary") = *tables);
  }
  if (backend != "slurm") throw py::value_error("backend: expected 'local' or 'slurm', found '" + backend + "'");
  runs::SlurmOptions slurm;
  slurm.partition = partition, slurm.time_limit = time, slurm.cpus_per_task = cpus_per_task;
  slurm.throttle = throttle, slurm.sbatch_flags = sbatch_flags, slurm.dry_run = dry_run;
  // The tasks run the taxel command, not this Python process.
  slurm.taxel = executable.value_or(py::module_::import("shutil").attr("which")("taxel").cast<std::optional<std::string>>().value_or(""));
  if (slurm.taxel.empty()) throw py::value_error("executable: expected the taxel command's path (none on PATH)");
  slurm.taxel = AbsolutePath(slurm.taxel);
  auto submitted = WithoutGil([&] { return runs::SubmitSweep(request, slurm); });
  ThrowIfError(submitted.status());
  return py::dict(py::arg("backend") = "slurm", py::arg("tasks") = submitted->tasks,
                  py::arg("script") = submitted->script, py::arg("script_path") = submitted->script_path,
                  py::arg("job_id") = submitted->job_id);
}

py::object SweepStatus(const std::string& out) {
  auto request = runs::ReadSweepFile(out);
  ThrowIfError(request.status());
  auto states = runs::SweepRunStates(*request);
  ThrowIfError(states.status());
  auto queued_or_error = runs::QueuedRunStates(out);
  const std::map<std::string, std::string> queued =
      queued_or_error.ok() ? *queued_or_error : std::map<std::string, std::string>();
  static const char* kKinds[] = {"not started", "started", "failed", "done"};
  py::list rows;
  for (const runs::SweepRunState& s : *states) {
    const auto slurm = queued.find(s.name);
    rows.append(py::dict(py::arg("run") = s.name, py::arg("state") = kKinds[s.kind],
                         py::arg("epochs_done") = s.epochs_done, py::arg("epochs") = s.epochs,
                         py::arg("slurm") = slurm == queued.end() ? "" : slurm->second,
                         py::arg("failure") = s.failure));
  }
  return rows;
}

std::string SweepCollect(const std::string& out) {
  auto request = runs::ReadSweepFile(out);
  ThrowIfError(request.status());
  auto tables = runs::CollectSweep(*request);
  ThrowIfError(tables.status());
  return *tables;
}

}  // namespace

void BindTools(py::module_& m) {
  m.def("sweep", &Sweep, py::arg("model"), py::kw_only(), py::arg("data"), py::arg("out") = "runs/sweep",
        py::arg("configs") = std::vector<std::string>{"2-2", "3-3", "4-2", "4-3", "4-4", "5-2", "5-3", "5-5"},
        py::arg("tdbn") = std::vector<std::string>{"on", "off"}, py::arg("seeds") = 5, py::arg("jobs") = 2,
        py::arg("train_options") = py::dict(), py::arg("backend") = "local", py::arg("executable") = py::none(),
        py::arg("partition") = "", py::arg("time") = "", py::arg("cpus_per_task") = 0, py::arg("throttle") = 0,
        py::arg("sbatch_flags") = std::vector<std::string>{}, py::arg("dry_run") = false,
        "sweep(model, *, data, out='runs/sweep', configs=[...8 of Table 1], tdbn=['on', 'off'], seeds=5, jobs=2, "
        "train_options={}, backend='local', executable=None, partition='', time='', cpus_per_task=0, throttle=0, "
        "sbatch_flags=[], dry_run=False) -> dict\n\n"
        "`taxel sweep`: trains the model in each window-stride configuration, with and without tdBN, over seeds. "
        "train_options takes taxel.train's keyword options by name (epochs, lr, validation, ...). backend='local' "
        "trains here (jobs at a time) and returns {'summary': the tables}; backend='slurm' submits one job "
        "array of the runs not finished, each task running `executable sweep task` (default: taxel on PATH), "
        "and returns {'job_id', 'tasks', 'script', 'script_path'} (dry_run: the script only, nothing written).");
  m.def("sweep_status", &SweepStatus, py::arg("out"),
        "sweep_status(out) -> list of dict\n\n`taxel sweep status`: each run's state (not started, started, "
        "failed, done), epochs done, Slurm's state where squeue knows the task, and a failed task's message.");
  m.def("sweep_collect", &SweepCollect, py::arg("out"),
        "sweep_collect(out) -> str\n\n`taxel sweep collect`: the tables of the finished runs, also written to "
        "out/summary.md.");
  m.def("inspect", &Inspect, py::arg("path"),
        "inspect(path) -> dict\n\nWhat `taxel inspect --json` prints for a model file (layers, shapes, "
        "parameters, operations) or a plan file (steps, widths, parameter and state bytes).");
  m.def("train", &Train, py::arg("model"), py::kw_only(), py::arg("data"), py::arg("out") = py::none(),
        py::arg("epochs") = 100, py::arg("seed") = 0, py::arg("batch_size") = py::none(), py::arg("lr") = 1e-3,
        py::arg("lr_step") = 40, py::arg("lr_factor") = 0.1, py::arg("shuffle") = false, py::arg("threads") = 1,
        py::arg("init_from_model") = false, py::arg("restart") = false, py::arg("loss") = "bce",
        py::arg("verbose") = false, py::arg("on_epoch") = py::none(), py::arg("validation") = py::none(),
        py::arg("validation_seed") = 0, py::arg("lr_schedule") = "step", py::arg("weight_decay") = 0.0,
        py::arg("surrogate_half_width") = 0.5f, py::arg("augment_shift") = 0, py::arg("augment_jitter") = 0,
        py::arg("augment_taxel_dropout") = 0.0, py::arg("augment_polarity_flip") = 0.0,
        py::arg("augment_mirror") = "none", py::arg("learn_lif") = false,
        "train(model, *, data, out=None, epochs=100, seed=0, batch_size=None, lr=1e-3, lr_step=40, "
        "lr_factor=0.1, shuffle=False, threads=1, init_from_model=False, restart=False, loss='bce', "
        "verbose=False, on_epoch=None, validation=None, validation_seed=0, lr_schedule='step', weight_decay=0.0, "
        "surrogate_half_width=0.5, augment_shift=0, augment_jitter=0, augment_taxel_dropout=0.0, "
        "augment_polarity_flip=0.0, augment_mirror='none', learn_lif=False) -> dict\n\n"
        "Trains a model file's architecture as `taxel train` does, and returns what the run's summary.json "
        "holds. Spiking models train on an unpacked EvTouch folder (train/, test/; batch 1 unless given), "
        "static models on a frames folder (taxel simulate's layout; batch 32 unless given, loss 'bce' or "
        "'mse'). The run folder `out` (default runs/<model>-seed<seed>) gets metrics.csv, curves.svg, "
        "best/final checkpoints and a resumable state: an unfinished run there resumes. validation (a "
        "fraction of each class, or a file of sample names) holds out part of the training split to choose "
        "the epoch; the other options are `taxel train`'s of the same names (spiking models only). on_epoch(metrics) is "
        "called after each epoch with that epoch's metrics as a dict; an exception raised in it stops the "
        "run and propagates. Raises taxel.Error with taxel's message on bad input.");
}

}  // namespace taxel::python
