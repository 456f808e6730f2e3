// The held-out validation part: stratified per class from a fixed seed, written as a file that
// reads back to the same part, every malformed file refused with its line; for frames folders,
// whole trials per label vector; and the rule that chooses the epoch on it.
#include <gtest/gtest.h>

#include <map>

#include "training_runs/spiking_run.h"
#include "data/validation_split.h"
#include "support/tensor_io.h"
#include "tests/temp_dir.h"

namespace taxel {
namespace {

// `per_class` samples of each of `classes` labels, interleaved as EvTouch's files are; the
// sample's value is its index, so that SplitOff's data movement can be checked.
data::SampleSet MakeSet(int classes, int per_class) {
  data::SampleSet set;
  set.sample_shape = {1, 1, 2};
  for (int i = 0; i < classes * per_class; ++i) {
    set.files.push_back("/data/train/sample_" + std::to_string(i) + "_label_" + std::to_string(i % classes) + ".npy");
    set.labels.push_back(i % classes);
    set.data.push_back(static_cast<float>(i));
    set.data.push_back(static_cast<float>(-i));
  }
  return set;
}

TEST(ValidationSplit, HoldsOutTheSameShareOfEveryClassFromTheSeed) {
  const data::SampleSet set = MakeSet(3, 8);
  auto choice = data::ChooseValidation(set, "0.25", 0);
  ASSERT_TRUE(choice.ok()) << choice.status().message();
  std::map<int32_t, int> per_class;
  for (size_t i : choice->held_out) ++per_class[set.labels[i]];
  EXPECT_EQ(per_class, (std::map<int32_t, int>{{0, 2}, {1, 2}, {2, 2}})) << "round(0.25 x 8) = 2 of each class";
  EXPECT_TRUE(std::is_sorted(choice->held_out.begin(), choice->held_out.end()));
  EXPECT_EQ(choice->held_out, data::ChooseValidation(set, "0.25", 0)->held_out) << "the same seed, the same part";
  EXPECT_NE(choice->held_out, data::ChooseValidation(set, "0.25", 1)->held_out);
  EXPECT_NE(choice->how.find("stratified fraction 0.25"), std::string::npos);
  // At least one per class, at most all but one.
  for (const auto& [fraction, expected] : std::vector<std::pair<std::string, int>>{{"0.01", 1}, {"0.99", 7}}) {
    auto c = data::ChooseValidation(set, fraction, 0);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c->held_out.size(), size_t(3 * expected)) << fraction;
  }
}

TEST(ValidationSplit, SplitOffMovesTheSamplesAndTheFileReadsBackToTheSamePart) {
  data::SampleSet train = MakeSet(2, 5);
  const std::vector<size_t> held_out = {1, 4, 6};
  const data::SampleSet validation = data::SplitOff(train, held_out);
  ASSERT_EQ(validation.size(), 3u);
  ASSERT_EQ(train.size(), 7u);
  EXPECT_EQ(validation.data, (std::vector<float>{1, -1, 4, -4, 6, -6}));
  EXPECT_EQ(validation.labels, (std::vector<int32_t>{1, 0, 0}));
  EXPECT_EQ(train.data[2], 2.f) << "sample 2 follows sample 0 in the kept part";
  EXPECT_EQ(train.files.size(), 7u);

  testing::TempDir dir;
  const std::string text = data::ValidationFileText(validation, "by hand");
  EXPECT_EQ(text.rfind("# ", 0), 0u);
  ASSERT_TRUE(WriteFileAtomically(dir.file("validation.txt"), text).ok());
  const data::SampleSet original = MakeSet(2, 5);
  auto read = data::ChooseValidation(original, dir.file("validation.txt"), 0);
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(read->held_out, held_out);
  EXPECT_NE(read->how.find("named in"), std::string::npos);
}

TEST(ValidationSplit, MalformedSpecsAreRefusedWithWhereAndWhat) {
  const data::SampleSet set = MakeSet(2, 3);
  testing::TempDir dir;
  struct Case {
    std::string spec, file_text, message;
  };
  std::string every;
  for (const std::string& f : set.files) every += f.substr(f.rfind('/') + 1) + "\n";
  const std::vector<Case> cases = {
      {"1.5", "", "expected a fraction in (0, 1) or a file of sample names, found 1.5"},
      {"0", "", "expected a fraction in (0, 1)"},
      {"missing.txt", "", "missing.txt"},
      {"unknown", "# header\nsample_0_label_0.npy\nsample_9_label_1.npy\n",
       "unknown:3: expected the name of a training sample file, found 'sample_9_label_1.npy'"},
      {"twice", "sample_0_label_0.npy\n  sample_0_label_0.npy  # again\n", "twice:2: 'sample_0_label_0.npy' is named twice"},
      {"empty", "# nothing\n\n", "expected at least one sample name, found none"},
      {"all", every, "names every training sample"},
  };
  for (const Case& c : cases) {
    std::string spec = c.spec;
    if (!c.file_text.empty()) {
      spec = dir.file(c.spec);
      ASSERT_TRUE(WriteFileAtomically(spec, c.file_text).ok());
    } else if (c.spec == "missing.txt") {
      spec = dir.file(c.spec);
    }
    auto got = data::ChooseValidation(set, spec, 0);
    ASSERT_FALSE(got.ok()) << c.spec;
    EXPECT_NE(got.status().message().find(c.message), std::string::npos) << got.status().message();
  }
  // One sample per class: a fraction holds out nothing, and says so rather than train without one.
  auto single = data::ChooseValidation(MakeSet(3, 1), "0.5", 0);
  ASSERT_FALSE(single.ok());
  EXPECT_NE(single.status().message().find("--validation 0.5: expected a class with at least 2 training samples"),
            std::string::npos)
      << single.status().message();
}

// `trials` files of 3 frames each; trial t's labels are {t % 3 == 0, t % 3 == 1} on every frame
// (three classes) and its "x" values are 10 t + the frame's row, so that moves can be traced.
data::FrameSplit MakeFrames(uint32_t trials) {
  data::FrameSplit split;
  split.dir = "/data/train";
  data::FrameField& labels = split.fields["labels"];
  labels.frame_shape = {2}, labels.frame_size = 2;
  data::FrameField& x = split.fields["x"];
  x.frame_shape = {1}, x.frame_size = 1;
  for (uint32_t t = 0; t < trials; ++t) {
    split.files.push_back("trial_" + std::to_string(t) + ".safetensors");
    split.file_metadata.push_back({{"trial", std::to_string(t)}});
    for (uint32_t row = 0; row < 3; ++row) {
      labels.values.push_back(t % 3 == 0 ? 1.f : 0.f);
      labels.values.push_back(t % 3 == 1 ? 1.f : 0.f);
      x.values.push_back(static_cast<float>(10 * t + row));
      split.frame_file.push_back(t);
      split.frame_in_file.push_back(row);
      ++split.num_frames;
    }
  }
  return split;
}

TEST(ValidationSplit, FramesAreHeldOutAsWholeTrialsPerLabelVector) {
  const data::FrameSplit original = MakeFrames(12);  // 4 trials of each of 3 label vectors
  auto choice = data::ChooseValidationTrials(original, "0.25", 3);
  ASSERT_TRUE(choice.ok()) << choice.status().message();
  std::map<uint32_t, int> per_class;
  for (size_t f : choice->held_out) ++per_class[f % 3];
  EXPECT_EQ(per_class, (std::map<uint32_t, int>{{0, 1}, {1, 1}, {2, 1}})) << "round(0.25 x 4) = 1 trial per class";
  EXPECT_EQ(choice->held_out, data::ChooseValidationTrials(original, "0.25", 3)->held_out);

  data::FrameSplit train = original;
  const data::FrameSplit validation = data::SplitOffTrials(train, choice->held_out);
  ASSERT_EQ(validation.files.size(), 3u);
  EXPECT_EQ(validation.num_frames, 9);
  EXPECT_EQ(train.num_frames, 27);
  EXPECT_EQ(train.files.size(), 9u);
  for (size_t i = 0; i < validation.files.size(); ++i) {
    const size_t t = choice->held_out[i];
    EXPECT_EQ(validation.files[i], original.files[t]);
    EXPECT_EQ(validation.file_metadata[i].at("trial"), std::to_string(t));
    for (uint32_t row = 0; row < 3; ++row) {
      EXPECT_EQ(validation.fields.at("x").values[3 * i + row], static_cast<float>(10 * t + row)) << "whole trial";
      EXPECT_EQ(validation.frame_file[3 * i + row], i);
      EXPECT_EQ(validation.frame_in_file[3 * i + row], row);
    }
    EXPECT_EQ(validation.fields.at("labels").values[6 * i], t % 3 == 0 ? 1.f : 0.f);
  }
  for (size_t frame = 0; frame < static_cast<size_t>(train.num_frames); ++frame) {
    const std::string& file = train.files[train.frame_file[frame]];
    const float x = train.fields.at("x").values[frame];
    EXPECT_EQ(file, "trial_" + std::to_string(static_cast<int>(x) / 10) + ".safetensors") << "kept frames stay with their trial";
  }

  // The written file names the trials and reads back to the same part.
  testing::TempDir dir;
  ASSERT_TRUE(WriteFileAtomically(dir.file("validation.txt"), data::ValidationFileText(validation, "by hand")).ok());
  auto read = data::ChooseValidationTrials(original, dir.file("validation.txt"), 0);
  ASSERT_TRUE(read.ok()) << read.status().message();
  EXPECT_EQ(read->held_out, choice->held_out);
  ASSERT_TRUE(WriteFileAtomically(dir.file("bad.txt"), "trial_0.safetensors\nsponge_t99.safetensors\n").ok());
  auto bad = data::ChooseValidationTrials(original, dir.file("bad.txt"), 0);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(
                "bad.txt:2: expected the name of a training trial file, found 'sponge_t99.safetensors'"),
            std::string::npos)
      << bad.status().message();
  // Trials of three different label vectors, one each: nothing to hold out, and said so.
  auto single = data::ChooseValidationTrials(MakeFrames(3), "0.5", 0);
  ASSERT_FALSE(single.ok());
  EXPECT_NE(single.status().message().find("expected a class with at least 2 training trials to hold one out of, "
                                           "found none"),
            std::string::npos)
      << single.status().message();
  auto fraction = data::ChooseValidationTrials(original, "1.5", 0);
  ASSERT_FALSE(fraction.ok());
  EXPECT_NE(fraction.status().message().find("or a file of trial names, found 1.5"), std::string::npos);
}

train::EpochMetrics Epoch(uint32_t epoch, double test, double validation, double validation_loss) {
  train::EpochMetrics m;
  m.epoch = epoch, m.test_accuracy = test, m.has_validation = true;
  m.validation_accuracy = validation, m.validation_loss = validation_loss;
  return m;
}

TEST(ValidationSplit, TheEpochIsChosenOnValidationAccuracyThenLossThenEarliest) {
  const std::vector<train::EpochMetrics> history = {
      Epoch(1, 0.50, 0.60, 0.30), Epoch(2, 0.90, 0.70, 0.20), Epoch(3, 0.70, 0.80, 0.10),
      Epoch(4, 0.75, 0.80, 0.05), Epoch(5, 0.80, 0.80, 0.05), Epoch(6, 0.95, 0.75, 0.01)};
  const runs::RunSummary s = runs::SummarizeHistory(history);
  EXPECT_TRUE(s.has_validation());
  EXPECT_EQ(s.selected_epoch, 4u) << "epochs 3-5 tie on accuracy; 4 and 5 on loss; 4 is earlier";
  EXPECT_DOUBLE_EQ(s.selected_test_accuracy, 0.75);
  EXPECT_DOUBLE_EQ(s.selected_validation_accuracy, 0.80);
  EXPECT_EQ(s.best_epoch, 6u) << "the test-chosen epoch is reported beside it";
  EXPECT_DOUBLE_EQ(s.best_accuracy, 0.95);

  std::vector<train::EpochMetrics> without = history;
  for (auto& m : without) m.has_validation = false;
  EXPECT_FALSE(runs::SummarizeHistory(without).has_validation());
  EXPECT_EQ(runs::SummarizeHistory(without).selected_epoch, 0u);
}

}  // namespace
}  // namespace taxel
