#include "tools/load_executor.h"

#include <filesystem>
#include <fstream>

#include "compiler/pipeline.h"
#include "plan/plan_io.h"
#include "support/tensor_io.h"

namespace taxel::tools {

bool IsPlanFile(const std::string& path) {
  if (std::filesystem::path(path).extension() == ".plan") return true;
  // A FIFO or device is not opened here (it could block); loading it reports what it is.
  if (!CheckRegularFile(path).ok()) return false;
  std::ifstream in(path, std::ios::binary);
  char magic[plan::kPlanMagic.size()] = {};
  return in.read(magic, sizeof magic) && std::string_view(magic, sizeof magic) == plan::kPlanMagic;
}

Expected<executor::Executor> LoadExecutor(const std::string& path, const std::string& weights_override) {
  if (IsPlanFile(path)) {
    if (!weights_override.empty()) {
      return Status::Error("--weights applies to model files; " + path + " is a compiled plan");
    }
    return executor::Executor::Load(path);
  }
  const std::string weights = weights_override.empty() ? "" : AbsolutePath(weights_override);
  auto compiled = compiler::CompileModelFile(path, compiler::CompileOptions{}, weights);
  if (!compiled.ok()) return compiled.status();
  return executor::Executor::Create(std::move(compiled->plan), path);
}

}  // namespace taxel::tools
