// A frames folder (dataset.json, train/ and test/ trial files), as `taxel train` and `taxel run`
// read it: never a crash or an allocation sized by the files; what is accepted is consistent,
// binds to the static seed model or is refused, and splits into whole held-out trials.
#include <cstdint>
#include <filesystem>
#include <string>

#include "data/frame_binding.h"
#include "data/frame_dataset.h"
#include "data/validation_split.h"
#include "fuzz/fuzz_folder.h"
#include "fuzz/fuzz_target.h"
#include "ir/model_import.h"
#include "ir/validate.h"

namespace {

void CheckSplit(const taxel::data::FrameSplit& split) {
  const size_t frames = static_cast<size_t>(split.num_frames);
  TAXEL_FUZZ_CHECK(split.frame_file.size() == frames && split.frame_in_file.size() == frames, "one file per frame");
  TAXEL_FUZZ_CHECK(split.file_metadata.size() == split.files.size(), "metadata per file");
  TAXEL_FUZZ_CHECK(split.fields.count("labels") == 1, "labels present");
  for (const auto& [name, field] : split.fields) {
    TAXEL_FUZZ_CHECK(field.values.size() == frames * static_cast<size_t>(field.frame_size), "field sizes agree");
  }
  for (uint32_t file : split.frame_file) TAXEL_FUZZ_CHECK(file < split.files.size(), "frame's file exists");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const auto model = [] {
    auto imported = taxel::ir::ImportModelFile(TAXEL_FUZZ_SEED_STATIC_MODEL);
    TAXEL_FUZZ_CHECK(imported.ok(), "the static seed model imports");
    return std::move(imported).value();
  }();
  static const uint32_t outputs = [] {
    auto analysis = taxel::ir::ValidateModel(model);
    TAXEL_FUZZ_CHECK(analysis.ok(), "the static seed model validates");
    return static_cast<uint32_t>(analysis->shapes[analysis->output].elements());
  }();
  std::filesystem::path dir;
  if (!taxel_fuzz::WriteFolder(data, size, dir)) return 0;
  taxel::data::FrameLoadOptions options;
  options.max_total_floats = int64_t{1} << 22;
  auto dataset = taxel::data::LoadFrameDataset(dir.string(), options);
  if (!dataset.ok()) return 0;
  CheckSplit(dataset->train);
  CheckSplit(dataset->test);
  TAXEL_FUZZ_CHECK(dataset->property_names.size() == static_cast<size_t>(dataset->train.num_labels()),
                   "one property name per label");
  (void)taxel::data::BindFrames(dataset->train, taxel::data::BindingsOf(model.inputs), outputs);
  auto choice = taxel::data::ChooseValidationTrials(dataset->train, "0.5", 1);
  if (!choice.ok()) return 0;
  taxel::data::FrameSplit train = dataset->train;
  const taxel::data::FrameSplit validation = taxel::data::SplitOffTrials(train, choice->held_out);
  CheckSplit(train);
  CheckSplit(validation);
  TAXEL_FUZZ_CHECK(train.num_frames + validation.num_frames == dataset->train.num_frames, "no frame lost");
  TAXEL_FUZZ_CHECK(train.files.size() + validation.files.size() == dataset->train.files.size(), "no trial lost");
  return 0;
}
