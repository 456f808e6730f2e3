// An event data set as training reads it: <dir>/train and <dir>/test sample folders (as the
// EvTouch zips unpack), and optionally a validation part held out of the training split.
#pragma once

#include <cstdint>
#include <string>

#include "data/sample_set.h"
#include "support/status.h"

namespace taxel::data {

// `validation`, when not empty, is held out of the training split (HoldOutValidation) and
// chooses the epoch.
struct TrainingData {
  std::string dir;
  SampleSet train, test, validation;
  std::string validation_source;  // how `validation` was chosen, for its file's header
};
Expected<TrainingData> LoadTrainingData(const std::string& dir);
// Moves the part `spec` names (see ChooseValidation) from data.train into data.validation.
Status HoldOutValidation(TrainingData& data, const std::string& spec, uint64_t seed);

}  // namespace taxel::data
