// `taxel train` as a library call (the CLI and the Python module use it): the settings a run is
// made of, the model with fresh weights, and one call that trains a spiking or static model on
// its data set into a run folder.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "ir/model.h"
#include "support/status.h"
#include "train/trainer.h"

namespace taxel::runs {

// The settings `taxel train` and `taxel sweep` share.
struct TrainSettings {
  uint32_t epochs = 100;
  uint64_t seed = 0;
  uint32_t batch_size = 1;
  double learning_rate = 1e-3;
  uint32_t lr_step_epochs = 40;
  double lr_step_factor = 0.1;
  bool shuffle = false;
  bool init_from_model = false;
  unsigned threads = 1;
  // Both families (static models hold out whole trials):
  std::string validation;  // FRACTION or FILE of the training split held out to choose the epoch; empty: none
  // Spiking models only (see the training docs):
  uint64_t validation_seed = 0;
  std::string lr_schedule = "step";  // step or cosine
  double weight_decay = 0.0;
  float surrogate_half_width = 0.5f;
  uint32_t augment_shift = 0, augment_jitter = 0;
  double augment_taxel_dropout = 0.0, augment_polarity_flip = 0.0;
  std::string augment_mirror = "none";  // none, x or y
  bool learn_lif = false;               // train each LIF layer's decay and threshold (PLIF-style)
  // Whether any option above differs from its default (static models refuse them).
  bool UsesSpikingOnlyOptions() const;
};
train::TrainOptions TrainOptionsFrom(const TrainSettings& settings);
// The checks the CLI's options make (epochs, batch size, threads, schedule, mirror, surrogate
// width), for callers that do not come through it (Python, a sweep's description file).
Status CheckTrainSettings(const TrainSettings& settings);
// The model's architecture with fresh weights from settings.seed (or its own, init_from_model).
Expected<ir::Model> LoadModelForTraining(const std::string& path, const TrainSettings& settings);

// Trains the model's architecture on `data`, writes the run folder `out` (resuming a run found
// there), and returns what its summary.json holds.
struct TrainRequest {
  std::string model;
  std::string data;
  std::string out;  // default: runs/<model>-seed<S>
  TrainSettings common;
  bool restart = false;
  std::string loss = "bce";       // static models: bce or mse
  bool batch_size_given = false;  // static models train at batch 32 unless given
  bool verbose = true;            // progress bars and one line per epoch on stdout
  std::string identity_suffix;    // appended to the run's identity (run.json): a sweep names its run
  nlohmann::json summary_extra = nlohmann::json::object();  // more summary.json fields (a sweep's variant)
  // After each epoch, with its metrics; an error stops the run and is returned.
  std::function<Status(const nlohmann::json& epoch)> on_epoch;
};
Expected<nlohmann::json> TrainModel(const TrainRequest& request);
// What TrainModel checks of a static model's request before it trains (options, loss, the
// frames folder, the validation part, binding to the model), without training: a static
// sweep's submission calls it so that no task is sent that would fail.
Status CheckStaticTrainRequest(const TrainRequest& request);

// What identifies a run for resuming (JSON text).
std::string RunConfigJson(const std::string& model, const std::string& data, const TrainSettings& settings);

}  // namespace taxel::runs
