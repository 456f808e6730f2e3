#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <map>

#include "cli/commands.h"
#include "compiler/pipeline.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "plan/plan_io.h"

namespace taxel::cli {
namespace {

struct LayerFacts {
  std::string name, kind, shape;
  uint64_t parameters = 0;
  double ops_per_step = 0;  // dense multiply-adds (or compares/updates) per time step
  uint32_t steps = 0;
};

uint64_t TensorSize(const ir::Tensor& t) { return t.present ? t.values.size() : 0; }

LayerFacts DescribeLayer(const ir::Model& model, const ir::Layer& layer, const ir::ValueShape& in,
                         const ir::ValueShape& out) {
  LayerFacts f{layer.name, ir::LayerKindName(layer.kind), out.ToString(), 0, 0, std::max(out.time_steps, in.time_steps)};
  const double width_in = static_cast<double>(in.elements()), width_out = static_cast<double>(out.elements());
  if (const auto* conv = std::get_if<ir::TagConv>(&layer.kind)) {
    for (const ir::Tensor& w : conv->hop_weights) f.parameters += TensorSize(w);
    f.parameters += TensorSize(conv->bias);
    double edges = 0;
    if (const auto* e = std::get_if<ir::EdgeList>(&model.sensor.graph)) edges = static_cast<double>(e->source.size());
    f.ops_per_step = model.sensor.num_taxels * (conv->k + 1.0) * conv->in_channels * conv->out_channels +
                     conv->k * edges * conv->in_channels;
    f.steps = out.time_steps;
  } else if (const auto* linear = std::get_if<ir::Linear>(&layer.kind)) {
    f.parameters = TensorSize(linear->weight) + TensorSize(linear->bias);
    f.ops_per_step = static_cast<double>(linear->in_features) * linear->out_features;
  } else if (const auto* bn = std::get_if<ir::BatchNorm>(&layer.kind)) {
    f.parameters = TensorSize(bn->gamma) + TensorSize(bn->beta) + TensorSize(bn->running_mean) + TensorSize(bn->running_var);
    f.ops_per_step = 2 * width_out;
  } else if (std::holds_alternative<ir::Lif>(layer.kind)) {
    f.ops_per_step = 3 * width_out;
  } else if (const auto* pool = std::get_if<ir::TemporalMaxPool>(&layer.kind)) {
    f.ops_per_step = static_cast<double>(pool->window) * width_out;
    f.steps = out.time_steps;
  } else if (std::holds_alternative<ir::SpikeRate>(layer.kind)) {
    f.ops_per_step = width_in;
  } else if (const auto* h = std::get_if<ir::HypergraphConv>(&layer.kind)) {
    // X Theta^T, plus the factored propagation of min(in, out) channels (two incidence products).
    f.parameters = TensorSize(h->weight) + TensorSize(h->bias);
    uint64_t incidence = 0;
    if (const ir::Hypergraph* g = model.sensor.FindHypergraph(h->hypergraph)) {
      std::map<std::string, size_t> patch_size;
      for (const ir::Patch& patch : model.sensor.patches) patch_size[patch.name] = patch.taxels.size();
      if (g->hyperedge_per_patch) incidence += model.sensor.num_taxels;
      for (const ir::Hyperedge& e : g->hyperedges) {
        incidence += e.taxels.size();
        for (const std::string& p : e.patches) incidence += patch_size[p];
      }
    }
    f.ops_per_step = static_cast<double>(model.sensor.num_taxels) * h->in_channels * h->out_channels +
                     2.0 * incidence * std::min(h->in_channels, h->out_channels);
    f.steps = 1;
  } else if (const auto* g = std::get_if<ir::GcnConv>(&layer.kind)) {
    f.parameters = TensorSize(g->weight) + TensorSize(g->bias);
    double edges = model.sensor.num_taxels;
    if (const auto* e = std::get_if<ir::EdgeList>(&model.sensor.graph)) edges += static_cast<double>(e->source.size());
    f.ops_per_step = static_cast<double>(model.sensor.num_taxels) * g->in_channels * g->out_channels +
                     edges * std::min(g->in_channels, g->out_channels);
    f.steps = 1;
  }
  if (model.is_static()) f.steps = 1;  // one frame per sample
  return f;
}

struct ModelReport {
  ir::Model model;
  ir::ModelAnalysis analysis;
  std::vector<LayerFacts> layers;
  uint64_t parameters = 0;
  double ops = 0;
  size_t edges = 0;
};

Expected<ModelReport> AnalyzeModelFile(const std::string& path) {
  auto model = ir::ImportModelFile(path);
  if (!model.ok()) return model.status();
  auto analysis = ir::ValidateModel(*model);
  if (!analysis.ok()) return analysis.status();
  ModelReport report{std::move(model).value(), std::move(analysis).value(), {}, 0, 0, 0};
  std::map<std::string, ir::ValueShape> shape_of;
  for (size_t i = 0; i < report.model.inputs.size(); ++i) {
    shape_of[report.model.inputs[i].name] = report.analysis.input_shapes[i];
  }
  for (size_t index : report.analysis.order) {
    const ir::Layer& layer = report.model.layers[index];
    report.layers.push_back(DescribeLayer(report.model, layer, shape_of[layer.inputs[0]], report.analysis.shapes[index]));
    shape_of[layer.name] = report.analysis.shapes[index];
    report.parameters += report.layers.back().parameters;
    report.ops += report.layers.back().ops_per_step * report.layers.back().steps;
  }
  if (const auto* e = std::get_if<ir::EdgeList>(&report.model.sensor.graph)) report.edges = e->source.size();
  return report;
}

nlohmann::json ModelReportJson(const std::string& path, const ModelReport& r) {
  nlohmann::json j = {{"file", path}, {"name", r.model.name}, {"ir_version", r.model.ir_version},
                      {"producer", r.model.producer}, {"taxels", r.model.sensor.num_taxels},
                      {"directed_edges", r.edges}, {"input", r.analysis.input_shape.ToString()},
                      {"execution", r.model.is_static() ? "static" : "spiking"},
                      {"parameters", r.parameters}, {"parameter_bytes", r.parameters * 4},
                      {"dense_ops_per_sample", r.ops}};
  for (size_t i = 0; i < r.model.inputs.size(); ++i) {
    j["inputs"].push_back({{"name", r.model.inputs[i].name}, {"shape", r.analysis.input_shapes[i].ToString()}});
  }
  for (const LayerFacts& f : r.layers) {
    j["layers"].push_back({{"name", f.name}, {"kind", f.kind}, {"output", f.shape},
                           {"parameters", f.parameters}, {"dense_ops_per_step", f.ops_per_step}});
  }
  return j;
}

int InspectModel(const std::string& path) {
  auto report = AnalyzeModelFile(path);
  if (!report.ok()) return ReportError(report.status());
  const ir::Model* model = &report->model;
  const ir::ModelAnalysis* analysis = &report->analysis;
  const std::vector<LayerFacts>& layers = report->layers;
  const uint64_t parameters = report->parameters;
  const double ops = report->ops;
  const size_t edges = report->edges;
  std::printf("model %s (ir_version %u, producer \"%s\")\n", model->name.c_str(), model->ir_version,
              model->producer.c_str());
  std::printf("%s model; sensor: %u taxels, %s, %zu patches, %zu hypergraphs\n",
              model->is_static() ? "static" : "spiking", model->sensor.num_taxels,
              edges ? (std::to_string(edges) + " directed edges").c_str()
                    : std::holds_alternative<std::monostate>(model->sensor.graph) ? "no graph"
                                                                                   : "graph built by rule at compile time",
              model->sensor.patches.size(), model->sensor.hypergraphs.size());
  for (size_t i = 0; i < model->inputs.size(); ++i) {
    std::printf("input '%s': %s\n", model->inputs[i].name.c_str(), analysis->input_shapes[i].ToString().c_str());
  }
  std::printf("%-16s %-18s %-28s %12s %14s\n", "layer", "kind", "output", "parameters", "ops/step");
  for (const LayerFacts& f : layers) {
    std::printf("%-16s %-18s %-28s %12llu %14.0f\n", f.name.c_str(), f.kind.c_str(), f.shape.c_str(),
                static_cast<unsigned long long>(f.parameters), f.ops_per_step);
  }
  std::printf("parameters: %llu (%.1f KiB float32)\ndense operations per sample: %.3g\n",
              static_cast<unsigned long long>(parameters), parameters * 4 / 1024.0, ops);
  if (model->is_static()) {
    // What the compiler would choose for each graph conv, with the costs it weighed.
    auto compiled = compiler::CompileModel(*model, compiler::CompileOptions{});
    if (!compiled.ok()) return ReportError(compiled.status());
    std::printf("operators and the compiler's choices (taxel compile -v prints every pass):\n");
    for (const std::string& line : compiled->log) {
      if (line.rfind("build_graph_operators", 0) == 0 || line.rfind("choose_propagation", 0) == 0) {
        std::printf("  %s\n", line.c_str());
      }
    }
  }
  return 0;
}

uint64_t OpFloats(const plan::Op& op) {
  struct Counter {
    uint64_t operator()(const plan::GraphConvOp& c) const {
      return c.value.size() + c.hop_weights.size() + c.hop_columns.size() + c.bias.size() + c.event_columns.size();
    }
    uint64_t operator()(const plan::ChannelAffineOp& a) const { return a.scale.size() + a.shift.size(); }
    uint64_t operator()(const plan::LinearOp& l) const { return l.weight_by_input.size() + l.bias.size(); }
    uint64_t operator()(const plan::TemporalMaxPoolOp&) const { return 0; }
    uint64_t operator()(const plan::LifOp&) const { return 0; }
    uint64_t operator()(const plan::SpikeRateOp&) const { return 0; }
    uint64_t operator()(const plan::VotingOp&) const { return 0; }
    uint64_t operator()(const plan::StaticGraphConvOp& c) const {
      return c.left.value.size() + c.right.value.size() + c.g.value.size() + c.dense_g.size() + c.weight.size() +
             c.bias.size();
    }
    uint64_t operator()(const plan::FullyConnectedOp& f) const { return uint64_t{f.in_features} * f.out_features + f.bias.size(); }
    uint64_t operator()(const plan::ActivationOp&) const { return 0; }
    uint64_t operator()(const plan::FeatureMaxPoolOp&) const { return 0; }
    uint64_t operator()(const plan::ConcatOp&) const { return 0; }
  };
  return std::visit(Counter{}, op);
}

std::string OpDetail(const plan::Op& op) {
  if (const auto* c = std::get_if<plan::GraphConvOp>(&op)) {
    std::string s = std::string(plan::ConvStrategyName(c->strategy)) + ", K=" + std::to_string(c->hops);
    if (c->pool_window > 1 || c->pool_stride > 1) {
      s += ", pool " + std::to_string(c->pool_window) + "/" + std::to_string(c->pool_stride);
    }
    return s;
  }
  auto epilogue = [](const plan::Epilogue& e) {
    std::string s;
    if (e.activation == plan::Activation::kRelu) s += " +relu";
    if (e.activation == plan::Activation::kSigmoid) s += " +sigmoid";
    if (e.pool_ratio > 1) s += " +pool" + std::to_string(e.pool_ratio);
    return s;
  };
  if (const auto* c = std::get_if<plan::StaticGraphConvOp>(&op)) {
    return std::string(plan::PropagationFormName(c->form)) + " (" + std::to_string(c->operator_entries()) + " nz), " +
           (c->theta_first ? "Theta first" : "Theta after") + epilogue(c->epilogue);
  }
  if (const auto* f = std::get_if<plan::FullyConnectedOp>(&op)) return "GEMM" + epilogue(f->epilogue);
  if (const auto* l = std::get_if<plan::LifOp>(&op)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "decay %g, threshold %g", l->decay, l->threshold);
    return buf;
  }
  return "";
}

struct PlanReport {
  executor::Executor exec;
  nlohmann::json steps;
  uint64_t floats = 0;
  size_t state_bytes = 0;
};

Expected<PlanReport> AnalyzePlanFile(const std::string& path) {
  auto loaded = executor::Executor::Load(path);  // reads and checks the plan
  if (!loaded.ok()) return loaded.status();
  PlanReport report{std::move(loaded).value(), nlohmann::json::array(), 0, 0};
  const plan::Plan& plan = report.exec.plan();
  for (const plan::Step& step : plan.steps) {
    report.floats += OpFloats(step.op);
    report.steps.push_back({{"name", step.name}, {"op", plan::OpName(step.op)}, {"detail", OpDetail(step.op)},
                            {"in_width", step.in_width}, {"out_width", step.out_width},
                            {"time_steps", step.time_steps_out}, {"parameter_floats", OpFloats(step.op)}});
  }
  if (plan.is_static) {
    auto session = report.exec.NewStaticSession(1);
    if (session.ok()) report.state_bytes = session->state_bytes();
  } else {
    report.state_bytes = report.exec.NewStream().state_bytes();
  }
  return report;
}

nlohmann::json PlanReportJson(const std::string& path, const PlanReport& r) {
  const plan::Plan& plan = r.exec.plan();
  nlohmann::json inputs = nlohmann::json::array();
  for (const plan::InputSpec& in : plan.inputs) {
    inputs.push_back({{"name", in.name}, {"taxels", in.taxels}, {"channels", in.channels},
                      {"time_bins", in.time_bins}, {"features", in.features}, {"binary", in.binary}});
  }
  return {{"file", path}, {"version", plan.version}, {"model", plan.model_name}, {"producer", plan.producer},
          {"execution", plan.is_static ? "static" : "spiking"}, {"inputs", inputs},
          {"outputs", plan.num_outputs()}, {"steps", r.steps}, {"parameter_bytes", r.floats * 4},
          {"stream_state_bytes", r.state_bytes}};
}

int InspectPlan(const std::string& path) {
  auto report = AnalyzePlanFile(path);
  if (!report.ok()) return ReportError(report.status());
  const plan::Plan* plan = &report->exec.plan();
  const nlohmann::json& steps = report->steps;
  const uint64_t floats = report->floats;
  const size_t state_bytes = report->state_bytes;
  std::printf("plan %s (version %u, model %s, %s)\n", path.c_str(), plan->version, plan->model_name.c_str(),
              plan->is_static ? "static" : "spiking");
  for (const plan::InputSpec& in : plan->inputs) {
    if (in.taxels != 0) {
      std::printf("input '%s': %u taxels x %u channels%s, %s\n", in.name.c_str(), in.taxels, in.channels,
                  plan->is_static ? "" : (" x " + std::to_string(in.time_bins) + " bins").c_str(),
                  in.binary ? "binary spikes" : "real values");
    } else {
      std::printf("input '%s': %u features\n", in.name.c_str(), in.features);
    }
  }
  std::printf("%-20s %-16s %-32s %8s %8s %6s %12s\n", "step", "op", "detail", "in", "out", "steps", "floats");
  for (const auto& s : steps) {
    std::printf("%-20s %-16s %-32s %8u %8u %6u %12llu\n", s["name"].get<std::string>().c_str(),
                s["op"].get<std::string>().c_str(), s["detail"].get<std::string>().c_str(),
                s["in_width"].get<uint32_t>(), s["out_width"].get<uint32_t>(), s["time_steps"].get<uint32_t>(),
                static_cast<unsigned long long>(s["parameter_floats"].get<uint64_t>()));
  }
  if (plan->is_static) {
    uint64_t buffers = 0;
    for (uint32_t f : plan->buffer_floats) buffers += f;
    std::printf("parameters: %.1f KiB; %zu planned buffers of %llu floats per sample in all; one-frame session: "
                "%.1f KiB (allocated once, none per frame)\n",
                floats * 4 / 1024.0, plan->buffer_floats.size(), static_cast<unsigned long long>(buffers),
                state_bytes / 1024.0);
  } else {
    std::printf("parameters: %.1f KiB; state per stream: %.1f KiB (allocated once, none per step)\n",
                floats * 4 / 1024.0, state_bytes / 1024.0);
  }
  return 0;
}

}  // namespace

Expected<nlohmann::json> InspectJson(const std::string& path) {
  if (IsPlanFile(path)) {
    auto report = AnalyzePlanFile(path);
    if (!report.ok()) return report.status();
    return PlanReportJson(path, *report);
  }
  auto report = AnalyzeModelFile(path);
  if (!report.ok()) return report.status();
  return ModelReportJson(path, *report);
}

void AddInspectCommand(CLI::App& app, int& exit_code) {
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("inspect", "Print a model or a plan: layers, shapes, parameters, operations");
  cmd->add_option("file", *path, "Model file (.pbtxt/.pb) or plan file (.plan)")->required();
  cmd->add_flag("--json", *json, "Print as JSON");
  cmd->callback([path, json, &exit_code] {
    if (*json) {
      auto report = InspectJson(*path);
      if (!report.ok()) {
        exit_code = ReportError(report.status());
        return;
      }
      std::printf("%s\n", JsonText(*report).c_str());
      exit_code = 0;
      return;
    }
    exit_code = IsPlanFile(*path) ? InspectPlan(*path) : InspectModel(*path);
  });
}

}  // namespace taxel::cli
