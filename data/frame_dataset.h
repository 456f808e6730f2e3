// Reading a folder of frames (the taxel-frames/1 layout that `taxel simulate` writes, and that
// recorded data can use too): DIR/train/*.safetensors and DIR/test/*.safetensors, one file per
// trial (or a trial's share of frames), each holding float tensors [F, ...] with the same field
// names; `labels` [F, K] of 0/1 is required, other fields are free (e.g. tactile [F, 384, 3],
// positions [F, 384, 3], joints [F, 16]). DIR/dataset.json is optional.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "support/status.h"

namespace taxel::data {

// One field over all frames of a split: values [num_frames, frame_shape...], row-major.
struct FrameField {
  std::vector<int64_t> frame_shape;  // per frame, e.g. [384, 3]
  int64_t frame_size = 0;            // product of frame_shape
  std::vector<float> values;
};

struct FrameSplit {
  std::string dir;
  int64_t num_frames = 0;
  std::map<std::string, FrameField> fields;  // by name; "labels" is always present
  std::vector<std::string> files;            // file names in sorted order
  std::vector<std::map<std::string, std::string>> file_metadata;  // each file's __metadata__
  std::vector<uint32_t> frame_file;          // per frame: index into files (the trial)
  std::vector<uint32_t> frame_in_file;       // per frame: its row in that file

  const FrameField& labels() const { return fields.at("labels"); }
  int64_t num_labels() const { return labels().frame_size; }
};

struct FrameLoadOptions {
  // Refuses splits holding more floats than this, before the values are gathered.
  int64_t max_total_floats = int64_t{1} << 31;
};

// Reads every *.safetensors (also .safetensors.gz) in `split_dir` in sorted name order and
// concatenates their frames. Refused, naming the file and field, with what was expected and
// found: no files or no frames; a file without `labels`, or without (or with more than) the
// fields of the first file; per-frame shapes that differ between files; fields of one file with
// different frame counts; labels not 0/1; non-finite values; more than max_total_floats.
Expected<FrameSplit> LoadFrameSplit(const std::string& split_dir, const FrameLoadOptions& options = {});

struct FrameDataset {
  FrameSplit train, test;
  bool has_manifest = false;              // whether dataset.json was there
  std::optional<bool> simulated;          // its "simulated"
  std::vector<std::string> property_names;  // its "properties", else label_0, label_1, ...
  std::string split_kind;                 // its "split" ("trial" or "frame"), if given
};

// DIR/train and DIR/test (same fields and per-frame shapes) and DIR/dataset.json if present
// (its format must be taxel-frames/1; its property names must match the label count).
Expected<FrameDataset> LoadFrameDataset(const std::string& dir, const FrameLoadOptions& options = {});

}  // namespace taxel::data
