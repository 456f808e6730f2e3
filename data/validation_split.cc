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

// A number in (0, 1) when the whole text is one; otherwise not a fraction (a file name).
bool ParseFraction(const std::string& text, double& fraction) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  fraction = std::strtod(text.c_str(), &end);
  return errno == 0 && end == text.c_str() + text.size() && !std::filesystem::exists(text);
}

Expected<std::vector<size_t>> Stratified(const SampleSet& train, double fraction, const std::string& text,
                                         uint64_t seed) {
  if (!(fraction > 0.0 && fraction < 1.0)) {
    return Status::Error("--validation: expected a fraction in (0, 1) or a file of sample names, found " + text);
  }
  std::map<int32_t, std::vector<size_t>> by_class;
  for (size_t i = 0; i < train.size(); ++i) by_class[train.labels[i]].push_back(i);
  std::vector<size_t> held_out;
  for (auto& [label, members] : by_class) {
    if (members.size() < 2) continue;  // a class of one sample keeps it for training
    const size_t count = std::clamp<size_t>(static_cast<size_t>(std::llround(fraction * members.size())), 1,
                                            members.size() - 1);
    // Fisher-Yates with the engine's raw output (the same on every standard library), one stream
    // per class, so that a class's choice does not depend on the others.
    std::mt19937_64 engine(seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(label));
    for (size_t i = members.size(); i > 1; --i) std::swap(members[i - 1], members[engine() % i]);
    held_out.insert(held_out.end(), members.begin(), members.begin() + static_cast<std::ptrdiff_t>(count));
  }
  std::sort(held_out.begin(), held_out.end());
  return held_out;
}

Expected<std::vector<size_t>> FromFile(const SampleSet& train, const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status().WithContext("--validation");
  std::map<std::string, size_t> index_of;
  for (size_t i = 0; i < train.size(); ++i) index_of[BaseName(train.files[i])] = i;
  std::vector<size_t> held_out;
  std::vector<bool> taken(train.size(), false);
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
      return Status::Error(where + ": expected the name of a training sample file, found '" + name +
                           "', which the training split does not have");
    }
    if (taken[found->second]) return Status::Error(where + ": '" + name + "' is named twice");
    taken[found->second] = true;
    held_out.push_back(found->second);
  }
  if (held_out.empty()) return Status::Error(path + ": expected at least one sample name, found none");
  if (held_out.size() == train.size()) {
    return Status::Error(path + ": names every training sample; at least one must be left to train on");
  }
  std::sort(held_out.begin(), held_out.end());
  return held_out;
}

}  // namespace

Expected<ValidationChoice> ChooseValidation(const SampleSet& train, const std::string& spec, uint64_t seed) {
  double fraction = 0;
  const bool is_fraction = ParseFraction(spec, fraction);
  auto held_out = is_fraction ? Stratified(train, fraction, spec, seed) : FromFile(train, spec);
  if (!held_out.ok()) return held_out.status();
  return ValidationChoice{std::move(held_out).value(),
                          is_fraction ? "a stratified fraction " + spec + " of each class, validation seed " +
                                            std::to_string(seed)
                                      : "the samples named in " + spec};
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
  std::string text = "# Validation samples held out of the training split (" + how_chosen + "), one per line.\n";
  for (const std::string& file : validation.files) text += BaseName(file) + "\n";
  return text;
}

}  // namespace taxel::data
