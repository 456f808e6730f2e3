// The taxel-frames/1 layout's names, shared by its reader (data/frame_dataset) and the
// simulator's writer (sim/dataset_writer), so that the two cannot drift apart.
#pragma once

namespace taxel::data::frames {

inline constexpr char kFormat[] = "taxel-frames/1";  // dataset.json's "format"
inline constexpr char kManifestFile[] = "dataset.json";
inline constexpr char kTrainDir[] = "train";
inline constexpr char kTestDir[] = "test";
inline constexpr char kLabelsField[] = "labels";  // [F, K] of 0/1, the one required field

}  // namespace taxel::data::frames
