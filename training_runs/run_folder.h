// A run folder: what identifies the run (run.json), its resumable state, its checkpoints and its
// summary. Shared by the spiking and static epoch loops and by the sweep.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::runs {

// Creates out_dir; if it holds the state of the same run (run.json equals `config`) and not
// `restart`, calls load_state on it and returns true; otherwise writes run.json, returns false.
Expected<bool> OpenRunFolder(const std::string& out_dir, const std::string& config, bool restart,
                             const std::function<Status(const std::string& state_path)>& load_state);
// <dir>/<stem>.pbtxt + .safetensors, described as "<stem> checkpoint: <what>".
Status WriteCheckpoint(Expected<ir::Model> trained, const std::string& dir, const std::string& stem,
                       const std::string& what);
// <dir>/summary.json, what the comparison scripts, the sweep and taxel.train read.
Status WriteSummary(const std::string& dir, const nlohmann::json& summary);

// JSON text that never throws: bytes that are not UTF-8 (names come from files) are replaced.
std::string JsonText(const nlohmann::json& value);

}  // namespace taxel::runs
