// A validation part held out of a training split, for choosing the epoch without looking at the
// test split. Chosen per class (stratified) from a fixed seed, or read from a file of sample
// names; either way it is written to the run folder as such a file, so that it can be reused.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/frame_dataset.h"
#include "data/sample_set.h"
#include "support/status.h"

namespace taxel::data {

// `spec`: a fraction in (0, 1): per class, round(fraction x the class's samples), at least 1 and
// at most all but one; or the path of a file naming the held-out samples, one file name per line
// (as sample_<i>_label_<c>.npy; '#' starts a comment).
struct ValidationChoice {
  std::vector<size_t> held_out;  // indices into the training set, ascending
  std::string how;               // how they were chosen, for the written file's header
};
Expected<ValidationChoice> ChooseValidation(const SampleSet& train, const std::string& spec, uint64_t seed);

// Moves the samples at `held_out` (ascending) from `train` into a new set, keeping file order.
SampleSet SplitOff(SampleSet& train, const std::vector<size_t>& held_out);

// The file ChooseValidation reads back: a comment saying how the part was chosen, then one
// sample file name per line.
std::string ValidationFileText(const SampleSet& validation, const std::string& how_chosen);

// The same for a frames folder, by whole trials (files), since the frames of one grasp are
// nearly the same: a fraction of each class, a class being a label vector (a trial's first
// frame's labels), or a file naming trial files (as sponge_t03.safetensors).
Expected<ValidationChoice> ChooseValidationTrials(const FrameSplit& train, const std::string& spec, uint64_t seed);
// Moves the frames of the files at `held_out` (ascending indices into train.files) into a new split.
FrameSplit SplitOffTrials(FrameSplit& train, const std::vector<size_t>& held_out);
std::string ValidationFileText(const FrameSplit& validation, const std::string& how_chosen);

}  // namespace taxel::data
