// One training run of a static model in an output folder, as RunTraining does for spiking ones:
// after each epoch it rewrites metrics.csv, curves.svg, the final checkpoint, the best one (by
// test exact-match accuracy: a test-chosen epoch, reported as such), the selected one when a
// validation part chose this epoch, and the resumable state.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/frame_binding.h"
#include "ir/model.h"
#include "support/status.h"
#include "train/static_trainer.h"

namespace taxel::runs {

struct StaticTrainingRun {
  ir::Model model;  // every tensor present
  train::StaticTrainOptions options;
  std::vector<std::string> property_names;  // one per output, for metrics.csv
  std::string out_dir;
  std::string config;  // what identifies the run, compared on resume (JSON text)
  bool restart = false;
  bool verbose = false;
  std::string label;
  // With validation frames: validation.txt, written when the folder opens.
  std::string validation_file_text;
  // As TrainingRun::on_epoch: after each epoch's files, with its metrics.
  std::function<Status(const nlohmann::json& epoch)> on_epoch;
};

struct StaticRunSummary {
  uint32_t epochs = 0;
  train::StaticEpochMetrics final_epoch;
  train::StaticEpochMetrics best_epoch;  // the first with the best test exact-match accuracy
  // With a validation part: the epoch it chooses (the highest validation exact match; among
  // equal ones the lowest validation loss, then the earliest); epoch 0 without one.
  train::StaticEpochMetrics selected_epoch;
  bool has_validation() const { return selected_epoch.epoch > 0; }
  double mean_train_seconds = 0;
  uint32_t resumed_after = 0;
};

// `validation`: frames held out of the training split to choose the epoch, or null. The trainer
// takes run.model's weights (a large model is held once); its name and architecture stay.
Expected<StaticRunSummary> RunStaticTraining(StaticTrainingRun& run, const data::BoundFrames& train,
                                             const data::BoundFrames& test,
                                             const data::BoundFrames* validation = nullptr);

// One epoch's metrics as JSON (what on_epoch receives; per-property accuracies by name).
nlohmann::json StaticEpochJson(const train::StaticEpochMetrics& m, const std::vector<std::string>& property_names);

// metrics.csv of a static run: one row per epoch.
std::string StaticMetricsCsv(const std::vector<train::StaticEpochMetrics>& history,
                             const std::vector<std::string>& property_names);

}  // namespace taxel::runs
