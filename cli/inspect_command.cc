#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <map>

#include "cli/commands.h"
#include "compiler/pipeline.h"
#include "tools/inspect.h"

namespace taxel::cli {
namespace {

using tools::AnalyzeModelFile;
using tools::AnalyzePlanFile;
using tools::InspectJson;
using tools::LayerFacts;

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
  if (!report->weights_not_read.empty()) {
    std::printf("weights: not read (%s); the counts above are the architecture's\n", report->weights_not_read.c_str());
  }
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

int InspectPlan(const std::string& path) {
  auto report = AnalyzePlanFile(path);
  if (!report.ok()) return ReportError(report.status());
  const plan::Plan* plan = &report->exec.plan();
  const nlohmann::json& steps = report->steps;
  const uint64_t parameter_bytes = report->parameter_bytes;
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
  std::printf("%-20s %-16s %-32s %8s %8s %6s %12s %12s %12s  %s\n", "step", "op", "detail", "in", "out", "steps",
              "bytes", "w/sample", "act/sample", "reads");
  for (const auto& s : steps) {
    std::string reads;
    for (const auto& name : s["reads"]) reads += (reads.empty() ? "" : ", ") + name.get<std::string>();
    const nlohmann::json& moved = s["bytes_per_sample"];
    std::printf("%-20s %-16s %-32s %8u %8u %6u %12llu %12llu %12llu  %s\n", s["name"].get<std::string>().c_str(),
                s["op"].get<std::string>().c_str(), s["detail"].get<std::string>().c_str(),
                s["in_width"].get<uint32_t>(), s["out_width"].get<uint32_t>(), s["time_steps"].get<uint32_t>(),
                static_cast<unsigned long long>(s["parameter_bytes"].get<uint64_t>()),
                static_cast<unsigned long long>(moved["weights"].get<uint64_t>()),
                static_cast<unsigned long long>(moved["activations_read"].get<uint64_t>() +
                                                moved["activations_written"].get<uint64_t>()),
                reads.c_str());
  }
  const tools::BytesPerSample& moved = report->bytes_per_sample;
  std::printf("bytes per sample, one sample at a time: weights %.1f KiB (a bound: every parameter once per time "
              "step; event-driven steps read only the rows of inputs that fired), activations %.1f KiB read + "
              "%.1f KiB written\n",
              moved.weights / 1024.0, moved.activations_read / 1024.0, moved.activations_written / 1024.0);
  if (plan->is_static) {
    uint64_t buffers = 0;
    for (uint32_t f : plan->buffer_floats) buffers += f;
    std::printf("parameters: %.1f KiB; %zu planned buffers of %llu floats per sample in all; one-frame session: "
                "%.1f KiB (allocated once, none per frame)\n",
                parameter_bytes / 1024.0, plan->buffer_floats.size(), static_cast<unsigned long long>(buffers),
                state_bytes / 1024.0);
  } else {
    std::printf("parameters: %.1f KiB; state per stream: %.1f KiB (allocated once, none per step)\n",
                parameter_bytes / 1024.0, state_bytes / 1024.0);
  }
  return 0;
}

}  // namespace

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
