// What a sweep's runs are and what `collect` makes of them: the run variants (a compression
// configuration and a seed, or the model as it is and a seed), a finished run's outcome read from
// its summary.json, and the summary tables (spiking sweeps by configuration, static ones by model),
// with the papers' figures beside them. Internal to the runs library.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "training_runs/spiking_run.h"
#include "training_runs/sweep.h"

namespace taxel::runs {

// window 0: the model as it is (configuration "model"), over seeds only.
struct SweepVariant {
  uint32_t window = 0, stride = 0;
  bool tdbn = false;
  uint64_t seed = 0;
  bool as_is() const { return window == 0; }
  std::string name() const;
  std::string config() const;
};

struct SweepOutcome {
  SweepVariant variant;
  RunSummary summary;        // a spiking run's
  nlohmann::json summary_json;  // the run's summary.json (a static run's tables read it)
  size_t validation_samples = 0;
};

// Spiking sweeps: one row per configuration and tdBN, mean +- std over seeds (CSV, then Markdown).
std::string SpikingSweepTables(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args);
// The spiking sweep as a picture: per configuration each seed's test-chosen accuracy, their mean
// +- std, the same at the validation-chosen epoch, and the paper's figure as a marker (SVG).
std::string SpikingSweepPlot(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args);
// Static sweeps (a model over seeds): the final epoch's, the validation-chosen epoch's and the
// test-chosen epoch's exact match and detection rate, mean +- std over seeds (CSV, then Markdown).
std::string StaticSweepTables(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args);

// The HGCN paper's detection rate (its Tables III and IV) for a model of models/ by name, or -1.
double HgcnPaperDetectionRate(const std::string& model_name);

}  // namespace taxel::runs
