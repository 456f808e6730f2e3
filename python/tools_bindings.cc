// taxel.train and taxel.inspect: the CLI's `train` and `inspect --json` as calls returning dicts.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>

#include "training_runs/run_folder.h"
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

}  // namespace

void BindTools(py::module_& m) {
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
