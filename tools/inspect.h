// What `taxel inspect` reports of a model or plan file, as data: each layer's kind, shape,
// parameters and dense operations (models), each step's op, the compiler's choices and the
// parameter and state bytes (plans). The CLI prints it; the Python module returns its JSON.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "executor/executor.h"
#include "ir/model.h"
#include "ir/validate.h"
#include "support/status.h"

namespace taxel::tools {

struct LayerFacts {
  std::string name, kind, shape;
  uint64_t parameters = 0;
  double ops_per_step = 0;  // dense multiply-adds (or compares/updates) per time step
  uint32_t steps = 0;
};

struct ModelReport {
  ir::Model model;
  ir::ModelAnalysis analysis;
  std::vector<LayerFacts> layers;
  uint64_t parameters = 0;
  double ops = 0;
  size_t edges = 0;
  // Why the weights were not read (the report then describes the architecture); empty if read.
  std::string weights_not_read;
};

Expected<ModelReport> AnalyzeModelFile(const std::string& path);
nlohmann::json ModelReportJson(const std::string& path, const ModelReport& report);

// Bytes one sample moves through a step as the executor runs it (one sample at a time, every
// step once per time step it computes): its parameters once per run, each input time step read
// once and each output time step written once, activations as floats. A bound for the weights:
// the event-driven kernels read only the rows of inputs that fired.
struct BytesPerSample {
  uint64_t weights = 0, activations_read = 0, activations_written = 0;
};

struct PlanReport {
  executor::Executor exec;
  nlohmann::json steps;
  uint64_t parameter_bytes = 0;  // weights in their stored precision, the rest f32
  size_t state_bytes = 0;
  BytesPerSample bytes_per_sample;  // the sum over the steps
};

Expected<PlanReport> AnalyzePlanFile(const std::string& path);
nlohmann::json PlanReportJson(const std::string& path, const PlanReport& report);

// What `taxel inspect --json` prints for a model or plan file.
Expected<nlohmann::json> InspectJson(const std::string& path);

}  // namespace taxel::tools
