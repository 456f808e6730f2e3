// Writes a simulated data set in the taxel-frames/1 layout:
//
//   OUT_DIR/dataset.json   format, "simulated": true, what is left out, the generator's options
//                          and seed, the split, property names, objects, frame counts
//   OUT_DIR/train/<object>_t<NN>.safetensors   one file per trial (split "trial"), or the
//   OUT_DIR/test/<object>_t<NN>.safetensors    trial's share of frames (split "frame")
//
// Each file holds float32 `tactile` [F, 384, 3], `positions` [F, 384, 3], `joints` [F, 16] and
// `labels` [F, 5] (0/1), with string metadata ("simulated", "object", "trial", "seed", ...).
// Everything is written into a temporary sibling folder that is renamed to OUT_DIR at the end,
// so an error leaves no half-written data set.
#pragma once

#include <string>
#include <vector>

#include "sim/grasp_simulator.h"
#include "support/status.h"

namespace taxel::sim {

enum class SplitMode { kTrial, kFrame };

// The units of the written readings and positions: chosen so that the values a network sees are
// of order 1 (contact readings 1-10, positions about 1), as the features of a tared, scaled
// sensor would be, since the models take them without normalization.
inline constexpr double kReadingUnitNewtons = 0.1;  // a tactile reading of 1 is 0.1 N
inline constexpr double kPositionUnitMetres = 0.1;  // a position of 1 is 10 cm

struct DatasetOptions {
  SimOptions sim;
  int trials_per_object = 10;
  SplitMode split = SplitMode::kTrial;
  double test_fraction = 0.2;
  std::vector<std::string> objects;  // names from StandardObjects(); empty: all 8
  bool force = false;                // replace an existing non-empty OUT_DIR
  // Recorded in dataset.json.
  std::string sensor_path, sensor_name, kinematics_path;
};

struct ObjectSummary {
  std::string name;
  int trials = 0, untouched_trials = 0;
  int64_t train_frames = 0, test_frames = 0;
  double mean_normal_n = 0;        // mean noise-free normal force per taxel and frame
  double contact_fraction = 0;     // fraction of taxel-frames in contact
};

struct DatasetSummary {
  int64_t train_frames = 0, test_frames = 0;
  int train_files = 0, test_files = 0;
  std::vector<ObjectSummary> objects;
};

// Bounds and consistency of the options (trials, frames, total size, split, object names).
Status ValidateDatasetOptions(const DatasetOptions& options);

// Simulates every trial and writes the data set to `out_dir`.
Expected<DatasetSummary> WriteSimulatedDataset(const std::string& out_dir, const DatasetOptions& options,
                                               const HandKinematics& hand, const SkinLayout& skin);

// Which trials of an object go to test (split "trial"), sorted; drawn from the seed.
std::vector<int> TestTrials(uint64_t seed, const std::string& object, int trials, double test_fraction);

}  // namespace taxel::sim
