#include "data/sample_set.h"

#include <algorithm>
#include <filesystem>
#include <regex>

#include "support/tensor_io.h"

namespace taxel::data {
namespace {

Expected<SampleSet> LoadDirectory(const std::string& dir) {
  static const std::regex kName(R"(sample_(\d+)_label_(\d+)\.npy)");
  struct Entry {
    uint64_t index;
    int32_t label;
    std::string path;
  };
  std::vector<Entry> entries;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::filesystem::directory_entry& item = *it;
    std::smatch m;
    const std::string name = item.path().filename().string();
    std::error_code type_ec;
    if (!item.is_regular_file(type_ec) || !std::regex_match(name, m, kName)) continue;
    if (m[1].length() > 12 || m[2].length() > 6) {
      return Status::Error(item.path().string() + ": sample index or label too large");
    }
    entries.push_back({std::stoull(m[1]), std::stoi(m[2]), item.path().string()});
  }
  if (ec) return Status::Error(dir + ": cannot list the directory: " + ec.message());
  if (entries.empty()) {
    return Status::Error(dir + ": expected EvTouch samples named sample_<i>_label_<c>.npy, found none");
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return a.index != b.index ? a.index < b.index : a.path < b.path;
  });
  SampleSet set;
  for (const Entry& e : entries) {
    auto tensor = ReadNpy(e.path);
    if (!tensor.ok()) return tensor.status();
    if (set.sample_shape.empty()) {
      if (tensor->shape.size() != 3) {
        return Status::Error(e.path + ": expected one sample [taxels, channels, time bins], found shape " +
                             ShapeToString(tensor->shape));
      }
      set.sample_shape = tensor->shape;
      set.data.reserve(entries.size() * tensor->data.size());
    } else if (tensor->shape != set.sample_shape) {
      return Status::Error(e.path + ": expected shape " + ShapeToString(set.sample_shape) +
                           " like " + set.files.front() + ", found " + ShapeToString(tensor->shape));
    }
    set.data.insert(set.data.end(), tensor->data.begin(), tensor->data.end());
    set.files.push_back(e.path);
    set.labels.push_back(e.label);
  }
  return set;
}

}  // namespace

Expected<SampleSet> LoadSamples(const std::string& path, const ShapeCheck& check_shape) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return LoadDirectory(path);
  auto tensor = ReadNpy(path);
  if (!tensor.ok()) return tensor.status();
  if (check_shape) TAXEL_RETURN_IF_ERROR(check_shape(tensor->shape).WithContext(path));
  SampleSet set;
  std::vector<int64_t> shape = tensor->shape;
  if (shape.size() == 3) shape.insert(shape.begin(), 1);
  if (shape.size() != 4) {
    return Status::Error(path + ": expected [taxels, channels, time bins] or [batch, taxels, channels, "
                         "time bins], found shape " + ShapeToString(tensor->shape));
  }
  if (shape[0] == 0) {
    return Status::Error(path + ": expected at least one sample, found shape " + ShapeToString(tensor->shape));
  }
  for (size_t d = 1; d < shape.size(); ++d) {
    if (shape[d] == 0) {
      return Status::Error(path + ": expected samples of at least one value, found shape " + ShapeToString(tensor->shape));
    }
  }
  set.sample_shape.assign(shape.begin() + 1, shape.end());
  set.data = std::move(tensor->data);
  static const std::regex kName(R"(.*sample_\d+_label_(\d+)\.npy)");
  std::smatch m;
  const int32_t label = shape[0] == 1 && std::regex_match(path, m, kName) && m[1].length() < 7
                            ? std::stoi(m[1]) : -1;
  for (int64_t b = 0; b < shape[0]; ++b) {
    set.files.push_back(shape[0] == 1 ? path : path + "[" + std::to_string(b) + "]");
    set.labels.push_back(label);
  }
  return set;
}

}  // namespace taxel::data
