// One training run in an output folder, shared by `taxel train` and `taxel sweep`: trains epoch
// by epoch, and after each epoch rewrites metrics.csv, curves.svg, the final checkpoint
// (final.pbtxt + final.safetensors), the best one when test accuracy improved, the selected one
// when the validation part chose this epoch, and then the resumable state (state.safetensors). A folder holding the state of the same run resumes it.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "data/training_data.h"
#include "ir/model.h"
#include "support/status.h"
#include "train/trainer.h"

namespace taxel::runs {

// The trainer's view of a sample set (no copy).
inline train::LabeledSamples SamplesView(const data::SampleSet& set) {
  return train::LabeledSamples{set.data.data(), set.labels.data(), set.size(), set.sample_shape};
}

struct TrainingRun {
  ir::Model model;  // every tensor present (initialized or loaded)
  train::TrainOptions options;
  std::string out_dir;
  std::string config;     // what identifies the run, compared on resume (JSON text)
  bool restart = false;   // ignore a state in out_dir
  bool verbose = false;   // progress bar and one line per epoch
  std::string label;      // names the run in progress lines
  // Called after each epoch, once its files are written, with its metrics.csv row; an error
  // stops the run (the folder then resumes from this epoch) and is returned.
  std::function<Status(const nlohmann::json& epoch)> on_epoch;
};

struct RunSummary {
  uint32_t epochs = 0;
  uint32_t best_epoch = 0;  // first epoch with the best test accuracy
  double best_accuracy = 0;
  double final_accuracy = 0;
  // With a validation part: the epoch it chooses (the highest validation accuracy; among equal
  // ones the lowest validation loss, then the earliest) and the accuracies there.
  uint32_t selected_epoch = 0;  // 0: the run has no validation part
  bool has_validation() const { return selected_epoch > 0; }
  double selected_validation_accuracy = 0, selected_test_accuracy = 0;
  double mean_train_seconds = 0;
  uint32_t resumed_after = 0;  // epochs found done in out_dir
};

Expected<RunSummary> RunTraining(const TrainingRun& run, const data::TrainingData& data);
// The summary of a run's history (what RunTraining returns).
RunSummary SummarizeHistory(const std::vector<train::EpochMetrics>& history);
// Its summary.json fields: epochs, final_epoch, best_test_epoch (chosen on the test split),
// validation_chosen_epoch (with a validation part) and mean_train_seconds_per_epoch.
nlohmann::json RunSummaryJson(const RunSummary& summary);

}  // namespace taxel::runs
