// taxel init: fresh, seeded weights for every external tensor a model file names, written to the
// safetensors file(s) it names. Large models (the FNN baseline's 580 MB) are never committed;
// they are drawn here, the same bits for the same seed on every machine.
#include <cstdio>
#include <filesystem>
#include <map>

#include "cli/commands.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "train/init.h"

namespace taxel::cli {
namespace {

struct InitArgs {
  std::string model;
  uint64_t seed = 0;
  std::string output;  // instead of the file(s) the model names
  bool force = false;
};

// Every tensor the model holds, with the (file, key) it came from.
void Collect(ir::Tensor& t, std::vector<ir::Tensor*>& out) {
  if (t.present && t.origin.find(':') != std::string::npos) out.push_back(&t);
}
std::vector<ir::Tensor*> ExternalTensors(ir::Model& model) {
  std::vector<ir::Tensor*> out;
  for (ir::Layer& layer : model.layers) ir::ForEachTensor(layer.kind, [&](ir::Tensor& t) { Collect(t, out); });
  return out;
}

int RunInit(const InitArgs& args) {
  ir::ImportOptions options;
  options.architecture_only = true;
  auto model = ir::ImportModelFile(args.model, options);
  if (!model.ok()) return ReportError(model.status());
  if (Status bounded = train::CheckInitializable(*model, args.model); !bounded.ok()) return ReportError(bounded);
  // Initialization fills values and keeps each tensor's origin "file:key".
  train::InitializeParameters(*model, args.seed);
  auto analysis = ir::ValidateModel(*model);
  if (!analysis.ok()) return ReportError(analysis.status());
  std::map<std::string, std::map<std::string, FloatTensor>> files;  // file -> key -> tensor
  for (ir::Tensor* t : ExternalTensors(*model)) {
    const size_t colon = t->origin.rfind(':');
    const std::string file = args.output.empty() ? t->origin.substr(0, colon) : args.output;
    files[file][t->origin.substr(colon + 1)] = FloatTensor{t->shape, std::move(t->values)};
  }
  if (files.empty()) return ReportError(Status::Error(args.model + ": names no external tensors to initialize"));
  const std::filesystem::path base = std::filesystem::path(args.model).parent_path();
  for (const auto& [file, tensors] : files) {
    std::filesystem::path path = file;
    if (path.is_relative() && args.output.empty()) path = base / path;
    std::error_code ec;
    if (!args.force && std::filesystem::exists(path, ec)) {
      return ReportError(Status::Error(path.string() + ": exists; expected a new file (pass --force to replace it)"));
    }
    uint64_t floats = 0;
    for (const auto& [key, t] : tensors) floats += t.data.size();
    if (Status written = WriteSafetensors(path.string(), tensors); !written.ok()) return ReportError(written);
    std::printf("%s: %zu tensors, %llu parameters (%.1f MB), seed %llu\n", path.string().c_str(), tensors.size(),
                static_cast<unsigned long long>(floats), floats * 4 / 1e6, static_cast<unsigned long long>(args.seed));
  }
  return 0;
}

}  // namespace

void AddInitCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<InitArgs>();
  CLI::App* cmd = app.add_subcommand(
      "init", "Write fresh seeded weights (PyTorch-style initialization) for every external tensor of a model");
  cmd->add_option("model", args->model, "Model file (.pbtxt/.pb)")->required();
  cmd->add_option("--seed", args->seed, "Random seed (Mersenne Twister; the same bits on every machine)");
  cmd->add_option("-o,--output", args->output, "Write every tensor to this safetensors file instead");
  cmd->add_flag("--force", args->force, "Replace existing weights files");
  cmd->callback([args, &exit_code] { exit_code = RunInit(*args); });
}

}  // namespace taxel::cli
