// The one epoch loop of a training run, for both model families: resume from the run folder,
// then per epoch train, rewrite metrics.csv and curves.svg, write the checkpoints the epoch
// earned (final; best; selected), then the resumable state, then report. A family supplies its
// trainer through EpochTrainer; what it measures and how it chooses stays with it.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::runs {

// What one finished epoch asks the loop to write.
struct EpochRecord {
  std::string metrics_csv;               // the whole history
  std::string curves_svg;                // the whole history
  std::string checkpoint_note;           // "epoch 3, test accuracy 88.19%"
  std::vector<std::string> checkpoints;  // stems to write: "final", and "best", "selected" when earned
  std::string progress_line;             // printed when verbose
  nlohmann::json row;                    // on_epoch's argument
};

class EpochTrainer {
 public:
  virtual ~EpochTrainer() = default;
  virtual uint32_t epochs_done() const = 0;
  virtual Status LoadState(const std::string& path) = 0;
  virtual Status SaveState(const std::string& path) = 0;
  virtual Expected<ir::Model> TrainedModel() const = 0;
  // Trains one epoch (reporting progress) and returns what to write for it.
  virtual EpochRecord RunEpoch(const std::function<void(size_t done, size_t total)>& progress) = 0;
};

struct EpochLoopOptions {
  std::string out_dir;
  std::string config;  // what identifies the run, compared on resume (JSON text)
  bool restart = false;
  bool verbose = false;
  std::string label;
  uint32_t epochs = 0;
  size_t train_samples = 0;  // for the progress bar
  std::function<Status(const nlohmann::json& epoch)> on_epoch;
  // Called once the folder is open (resumed or new), before the first epoch.
  std::function<Status()> on_open;
};

// Returns the epochs found done in out_dir (0 for a new run).
Expected<uint32_t> RunEpochLoop(EpochTrainer& trainer, const EpochLoopOptions& options);

}  // namespace taxel::runs
