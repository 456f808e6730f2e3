#include "data/training_data.h"

#include <filesystem>

#include "data/validation_split.h"
#include "support/tensor_io.h"

namespace taxel::data {

namespace fs = std::filesystem;

Expected<TrainingData> LoadTrainingData(const std::string& dir) {
  TrainingData data;
  data.dir = dir;
  for (const char* split : {"train", "test"}) {
    const std::string path = (fs::path(dir) / split).string();
    std::error_code ec;
    if (!fs::is_directory(path, ec)) {
      return Status::Error(dir + ": expected a folder with train/ and test/ sample folders (as the EvTouch zips "
                           "unpack), found no " + split + "/");
    }
    auto set = LoadSamples(path);
    if (!set.ok()) return set.status();
    (std::string(split) == "train" ? data.train : data.test) = std::move(set).value();
  }
  if (data.train.sample_shape != data.test.sample_shape) {
    return Status::Error(dir + ": train samples have shape " + ShapeToString(data.train.sample_shape) +
                         ", test samples " + ShapeToString(data.test.sample_shape));
  }
  return data;
}

Status HoldOutValidation(TrainingData& data, const std::string& spec, uint64_t seed) {
  auto choice = ChooseValidation(data.train, spec, seed);
  if (!choice.ok()) return choice.status();
  data.validation = SplitOff(data.train, choice->held_out);
  data.validation_source = choice->how;
  return Status::Ok();
}

}  // namespace taxel::data
