// taxel.compile, taxel.load, taxel.Plan (run), taxel.Stream (push) and taxel.Result.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "plan/plan_io.h"
#include "python/bindings.h"
#include "support/tensor_io.h"

namespace py = pybind11;

namespace taxel::python {
namespace {

// A checked plan, ready to run. Streams and results share or copy what they need, so each stays
// valid after the Plan object is gone.
struct PyPlan {
  std::shared_ptr<const executor::Executor> exec;
};

struct PyStream {
  std::shared_ptr<const executor::Executor> exec;  // the plan its Stream runs
  std::unique_ptr<executor::Stream> stream;
};

struct PyResult {
  py::array scores;
  py::array predictions;
  py::list trace;
};

// A numpy array that owns `values` (moved, not copied).
template <typename T>
py::array OwnedArray(std::vector<T>&& values, const std::vector<py::ssize_t>& shape) {
  auto* owned = new std::vector<T>(std::move(values));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owned->data(), free_when_done);
}

std::vector<int64_t> ShapeOf(const py::array& a) {
  return std::vector<int64_t>(a.shape(), a.shape() + a.ndim());
}

// Arrays are read in place: float32, C order, aligned. Anything else is refused rather than
// silently copied or converted.
Status CheckFloat32View(const py::array& a, const std::string& what) {
  if (!a.dtype().is(py::dtype::of<float>())) {
    return Status::Error(what + ": expected float32 values, found " + std::string(py::str(a.dtype())) +
                         " (numpy: x.astype(numpy.float32))");
  }
  if (!(a.flags() & py::array::c_style)) {
    std::string strides;
    for (py::ssize_t d = 0; d < a.ndim(); ++d) strides += (d ? ", " : "") + std::to_string(a.strides(d));
    return Status::Error(what + ": expected a C-contiguous array, found strides [" + strides +
                         "] (numpy.ascontiguousarray makes one)");
  }
  if (reinterpret_cast<uintptr_t>(a.data()) % alignof(float) != 0) {
    return Status::Error(what + ": expected float32 values aligned to 4 bytes, found an unaligned view");
  }
  return Status::Ok();
}

py::array AsArray(const py::handle& value, const std::string& what) {
  if (!py::isinstance<py::array>(value)) {
    throw py::value_error(what + ": expected a numpy array, found " +
                          std::string(py::str(py::type::handle_of(value).attr("__name__"))));
  }
  return py::reinterpret_borrow<py::array>(value);
}

py::list TraceList(std::vector<executor::StepTrace>& trace, uint32_t batch) {
  py::list steps;
  for (executor::StepTrace& t : trace) {
    py::dict step;
    step["name"] = t.name;
    step["width"] = t.width;
    step["is_lif"] = t.is_lif;
    const std::vector<py::ssize_t> shape{batch, t.width};
    step["first_output"] = OwnedArray(std::move(t.first_output), shape);
    if (t.is_lif) {
      step["spike_counts"] = OwnedArray(std::move(t.spike_counts), shape);
      step["first_membrane"] = OwnedArray(std::move(t.first_membrane), shape);
    }
    steps.append(step);
  }
  return steps;
}

PyResult ResultOf(executor::BatchResult&& r, bool is_static) {
  PyResult out;
  const std::vector<py::ssize_t> per_output{r.batch, r.num_outputs};
  out.scores = OwnedArray(std::move(r.scores), per_output);
  if (is_static) {
    out.predictions = OwnedArray(std::move(r.labels), per_output);
  } else {
    out.predictions = OwnedArray(std::move(r.predictions), {r.batch});
  }
  out.trace = TraceList(r.trace, r.batch);
  return out;
}

PyResult Run(const PyPlan& self, const py::args& args, int threads, bool trace) {
  const executor::Executor& exec = *self.exec;
  const plan::Plan& plan = exec.plan();
  executor::BatchOptions options;
  options.threads = threads;
  options.trace = trace;
  // Views of the caller's arrays; `args` keeps them alive while the GIL is released.
  std::vector<py::array> arrays;
  for (size_t k = 0; k < args.size(); ++k) {
    const std::string what = k < plan.inputs.size() ? "input '" + plan.inputs[k].name + "'" : "input " + std::to_string(k);
    arrays.push_back(AsArray(args[k], what));
    ThrowValueIfError(CheckFloat32View(arrays.back(), what));
  }
  if (!plan.is_static) {
    if (arrays.size() != 1) {
      throw py::value_error("inputs: a spiking plan takes one array [batch, taxels, channels, T], found " +
                            std::to_string(arrays.size()));
    }
    // RunBatch checks the shape and values itself, with the messages the CLI prints.
    const std::vector<int64_t> shape = ShapeOf(arrays[0]);
    const float* data = static_cast<const float*>(arrays[0].data());
    auto result = WithoutGil([&] { return exec.RunBatch(data, shape, options); });
    ThrowValueIfError(result.status());
    return ResultOf(std::move(result).value(), false);
  }
  std::vector<executor::InputView> views;
  for (const py::array& a : arrays) views.push_back({static_cast<const float*>(a.data()), ShapeOf(a)});
  auto result = WithoutGil([&] { return exec.RunStatic(views, options); });
  ThrowValueIfError(result.status());
  return ResultOf(std::move(result).value(), true);
}

PyPlan MakePlan(Expected<executor::Executor> exec) {
  ThrowIfError(exec.status());
  return PyPlan{std::make_shared<const executor::Executor>(std::move(exec).value())};
}

PyPlan Compile(const std::string& model_path, const std::optional<std::string>& weights,
               const std::optional<std::string>& output, bool fold_batch_norm, bool fuse_pool,
               const std::string& conv_order, const std::string& propagation, const std::string& theta,
               bool fuse_epilogue, const std::string& precision) {
  compiler::CompileOptions options;
  auto choice = compiler::ParsePrecisionChoice(precision);
  ThrowIfError(choice.status());
  options.precision = *choice;
  options.fold_batch_norm = fold_batch_norm;
  options.fuse_pool_into_conv = fuse_pool;
  options.fuse_epilogue = fuse_epilogue;
  options.keep_model_weights = false;  // only the plan is kept
  if (conv_order == "hops-on-inputs") options.force_conv_order = ir::ConvOrder::kHopsOnInputs;
  else if (conv_order == "hops-on-outputs") options.force_conv_order = ir::ConvOrder::kHopsOnOutputs;
  else if (conv_order == "event-columns") options.force_conv_order = ir::ConvOrder::kEventColumns;
  else if (conv_order != "auto") {
    throw py::value_error("conv_order: expected auto, hops-on-inputs, hops-on-outputs or event-columns, found '" +
                          conv_order + "'");
  }
  if (propagation == "factored") options.force_propagation = ir::PropagationForm::kFactored;
  else if (propagation == "sparse") options.force_propagation = ir::PropagationForm::kSparse;
  else if (propagation == "dense") options.force_propagation = ir::PropagationForm::kDense;
  else if (propagation != "auto") {
    throw py::value_error("propagation: expected auto, factored, sparse or dense, found '" + propagation + "'");
  }
  if (theta == "first" || theta == "after") options.force_theta_first = theta == "first";
  else if (theta != "auto") throw py::value_error("theta: expected auto, first or after, found '" + theta + "'");

  auto compiled = WithoutGil([&] { return compiler::CompileModelFile(model_path, options, weights.value_or("")); });
  ThrowIfError(compiled.status());
  if (output) ThrowIfError(plan::WritePlanFile(compiled->plan, *output));
  return MakePlan(executor::Executor::Create(std::move(compiled->plan), model_path));
}

py::list InputsOf(const plan::Plan& plan) {
  py::list inputs;
  for (const plan::InputSpec& in : plan.inputs) {
    py::dict d;
    d["name"] = in.name;
    if (in.taxels != 0) {
      d["taxels"] = in.taxels;
      d["channels"] = in.channels;
      if (!plan.is_static) d["time_bins"] = in.time_bins;
    } else {
      d["features"] = in.features;
    }
    d["binary"] = in.binary;
    d["fields"] = in.fields;
    inputs.append(d);
  }
  return inputs;
}

void Push(PyStream& self, const py::array& bin) {
  const plan::InputSpec& in = self.exec->plan().inputs[0];
  ThrowValueIfError(CheckFloat32View(bin, "stream input"));
  const std::vector<int64_t> shape = ShapeOf(bin);
  const std::vector<int64_t> expected{in.taxels, in.channels};
  if (shape.size() != 1 && shape != expected) {
    throw py::value_error("stream input: expected one time bin " + ShapeToString(expected) + " (or " +
                          std::to_string(in.width()) + " values in a row), found " + ShapeToString(shape));
  }
  const float* values = static_cast<const float*>(bin.data());
  ThrowValueIfError(WithoutGil([&] { return self.stream->Push(values, static_cast<size_t>(bin.size())); }));
}

}  // namespace

void BindPlan(py::module_& m) {
  py::class_<PyResult>(m, "Result", "What Plan.run returns: scores, predictions and (when traced) a per-step trace.")
      .def_readonly("scores", &PyResult::scores,
                    "float32 [batch, outputs]: spike rates or votes (spiking), sigmoid scores (static)")
      .def_readonly("predictions", &PyResult::predictions,
                    "Spiking plans: uint32 [batch], the argmax class (lowest index on ties). "
                    "Static plans: uint8 [batch, outputs], 1 where the score is above 0.5")
      .def_readonly("trace", &PyResult::trace,
                    "With run(..., trace=True): one dict per plan step with 'name', 'width', 'is_lif', "
                    "'first_output' [batch, width] (the step's first time step) and, for LIF steps, "
                    "'spike_counts' and 'first_membrane' [batch, width]; else empty")
      .def("__repr__", [](const PyResult& r) {
        return "<taxel.Result scores " + std::string(py::str(py::tuple(r.scores.attr("shape")))) + ">";
      });

  py::class_<PyStream>(m, "Stream",
                       "Per-sample running state of a spiking plan, fed one time bin at a time (Plan.stream()). "
                       "It allocates once; push never allocates.")
      .def("push", &Push, py::arg("bin"),
           "Feeds one time bin: float32 [taxels, channels] (or taxels*channels values in a row), 0/1 for a "
           "binary-spike plan. Raises ValueError with taxel's message on a bad bin.")
      .def_property_readonly(
          "scores",
          [](PyStream& s) {
            const std::vector<float>& scores = s.stream->scores();
            return py::array_t<float>(static_cast<py::ssize_t>(scores.size()), scores.data());
          },
          "float32 [outputs]: the scores over the bins pushed so far (a copy)")
      .def_property_readonly("predicted_class", [](PyStream& s) { return s.stream->predicted_class(); },
                             "argmax of scores (the lowest index on ties)")
      .def_property_readonly("bins_seen", [](const PyStream& s) { return s.stream->bins_seen(); },
                             "time bins pushed since the last reset")
      .def("reset", [](PyStream& s) { s.stream->Reset(); }, "Forgets every bin pushed: a new sample starts.");

  py::class_<PyPlan>(m, "Plan", "A compiled, checked plan (taxel.load or taxel.compile).")
      .def("run", &Run, py::arg("threads") = 1, py::arg("trace") = false,
           "run(*inputs, threads=1, trace=False) -> Result\n\n"
           "Runs a batch. Spiking plans take one float32 array [batch, taxels, channels, T] (the EvTouch "
           "layout, time last; [taxels, channels, T] for one sample). Static plans take one float32 array per "
           "plan input, [batch, ...the input's shape], in the plan's order. Arrays are read in place (float32, "
           "C-contiguous; nothing is converted) and the GIL is released while the executor runs. Results do "
           "not depend on `threads`. Bad arrays raise ValueError with the message taxel's CLI gives.")
      .def("stream", [](const PyPlan& p) {
             if (p.exec->plan().is_static) {
               throw py::value_error("stream: a static plan runs one frame at a time with run(); streams are for "
                                     "spiking plans");
             }
             return PyStream{p.exec, std::make_unique<executor::Stream>(p.exec->NewStream())};
           },
           "A new Stream over this plan, for feeding one time bin at a time.")
      .def_property_readonly("name", [](const PyPlan& p) { return p.exec->plan().model_name; }, "the model's name")
      .def_property_readonly("producer", [](const PyPlan& p) { return p.exec->plan().producer; },
                             "what compiled the plan (taxel's version) and who wrote the model")
      .def_property_readonly("version", [](const PyPlan& p) { return p.exec->plan().version; }, "plan format version")
      .def_property_readonly("is_static", [](const PyPlan& p) { return p.exec->plan().is_static; },
                             "True for static (one frame) plans, False for spiking (time-binned) ones")
      .def_property_readonly("inputs", [](const PyPlan& p) { return InputsOf(p.exec->plan()); },
                             "one dict per input: name, taxels and channels (and time_bins) or features, binary")
      .def_property_readonly("num_outputs", [](const PyPlan& p) { return p.exec->plan().num_outputs(); },
                             "classes (spiking) or outputs (static)")
      .def("__repr__", [](const PyPlan& p) {
        const plan::Plan& plan = p.exec->plan();
        return "<taxel.Plan '" + plan.model_name + "' (" + (plan.is_static ? "static" : "spiking") + ", " +
               std::to_string(plan.steps.size()) + " steps, " + std::to_string(plan.num_outputs()) + " outputs)>";
      });

  m.def("load", [](const std::string& path) { return MakePlan(executor::Executor::Load(path)); }, py::arg("plan_path"),
        "load(plan_path) -> Plan\n\nReads and checks a plan file (taxel compile's output). Raises taxel.Error.");
  m.def("compile", &Compile, py::arg("model_path"), py::kw_only(), py::arg("weights") = py::none(),
        py::arg("output") = py::none(), py::arg("fold_batch_norm") = true, py::arg("fuse_pool_into_conv") = true,
        py::arg("conv_order") = "auto", py::arg("propagation") = "auto", py::arg("theta") = "auto",
        py::arg("fuse_epilogue") = true, py::arg("precision") = "f32",
        "compile(model_path, *, weights=None, output=None, fold_batch_norm=True, fuse_pool_into_conv=True, "
        "conv_order='auto', propagation='auto', theta='auto', fuse_epilogue=True, precision='f32') -> Plan\n\n"
        "Validates a model file (.pbtxt) and compiles it, as `taxel compile` does. `weights` replaces the "
        "model's weights_file; `output` also writes the plan file. conv_order: auto, hops-on-inputs, "
        "hops-on-outputs, event-columns; propagation: auto, factored, sparse, dense; theta: auto, first, "
        "after; precision: as `taxel compile --precision` (f32, bf16, int8, then LAYER=PRECISION overrides). "
        "Raises taxel.Error with the compiler's message.");
}

}  // namespace taxel::python
