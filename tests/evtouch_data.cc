#include "tests/evtouch_data.h"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <regex>

#include "support/tensor_io.h"
#include "tests/test_paths.h"

namespace taxel::testing {
namespace {

namespace fs = std::filesystem;

fs::path DataRoot() {
#ifdef TAXEL_BINARY_DIR
  return fs::path(TAXEL_BINARY_DIR) / "data";
#else
  return fs::temp_directory_path() / "taxel_data";
#endif
}

// Unzips into a private folder and renames, so concurrent tests never see half a data set.
std::string EnsureUnzipped(const std::string& dataset) {
  const fs::path target = DataRoot() / dataset;
  if (fs::exists(target)) return "";
  const std::string zip = SharedDir() + "/data/" + dataset + ".zip";
  if (!fs::exists(zip)) return zip + " not found (set TAXEL_SHARED_DIR)";
  const fs::path staging = DataRoot() / (dataset + ".unzipping." + std::to_string(::getpid()));
  fs::create_directories(staging);
  const std::string cmd = "cd '" + staging.string() + "' && cmake -E tar xf '" + fs::absolute(zip).string() + "'";
  const int rc = std::system(cmd.c_str());
  std::error_code ec;
  if (rc == 0) fs::rename(staging / dataset, target, ec);
  fs::remove_all(staging, ec);
  if (!fs::exists(target)) return "could not unzip " + zip;
  return "";
}

}  // namespace

EvTouchSplit LoadEvTouchSplit(const std::string& dataset, const std::string& split) {
  EvTouchSplit out;
  out.error = EnsureUnzipped(dataset);
  if (!out.error.empty()) return out;
  const fs::path dir = DataRoot() / dataset / split;
  std::vector<std::tuple<int64_t, int32_t, std::string>> files;
  const std::regex name(R"(sample_(\d+)_label_(\d+)\.npy)");
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::smatch m;
    const std::string f = e.path().filename().string();
    if (std::regex_match(f, m, name)) files.emplace_back(std::stoll(m[1]), std::stoi(m[2]), e.path().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    out.error = "no samples in " + dir.string();
    return out;
  }
  std::vector<int64_t> shape;
  for (const auto& [index, label, path] : files) {
    auto t = ReadNpy(path);
    if (!t.ok() || (!shape.empty() && t->shape != shape)) {
      out.error = t.ok() ? path + ": shape differs from the other samples" : t.status().message();
      out.data.clear();
      return out;
    }
    shape = t->shape;
    out.data.insert(out.data.end(), t->data.begin(), t->data.end());
    out.labels.push_back(label);
  }
  out.shape = {static_cast<int64_t>(files.size())};
  out.shape.insert(out.shape.end(), shape.begin(), shape.end());
  return out;
}

}  // namespace taxel::testing
