#include "data/frame_dataset.h"

#include "data/frame_format.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "support/tensor_io.h"
#include "support/json_checks.h"

namespace taxel::data {
namespace {

namespace fs = std::filesystem;

bool IsFrameFile(const std::string& name) {
  auto ends = [&](const std::string& suffix) {
    return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  return ends(".safetensors") || ends(".safetensors.gz");
}

std::string FrameShapeText(const std::vector<int64_t>& shape) { return ShapeToString(shape) + " per frame"; }

}  // namespace

Expected<FrameSplit> LoadFrameSplit(const std::string& split_dir, const FrameLoadOptions& options) {
  FrameSplit split;
  split.dir = split_dir;
  std::error_code ec;
  if (!fs::is_directory(split_dir, ec)) {
    return Status::Error(split_dir + ": expected a folder of .safetensors frame files, found " +
                         (fs::exists(split_dir, ec) ? "a file" : "nothing"));
  }
  for (const auto& entry : fs::directory_iterator(split_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (IsFrameFile(name) && entry.is_regular_file(ec)) split.files.push_back(name);
  }
  if (ec) return Status::Error(split_dir + ": cannot list the folder (" + ec.message() + ")");
  std::sort(split.files.begin(), split.files.end());
  if (split.files.empty()) {
    return Status::Error(split_dir + ": expected at least one .safetensors frame file, found none");
  }

  int64_t total_floats = 0;
  for (size_t fi = 0; fi < split.files.size(); ++fi) {
    const std::string path = (fs::path(split_dir) / split.files[fi]).string();
    TAXEL_ASSIGN_OR_RETURN(SafetensorsFile file, SafetensorsFile::Open(path));
    const std::vector<std::string> names = file.names();
    if (!file.contains(frames::kLabelsField)) {
      return Status::Error(path + ": expected a field 'labels' [frames, properties] of 0/1, found none (fields: " +
                           [&] { std::string s; for (const auto& n : names) s += (s.empty() ? "" : ", ") + n; return s.empty() ? std::string("none") : s; }() + ")");
    }
    if (fi == 0) {
      for (const std::string& n : names) split.fields[n];
    } else {
      for (const auto& [n, field] : split.fields) {
        if (!file.contains(n)) {
          return Status::Error(path + ": field '" + n + "': expected it, as in " + split.files[0] + ", found none");
        }
      }
      for (const std::string& n : names) {
        if (!split.fields.count(n)) {
          return Status::Error(path + ": field '" + n + "': expected only the fields of " + split.files[0] +
                               ", found this one too");
        }
      }
    }
    // Shapes first: frame counts and per-frame shapes, and the size bound, before gathering.
    int64_t frames = -1;
    std::string frames_from;
    std::map<std::string, FloatTensor> tensors;
    int64_t file_floats = 0;
    for (const std::string& n : names) {
      TAXEL_ASSIGN_OR_RETURN(FloatTensor t, file.Get(n));
      if (t.shape.empty()) {
        return Status::Error(path + ": field '" + n + "': expected [frames, ...], found a scalar");
      }
      const std::vector<int64_t> frame_shape(t.shape.begin() + 1, t.shape.end());
      if (frames < 0) {
        frames = t.shape[0];
        frames_from = n;
      } else if (t.shape[0] != frames) {
        return Status::Error(path + ": field '" + n + "': expected " + std::to_string(frames) +
                             " frames, as field '" + frames_from + "' has, found " + std::to_string(t.shape[0]) +
                             " (shape " + ShapeToString(t.shape) + ")");
      }
      FrameField& field = split.fields[n];
      if (fi == 0) {
        field.frame_shape = frame_shape;
        field.frame_size = 1;
        for (int64_t d : frame_shape) field.frame_size *= d;
      } else if (field.frame_shape != frame_shape) {
        if (n == frames::kLabelsField) {
          return Status::Error(path + ": field 'labels': expected " + ShapeToString(field.frame_shape) +
                               " labels per frame, as in " + split.files[0] + ", found " +
                               ShapeToString(frame_shape));
        }
        return Status::Error(path + ": field '" + n + "': expected " + FrameShapeText(field.frame_shape) +
                             ", as in " + split.files[0] + ", found " + FrameShapeText(frame_shape));
      }
      if (n == frames::kLabelsField && frame_shape.size() != 1) {
        return Status::Error(path + ": field 'labels': expected [frames, properties], found " + ShapeToString(t.shape));
      }
      file_floats += static_cast<int64_t>(t.data.size());
      tensors[n] = std::move(t);
    }
    if (total_floats + file_floats > options.max_total_floats) {
      return Status::Error(path + ": expected at most " + std::to_string(options.max_total_floats) +
                           " values in the split " + split_dir + ", found " +
                           std::to_string(total_floats + file_floats) + " with this file");
    }
    total_floats += file_floats;
    // Values: finite everywhere, labels 0 or 1.
    for (const auto& [n, t] : tensors) {
      const int64_t size = split.fields[n].frame_size;
      for (size_t i = 0; i < t.data.size(); ++i) {
        const float v = t.data[i];
        const std::string at = size > 0 ? " at frame " + std::to_string(static_cast<int64_t>(i) / size) +
                                              ", value " + std::to_string(static_cast<int64_t>(i) % size)
                                        : "";
        if (n == frames::kLabelsField && !(v == 0.f || v == 1.f)) {
          return Status::Error(path + ": field 'labels'" + at + ": expected 0 or 1, found " + std::to_string(v));
        }
        if (!std::isfinite(v)) {
          return Status::Error(path + ": field '" + n + "'" + at + ": expected a finite value, found " + std::to_string(v));
        }
      }
    }
    for (auto& [n, t] : tensors) {
      FrameField& field = split.fields[n];
      field.values.insert(field.values.end(), t.data.begin(), t.data.end());
    }
    for (int64_t r = 0; r < frames; ++r) {
      split.frame_file.push_back(static_cast<uint32_t>(fi));
      split.frame_in_file.push_back(static_cast<uint32_t>(r));
    }
    split.num_frames += frames;
    split.file_metadata.push_back(file.metadata());
  }
  if (split.num_frames == 0) {
    return Status::Error(split_dir + ": expected at least one frame, found " + std::to_string(split.files.size()) +
                         " file(s) with 0 frames");
  }
  if (split.labels().frame_size == 0) {
    return Status::Error(split_dir + ": field 'labels': expected at least one label per frame, found [0]");
  }
  return split;
}

Expected<FrameDataset> LoadFrameDataset(const std::string& dir, const FrameLoadOptions& options) {
  FrameDataset data;
  TAXEL_ASSIGN_OR_RETURN(data.train, LoadFrameSplit((fs::path(dir) / frames::kTrainDir).string(), options));
  TAXEL_ASSIGN_OR_RETURN(data.test, LoadFrameSplit((fs::path(dir) / frames::kTestDir).string(), options));
  for (const auto& [n, field] : data.train.fields) {
    const auto it = data.test.fields.find(n);
    if (it == data.test.fields.end()) {
      return Status::Error(dir + "/test: field '" + n + "': expected it, as train/ has it, found none");
    }
    if (it->second.frame_shape != field.frame_shape) {
      return Status::Error(dir + "/test: field '" + n + "': expected " + FrameShapeText(field.frame_shape) +
                           ", as in train/, found " + FrameShapeText(it->second.frame_shape));
    }
  }
  for (const auto& [n, field] : data.test.fields) {
    if (!data.train.fields.count(n)) {
      return Status::Error(dir + "/test: field '" + n + "': expected only the fields of train/, found this one too");
    }
  }
  const int64_t labels = data.train.num_labels();
  const std::string manifest_path = (fs::path(dir) / frames::kManifestFile).string();
  std::error_code ec;
  if (fs::exists(manifest_path, ec)) {
    TAXEL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(manifest_path));
    auto parsed = ParseUntrustedJson(text, 4);
    if (!parsed.ok()) return parsed.status().WithContext(manifest_path);
    const nlohmann::json m = std::move(parsed).value();
    if (!m.is_object()) return Status::Error(manifest_path + ": expected a JSON object, found " + DescribeJsonValue(m));
    data.has_manifest = true;
    if (const auto f = m.find("format"); f != m.end()) {
      if (!f->is_string() || f->get<std::string>() != frames::kFormat) {
        return Status::Error(manifest_path + ": field 'format': expected \"" + std::string(frames::kFormat) + "\", found " + DescribeJsonValue(*f));
      }
    }
    if (const auto s = m.find("simulated"); s != m.end()) {
      if (!s->is_boolean()) return Status::Error(manifest_path + ": field 'simulated': expected true or false, found " + DescribeJsonValue(*s));
      data.simulated = s->get<bool>();
    }
    if (const auto s = m.find("split"); s != m.end() && s->is_string()) data.split_kind = s->get<std::string>();
    if (const auto p = m.find("properties"); p != m.end()) {
      if (!p->is_array()) return Status::Error(manifest_path + ": field 'properties': expected an array of names, found " + DescribeJsonValue(*p));
      for (const auto& name : *p) {
        if (!name.is_string()) return Status::Error(manifest_path + ": field 'properties': expected names, found " + DescribeJsonValue(name));
        data.property_names.push_back(name.get<std::string>());
      }
      if (static_cast<int64_t>(data.property_names.size()) != labels) {
        return Status::Error(manifest_path + ": field 'properties': expected " + std::to_string(labels) +
                             " names, one per label of the frame files, found " +
                             std::to_string(data.property_names.size()));
      }
    }
  }
  if (data.property_names.empty()) {
    for (int64_t k = 0; k < labels; ++k) data.property_names.push_back("label_" + std::to_string(k));
  }
  return data;
}

}  // namespace taxel::data
