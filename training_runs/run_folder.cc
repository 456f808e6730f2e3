#include "training_runs/run_folder.h"

#include <filesystem>

#include "ir/model_export.h"
#include "support/tensor_io.h"

namespace taxel::runs {

namespace fs = std::filesystem;

Status WriteCheckpoint(Expected<ir::Model> trained, const std::string& dir, const std::string& stem,
                       const std::string& what) {
  if (!trained.ok()) return trained.status();
  ir::Model& model = *trained;
  model.producer = "taxel train";
  model.description = stem + " checkpoint: " + what;
  return ir::ExportModel(model, (fs::path(dir) / (stem + ".pbtxt")).string(), stem + ".safetensors");
}

Expected<bool> OpenRunFolder(const std::string& out_dir, const std::string& config, bool restart,
                             const std::function<Status(const std::string& state_path)>& load_state) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status::Error(out_dir + ": cannot create the output folder: " + ec.message());
  const std::string state_path = (fs::path(out_dir) / "state.safetensors").string();
  const std::string config_path = (fs::path(out_dir) / "run.json").string();
  if (!restart && fs::exists(state_path)) {
    auto saved = ReadFileToString(config_path);
    if (!saved.ok()) return saved.status().WithContext("resuming " + out_dir);
    if (*saved != config) {
      return Status::Error(out_dir + ": holds the state of a different run (" + config_path +
                           " differs from this command's settings); use --restart or another --out folder");
    }
    TAXEL_RETURN_IF_ERROR(load_state(state_path).WithContext("resuming " + out_dir));
    return true;
  }
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically(config_path, config));
  return false;
}

Status WriteSummary(const std::string& dir, const nlohmann::json& summary) {
  return WriteFileAtomically((fs::path(dir) / "summary.json").string(), JsonText(summary) + "\n");
}

std::string JsonText(const nlohmann::json& value) {
  return value.dump(1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace taxel::runs
