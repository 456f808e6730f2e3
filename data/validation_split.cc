#include "data/validation_split.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>
#include <sstream>

#include "support/tensor_io.h"

namespace taxel::data {
namespace {

std::string BaseName(const std::string& path) { return std::filesystem::path(path).filename().string(); }

// What a run's validation.txt holds, which --validation reads back: how the part was chosen, then
// one file name per line.
std::string NamesFileText(const char* items, const std::vector<std::string>& files, const std::string& how_chosen) {
  std::string text = std::string("# Validation ") + items + " held out of the training split (" + how_chosen +
                     "), one per line.\n";
  for (const std::string& file : files) text += BaseName(file) + "\n";
  return text;
}

// A number in (0, 1) when the whole text is one; otherwise not a fraction (a file name).
bool ParseFraction(const std::string& text, double& fraction) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  fraction = std::strtod(text.c_str(), &end);
  return errno == 0 && end == text.c_str() + text.size() && !std::filesystem::exists(text);
}

// Per class, round(fraction x its members) of them (at least 1, all but one at most; a class of
// one keeps it), from one seeded stream per class so that a class's choice does not depend on the
// others. `class_of[i]` is item i's class.
Expected<std::vector<size_t>> Stratified(const std::vector<int64_t>& class_of, double fraction, const std::string& text,
                                         uint64_t seed, const char* items) {
  if (!(fraction > 0.0 && fraction < 1.0)) {
    return Status::Error(std::string("--validation: expected a fraction in (0, 1) or a file of ") + items +
                         " names, found " + text);
  }
  std::map<int64_t, std::vector<size_t>> by_class;
  for (size_t i = 0; i < class_of.size(); ++i) by_class[class_of[i]].push_back(i);
  std::vector<size_t> held_out;
  for (auto& [label, members] : by_class) {
    if (members.size() < 2) continue;
    const size_t count = std::clamp<size_t>(static_cast<size_t>(std::llround(fraction * members.size())), 1,
                                            members.size() - 1);
    // Fisher-Yates with the engine's raw output (the same on every standard library).
    std::mt19937_64 engine(seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(label));
    for (size_t i = members.size(); i > 1; --i) std::swap(members[i - 1], members[engine() % i]);
    held_out.insert(held_out.end(), members.begin(), members.begin() + static_cast<std::ptrdiff_t>(count));
  }
  if (held_out.empty()) {
    return Status::Error(std::string("--validation ") + text + ": expected a class with at least 2 training " + items +
                         "s to hold one out of, found none (every class has one)");
  }
  std::sort(held_out.begin(), held_out.end());
  return held_out;
}

// The items named in the file at `path`, one base name per line ('#' starts a comment).
Expected<std::vector<size_t>> FromFile(const std::vector<std::string>& names, const std::string& path,
                                       const char* item) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status().WithContext("--validation");
  std::map<std::string, size_t> index_of;
  for (size_t i = 0; i < names.size(); ++i) index_of[BaseName(names[i])] = i;
  std::vector<size_t> held_out;
  std::vector<bool> taken(names.size(), false);
  std::istringstream lines(*text);
  std::string line;
  for (size_t number = 1; std::getline(lines, line); ++number) {
    if (const size_t hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const size_t begin = line.find_first_not_of(" \t\r"), end = line.find_last_not_of(" \t\r");
    if (begin == std::string::npos) continue;
    const std::string name = line.substr(begin, end - begin + 1);
    const std::string where = path + ":" + std::to_string(number);
    auto found = index_of.find(name);
    if (found == index_of.end()) {
      return Status::Error(where + ": expected the name of a training " + item + " file, found '" + name +
                           "', which the training split does not have");
    }
    if (taken[found->second]) return Status::Error(where + ": '" + name + "' is named twice");
    taken[found->second] = true;
    held_out.push_back(found->second);
  }
  if (held_out.empty()) return Status::Error(path + ": expected at least one " + item + " name, found none");
  if (held_out.size() == names.size()) {
    return Status::Error(path + ": names every training " + item + "; at least one must be left to train on");
  }
  std::sort(held_out.begin(), held_out.end());
  return held_out;
}

Expected<ValidationChoice> Choose(const std::vector<int64_t>& class_of, const std::vector<std::string>& names,
                                  const std::string& spec, uint64_t seed, const char* item) {
  double fraction = 0;
  const bool is_fraction = ParseFraction(spec, fraction);
  auto held_out = is_fraction ? Stratified(class_of, fraction, spec, seed, item) : FromFile(names, spec, item);
  if (!held_out.ok()) return held_out.status();
  return ValidationChoice{std::move(held_out).value(),
                          is_fraction ? "a stratified fraction " + spec + " of each class, validation seed " +
                                            std::to_string(seed)
                                      : "the " + std::string(item) + "s named in " + spec};
}

}  // namespace

Expected<ValidationChoice> ChooseValidation(const SampleSet& train, const std::string& spec, uint64_t seed) {
  const std::vector<int64_t> class_of(train.labels.begin(), train.labels.end());
  return Choose(class_of, train.files, spec, seed, "sample");
}

SampleSet SplitOff(SampleSet& train, const std::vector<size_t>& held_out) {
  SampleSet kept, validation;
  kept.sample_shape = validation.sample_shape = train.sample_shape;
  size_t per_sample = 1;
  for (int64_t d : train.sample_shape) per_sample *= static_cast<size_t>(d);
  size_t next = 0;
  for (size_t i = 0; i < train.size(); ++i) {
    const bool held = next < held_out.size() && held_out[next] == i;
    if (held) ++next;
    SampleSet& into = held ? validation : kept;
    into.files.push_back(train.files[i]);
    into.labels.push_back(train.labels[i]);
    const float* sample = train.data.data() + i * per_sample;
    into.data.insert(into.data.end(), sample, sample + per_sample);
  }
  train = std::move(kept);
  return validation;
}

std::string ValidationFileText(const SampleSet& validation, const std::string& how_chosen) {
  return NamesFileText("samples", validation.files, how_chosen);
}

Expected<ValidationChoice> ChooseValidationTrials(const FrameSplit& train, const std::string& spec, uint64_t seed) {
  const FrameField& labels = train.labels();
  const size_t width = static_cast<size_t>(labels.frame_size);
  std::vector<std::vector<float>> first_labels(train.files.size());
  std::vector<bool> seen(train.files.size(), false);
  for (size_t frame = 0; frame < train.frame_file.size(); ++frame) {
    const uint32_t file = train.frame_file[frame];
    if (seen[file]) continue;
    seen[file] = true;
    const float* row = labels.values.data() + frame * width;
    first_labels[file].assign(row, row + width);
  }
  // A class's number is its label vector's rank among the split's distinct ones.
  std::vector<std::vector<float>> distinct = first_labels;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  std::vector<int64_t> class_of(train.files.size());
  for (size_t f = 0; f < train.files.size(); ++f) {
    class_of[f] = std::lower_bound(distinct.begin(), distinct.end(), first_labels[f]) - distinct.begin();
  }
  return Choose(class_of, train.files, spec, seed, "trial");
}

FrameSplit SplitOffTrials(FrameSplit& train, const std::vector<size_t>& held_out) {
  std::vector<bool> held(train.files.size(), false);
  for (size_t f : held_out) held[f] = true;
  FrameSplit kept, validation;
  kept.dir = validation.dir = train.dir;
  std::vector<uint32_t> new_index(train.files.size());
  for (size_t f = 0; f < train.files.size(); ++f) {
    FrameSplit& into = held[f] ? validation : kept;
    new_index[f] = static_cast<uint32_t>(into.files.size());
    into.files.push_back(train.files[f]);
    into.file_metadata.push_back(train.file_metadata[f]);
  }
  for (const auto& [name, field] : train.fields) {
    for (FrameSplit* split : {&kept, &validation}) {
      FrameField& copy = split->fields[name];
      copy.frame_shape = field.frame_shape;
      copy.frame_size = field.frame_size;
    }
  }
  for (size_t frame = 0; frame < train.frame_file.size(); ++frame) {
    const uint32_t file = train.frame_file[frame];
    FrameSplit& into = held[file] ? validation : kept;
    into.frame_file.push_back(new_index[file]);
    into.frame_in_file.push_back(train.frame_in_file[frame]);
    ++into.num_frames;
    for (const auto& [name, field] : train.fields) {
      const size_t size = static_cast<size_t>(field.frame_size);
      const float* row = field.values.data() + frame * size;
      std::vector<float>& values = into.fields[name].values;
      values.insert(values.end(), row, row + size);
    }
  }
  train = std::move(kept);
  return validation;
}

std::string ValidationFileText(const FrameSplit& validation, const std::string& how_chosen) {
  return NamesFileText("trials", validation.files, how_chosen);
}

}  // namespace taxel::data
