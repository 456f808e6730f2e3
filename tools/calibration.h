// How a plan with lower-precision weights compares with the f32 plan of the same model on
// labelled data: each plan's accuracy and how often their predictions agree. Scales come from
// the weights alone, so the data only measures; nothing is fitted to it.
#pragma once

#include <cstddef>
#include <string>

#include "executor/executor.h"
#include "support/status.h"

namespace taxel::tools {

struct CalibrationReport {
  std::string data;      // the folder read
  size_t samples = 0;
  bool is_static = false;
  // Spiking: top-1 accuracy; static: exact match (every sigmoid output > 0.5 equals its label).
  double reference_accuracy = 0, candidate_accuracy = 0;
  // Samples whose predictions are the same (the class; static: the whole label vector).
  double agreement = 0;
  double max_score_difference = 0;  // largest |score difference| over samples and outputs
};

// `data`: an EvTouch sample folder (sample_<i>_label_<c>.npy) for spiking plans, a frames split
// (*.safetensors with labels) for static ones; a folder holding test/ is read from test/.
// Refused, naming the folder: data that do not fit the plan's inputs or outputs, samples
// without labels, plans of different models.
Expected<CalibrationReport> Calibrate(const executor::Executor& reference, const executor::Executor& candidate,
                                      const std::string& data, int threads = 1);

}  // namespace taxel::tools
