#include <cstdio>
#include <filesystem>
#include <fstream>

#include "cli/commands.h"
#include "compiler/pipeline.h"
#include "support/tensor_io.h"

namespace taxel::cli {

int ReportError(const Status& status) {
  std::fprintf(stderr, "taxel: error: %s\n", status.message().c_str());
  return 1;
}

std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(path, ec);
  return ec ? path : absolute.string();
}

bool IsPlanFile(const std::string& path) {
  if (std::filesystem::path(path).extension() == ".plan") return true;
  // A FIFO or device is not opened here (it could block); loading it reports what it is.
  if (!CheckRegularFile(path).ok()) return false;
  std::ifstream in(path, std::ios::binary);
  char magic[8] = {};
  return in.read(magic, sizeof magic) && std::string(magic, sizeof magic) == "TAXELPLN";
}

std::string JsonText(const nlohmann::json& value) {
  return value.dump(1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Expected<executor::Executor> LoadExecutor(const std::string& path, const std::string& weights_override) {
  if (IsPlanFile(path)) {
    if (!weights_override.empty()) {
      return Status::Error("--weights applies to model files; " + path + " is a compiled plan");
    }
    return executor::Executor::Load(path);
  }
  const std::string weights =
      weights_override.empty() ? "" : AbsolutePath(weights_override);
  auto compiled = compiler::CompileModelFile(path, compiler::CompileOptions{}, weights);
  if (!compiled.ok()) return compiled.status();
  return executor::Executor::Create(std::move(compiled->plan), path);
}

}  // namespace taxel::cli
