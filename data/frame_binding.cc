#include "data/frame_binding.h"

#include <algorithm>

#include "support/tensor_io.h"

namespace taxel::data {
namespace {

std::string FieldNames(const FrameSplit& split) {
  std::string names;
  for (const auto& [name, field] : split.fields) {
    names += (names.empty() ? "" : ", ") + name + " " + ShapeToString(field.frame_shape);
  }
  return names;
}

}  // namespace

std::vector<InputBinding> BindingsOf(const std::vector<ir::Input>& inputs) {
  std::vector<InputBinding> out;
  for (const ir::Input& in : inputs) out.push_back({in.name, in.taxels, in.channels, in.features, in.fields});
  return out;
}

std::vector<InputBinding> BindingsOf(const std::vector<plan::InputSpec>& inputs) {
  std::vector<InputBinding> out;
  for (const plan::InputSpec& in : inputs) out.push_back({in.name, in.taxels, in.channels, in.features, in.fields});
  return out;
}

Expected<BoundFrames> BindFrames(const FrameSplit& split, const std::vector<InputBinding>& inputs,
                                 uint32_t outputs) {
  BoundFrames bound;
  bound.count = static_cast<size_t>(split.num_frames);
  const size_t frames = bound.count;
  for (const InputBinding& in : inputs) {
    const std::string where = split.dir + ": model input '" + in.name + "'";
    const std::vector<std::string> names = in.fields.empty() ? std::vector<std::string>{in.name} : in.fields;
    const bool per_taxel = in.taxels != 0;
    const uint32_t rows = per_taxel ? in.taxels : 1;
    const uint32_t width = per_taxel ? in.channels : in.features;
    // The channels each field gives, checked before anything is gathered.
    std::vector<const FrameField*> sources;
    std::vector<uint32_t> given;
    uint32_t total = 0;
    for (const std::string& name : names) {
      auto it = split.fields.find(name);
      if (it == split.fields.end()) {
        return Status::Error(where + ": expected a data field '" + name + "', found only: " + FieldNames(split));
      }
      const std::vector<int64_t>& shape = it->second.frame_shape;
      const bool fits = per_taxel ? shape.size() == 2 && shape[0] == in.taxels : shape.size() == 1;
      if (!fits || shape.back() <= 0 || shape.back() > width) {
        return Status::Error(where + ": field '" + name + "' has frames of shape " + ShapeToString(shape) +
                             ", expected " + (per_taxel ? "[" + std::to_string(in.taxels) + ", channels]" : "[features]") +
                             " with at most " + std::to_string(width) + (per_taxel ? " channels" : " features"));
      }
      sources.push_back(&it->second);
      given.push_back(static_cast<uint32_t>(shape.back()));
      total += given.back();
    }
    if (total != width) {
      return Status::Error(where + ": fields give " + std::to_string(total) + (per_taxel ? " channels" : " features") +
                           " per " + (per_taxel ? "taxel" : "frame") + ", the input has " + std::to_string(width));
    }
    std::vector<float> values(frames * rows * width);
    for (size_t f = 0; f < frames; ++f) {
      for (uint32_t r = 0; r < rows; ++r) {
        float* to = values.data() + (f * rows + r) * width;
        for (size_t k = 0; k < sources.size(); ++k) {
          const float* from = sources[k]->values.data() + (f * rows + r) * given[k];
          to = std::copy_n(from, given[k], to);
        }
      }
    }
    bound.inputs.push_back(std::move(values));
  }
  const FrameField& labels = split.labels();
  if (labels.frame_size != outputs) {
    return Status::Error(split.dir + ": labels have " + std::to_string(labels.frame_size) +
                         " values per frame, the model has " + std::to_string(outputs) + " outputs");
  }
  bound.targets = labels.values;
  return bound;
}

}  // namespace taxel::data
