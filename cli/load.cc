#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "compiler/pipeline.h"

namespace taxel::cli {

int ReportError(const Status& status) {
  std::fprintf(stderr, "taxel: error: %s\n", status.message().c_str());
  return 1;
}

Expected<executor::Executor> LoadExecutor(const std::string& path, const std::string& weights_override) {
  if (std::filesystem::path(path).extension() == ".plan") {
    if (!weights_override.empty()) {
      return Status::Error("--weights applies to model files; " + path + " is a compiled plan");
    }
    return executor::Executor::Load(path);
  }
  const std::string weights =
      weights_override.empty() ? "" : std::filesystem::absolute(weights_override).string();
  auto compiled = compiler::CompileModelFile(path, compiler::CompileOptions{}, weights);
  if (!compiled.ok()) return compiled.status();
  return executor::Executor::Create(std::move(compiled->plan), path);
}

}  // namespace taxel::cli
