// The simulated data set's writer and the frames-folder reader (cli/frame_dataset.h): a round
// trip, determinism of the files, the folder handling, and one rejection per validation rule.
#include <gtest/gtest.h>

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

#include "data/frame_dataset.h"
#include "sim/dataset_writer.h"
#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/sim/sim_fixture.h"
#include "tests/temp_dir.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

sim::DatasetOptions Small(uint64_t seed, sim::SplitMode split = sim::SplitMode::kTrial) {
  sim::DatasetOptions o;
  o.sim.seed = seed;
  o.sim.frames = 10;
  o.trials_per_object = 3;
  o.split = split;
  o.objects = {"wallet", "mango"};
  return o;
}

std::string Bytes(const fs::path& p) { return *ReadFileToString(p.string()); }

// Every file under `dir`, relative path -> bytes.
std::map<std::string, std::string> Tree(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = Bytes(e.path());
  }
  return out;
}

void ExpectError(const Status& status, std::initializer_list<std::string> parts) {
  ASSERT_FALSE(status.ok());
  for (const std::string& part : parts) {
    EXPECT_NE(status.message().find(part), std::string::npos) << "'" << part << "' not in: " << status.message();
  }
}
template <class T>
void ExpectError(const Expected<T>& e, std::initializer_list<std::string> parts) {
  ExpectError(e.status(), parts);
}

TEST(DatasetWriterTest, RoundTripThroughTheReader) {
  TAXEL_REQUIRE_HAND(hand);
  TempDir tmp;
  const fs::path out = tmp.path() / "data";
  auto summary = sim::WriteSimulatedDataset(out.string(), Small(7), hand->hand, hand->skin);
  ASSERT_TRUE(summary.ok()) << summary.status().message();
  EXPECT_EQ(summary->train_frames, 2 * 2 * 10);  // 2 objects x (3 - 1) trials x 10 frames
  EXPECT_EQ(summary->test_frames, 2 * 1 * 10);
  EXPECT_EQ(tmp.entries(), std::vector<std::string>{"data"});  // no temporary folder left

  auto data = data::LoadFrameDataset(out.string());
  ASSERT_TRUE(data.ok()) << data.status().message();
  EXPECT_TRUE(data->has_manifest);
  ASSERT_TRUE(data->simulated.has_value());
  EXPECT_TRUE(*data->simulated);
  EXPECT_EQ(data->split_kind, "trial");
  EXPECT_EQ(data->property_names,
            (std::vector<std::string>{"cuboidal", "curved", "flat", "non_flat", "irregular"}));
  const data::FrameSplit& train = data->train;
  EXPECT_EQ(train.num_frames, 40);
  EXPECT_EQ(data->test.num_frames, 20);
  EXPECT_EQ(train.fields.at("tactile").frame_shape, (std::vector<int64_t>{384, 3}));
  EXPECT_EQ(train.fields.at("positions").frame_shape, (std::vector<int64_t>{384, 3}));
  EXPECT_EQ(train.fields.at("joints").frame_shape, (std::vector<int64_t>{16}));
  EXPECT_EQ(train.fields.at("labels").frame_shape, (std::vector<int64_t>{5}));
  EXPECT_EQ(train.fields.at("tactile").values.size(), 40u * 384 * 3);
  ASSERT_EQ(train.files.size(), 4u);
  EXPECT_EQ(train.files[0].substr(0, 7), "mango_t");  // sorted names
  ASSERT_EQ(train.frame_file.size(), 40u);
  for (int64_t f = 0; f < train.num_frames; ++f) {
    const auto& meta = train.file_metadata[train.frame_file[f]];
    EXPECT_EQ(meta.at("simulated"), "true");
    EXPECT_EQ(meta.at("seed"), "7");
    const auto& labels = sim::StandardObjects()[sim::FindObject(meta.at("object"))].labels;
    for (int p = 0; p < 5; ++p) EXPECT_EQ(train.labels().values[f * 5 + p], labels[p]);
  }
  EXPECT_EQ(train.frame_in_file[10], 0u);
  EXPECT_EQ(train.frame_file[10], 1u);
  // The files' frames are the simulator's: file trial and seed reproduce them.
  const auto& meta = train.file_metadata[0];
  sim::SimOptions o = Small(7).sim;
  auto simulator = sim::GraspSimulator::Create(hand->hand, hand->skin, o);
  auto trial = simulator->Run(sim::StandardObjects()[sim::FindObject(meta.at("object"))], std::stoi(meta.at("trial")));
  ASSERT_TRUE(trial.ok());
  for (size_t i = 0; i < trial->tactile.size(); ++i) {
    ASSERT_EQ(train.fields.at("tactile").values[i], static_cast<float>(trial->tactile[i] / sim::kReadingUnitNewtons));
    ASSERT_EQ(train.fields.at("positions").values[i], static_cast<float>(trial->positions[i] / sim::kPositionUnitMetres));
  }

  const nlohmann::json manifest = nlohmann::json::parse(Bytes(out / "dataset.json"));
  EXPECT_EQ(manifest["format"], "taxel-frames/1");
  EXPECT_EQ(manifest["simulated"], true);
  EXPECT_EQ(manifest["train_frames"], 40);
  EXPECT_EQ(manifest["generator"]["seed"], 7);
  EXPECT_FALSE(manifest["leaves_out"].empty());
  EXPECT_EQ(manifest["objects"][0]["name"], "wallet");
  EXPECT_EQ(manifest["objects"][0]["labels"], nlohmann::json::array({1, 0, 1, 0, 0}));
}

TEST(DatasetWriterTest, SameSeedSameBytesOtherSeedOtherBytes) {
  TAXEL_REQUIRE_HAND(hand);
  TempDir tmp;
  for (const char* name : {"a", "b"}) {
    ASSERT_TRUE(sim::WriteSimulatedDataset((tmp.path() / name).string(), Small(3), hand->hand, hand->skin).ok());
  }
  ASSERT_TRUE(sim::WriteSimulatedDataset((tmp.path() / "c").string(), Small(4), hand->hand, hand->skin).ok());
  const auto a = Tree(tmp.path() / "a"), b = Tree(tmp.path() / "b"), c = Tree(tmp.path() / "c");
  EXPECT_EQ(a.size(), 7u);  // dataset.json and 6 trial files
  EXPECT_EQ(a, b);
  ASSERT_EQ(a.size(), c.size());
  for (const auto& [file, bytes] : a) {
    if (c.count(file)) {
      EXPECT_NE(bytes, c.at(file)) << file;
    }
  }
}

TEST(DatasetWriterTest, SplitByFrameSharesEveryTrial) {
  TAXEL_REQUIRE_HAND(hand);
  TempDir tmp;
  auto summary = sim::WriteSimulatedDataset(tmp.file("d"), Small(1, sim::SplitMode::kFrame), hand->hand, hand->skin);
  ASSERT_TRUE(summary.ok()) << summary.status().message();
  EXPECT_EQ(summary->train_frames, 2 * 3 * 8);
  EXPECT_EQ(summary->test_frames, 2 * 3 * 2);
  auto data = data::LoadFrameDataset(tmp.file("d"));
  ASSERT_TRUE(data.ok()) << data.status().message();
  EXPECT_EQ(data->train.files, data->test.files);  // each trial in both
  EXPECT_EQ(data->split_kind, "frame");
  const auto& train_frames = data->train.file_metadata[0].at("frames");
  const auto& test_frames = data->test.file_metadata[0].at("frames");
  EXPECT_EQ(std::count(test_frames.begin(), test_frames.end(), ',') , 1);
  EXPECT_EQ(std::count(train_frames.begin(), train_frames.end(), ','), 7);
}

TEST(DatasetWriterTest, TestTrialsFromTheSeed) {
  const auto t = sim::TestTrials(0, "wallet", 10, 0.2);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_LT(t[0], t[1]);
  EXPECT_EQ(t, sim::TestTrials(0, "wallet", 10, 0.2));
  bool differs = false;
  for (uint64_t seed = 1; seed < 6; ++seed) differs = differs || sim::TestTrials(seed, "wallet", 10, 0.2) != t;
  EXPECT_TRUE(differs);
}

TEST(DatasetWriterTest, FolderHandlingAndBounds) {
  TAXEL_REQUIRE_HAND(hand);
  TempDir tmp;
  const std::string out = tmp.file("data");
  fs::create_directories(out);
  ASSERT_TRUE(WriteFileAtomically(out + "/keep.txt", "x").ok());
  ExpectError(sim::WriteSimulatedDataset(out, Small(0), hand->hand, hand->skin), {out, "--force"});
  EXPECT_TRUE(fs::exists(out + "/keep.txt"));
  sim::DatasetOptions forced = Small(0);
  forced.force = true;
  ASSERT_TRUE(sim::WriteSimulatedDataset(out, forced, hand->hand, hand->skin).ok());
  EXPECT_FALSE(fs::exists(out + "/keep.txt"));
  EXPECT_TRUE(fs::exists(out + "/dataset.json"));
  EXPECT_EQ(tmp.entries(), std::vector<std::string>{"data"});

  // An error while simulating (here: invalid options) leaves nothing behind.
  sim::DatasetOptions bad = Small(0);
  bad.sim.grasp.spread = -1;
  ExpectError(sim::WriteSimulatedDataset(tmp.file("other"), bad, hand->hand, hand->skin), {"spread"});
  EXPECT_EQ(tmp.entries(), std::vector<std::string>{"data"});

  sim::DatasetOptions o = Small(0);
  o.trials_per_object = 1001;
  ExpectError(sim::ValidateDatasetOptions(o), {"trials-per-object", "1001"});
  o = Small(0);
  o.trials_per_object = 1;
  ExpectError(sim::ValidateDatasetOptions(o), {"at least 2"});
  o = Small(0);
  o.objects = {"teapot"};
  ExpectError(sim::ValidateDatasetOptions(o), {"teapot", "wallet"});
  o = Small(0);
  o.objects = {};
  o.trials_per_object = 1000;
  o.sim.frames = 1000;
  ExpectError(sim::ValidateDatasetOptions(o), {"500000", "8000000"});
}

// ---------------------------------------------------------------------------------------------
// The reader's rejections, on hand-made files.

FloatTensor Filled(std::vector<int64_t> shape, float value) {
  FloatTensor t;
  t.shape = std::move(shape);
  t.data.assign(t.num_elements(), value);
  return t;
}

std::map<std::string, FloatTensor> Frames(int64_t f, int64_t labels = 5) {
  return {{"tactile", Filled({f, 4, 3}, 0.5f)}, {"joints", Filled({f, 16}, 0.1f)}, {"labels", Filled({f, labels}, 1.f)}};
}

struct ReaderTest : ::testing::Test {
  TempDir tmp;
  void Write(const std::string& name, const std::map<std::string, FloatTensor>& t, const std::string& split = "train") {
    fs::create_directories(tmp.path() / split);
    ASSERT_TRUE(WriteSafetensors((tmp.path() / split / name).string(), t).ok());
  }
  std::string Dir(const std::string& split = "train") const { return (tmp.path() / split).string(); }
};

TEST_F(ReaderTest, ReadsRecordedDataWithItsOwnFieldNames) {
  std::map<std::string, FloatTensor> t = Frames(3);
  t["pressure"] = Filled({3, 7}, 2.f);
  Write("a.safetensors", t);
  Write("b.safetensors", t);
  auto split = data::LoadFrameSplit(Dir());
  ASSERT_TRUE(split.ok()) << split.status().message();
  EXPECT_EQ(split->num_frames, 6);
  EXPECT_EQ(split->fields.at("pressure").frame_shape, (std::vector<int64_t>{7}));
  EXPECT_EQ(split->num_labels(), 5);
  EXPECT_EQ(split->frame_file, (std::vector<uint32_t>{0, 0, 0, 1, 1, 1}));
  EXPECT_TRUE(split->file_metadata[0].empty());
  Write("a.safetensors", t, "test");
  auto data = data::LoadFrameDataset(tmp.path().string());
  ASSERT_TRUE(data.ok()) << data.status().message();
  EXPECT_FALSE(data->has_manifest);
  EXPECT_FALSE(data->simulated.has_value());
  EXPECT_EQ(data->property_names[4], "label_4");
}

TEST_F(ReaderTest, RefusesAnEmptySplit) {
  fs::create_directories(tmp.path() / "train");
  ExpectError(data::LoadFrameSplit(Dir()), {Dir(), "found none"});
  Write("a.safetensors", Frames(0));
  ExpectError(data::LoadFrameSplit(Dir()), {Dir(), "at least one frame", "0 frames"});
  ExpectError(data::LoadFrameSplit(Dir("nowhere")), {"nowhere", "expected a folder"});
}

TEST_F(ReaderTest, RefusesAFileWithoutLabels) {
  std::map<std::string, FloatTensor> t = Frames(2);
  t.erase("labels");
  Write("a.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"a.safetensors", "'labels'", "found none", "joints, tactile"});
}

TEST_F(ReaderTest, RefusesAFileMissingAFieldOfTheFirst) {
  Write("a.safetensors", Frames(2));
  std::map<std::string, FloatTensor> t = Frames(2);
  t.erase("joints");
  Write("b.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"b.safetensors", "'joints'", "as in a.safetensors"});
}

TEST_F(ReaderTest, RefusesAFileWithAnExtraField) {
  Write("a.safetensors", Frames(2));
  std::map<std::string, FloatTensor> t = Frames(2);
  t["extra"] = Filled({2, 1}, 0.f);
  Write("b.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"b.safetensors", "'extra'", "only the fields of a.safetensors"});
}

TEST_F(ReaderTest, RefusesPerFrameShapesThatDiffer) {
  Write("a.safetensors", Frames(2));
  std::map<std::string, FloatTensor> t = Frames(2);
  t["tactile"] = Filled({2, 4, 6}, 0.f);
  Write("b.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"b.safetensors", "'tactile'", "[4, 3] per frame", "[4, 6] per frame"});
}

TEST_F(ReaderTest, RefusesFieldsWithDifferentFrameCounts) {
  std::map<std::string, FloatTensor> t = Frames(3);
  t["tactile"] = Filled({2, 4, 3}, 0.f);
  Write("a.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"a.safetensors", "'tactile'", "expected 3 frames", "found 2"});
}

TEST_F(ReaderTest, RefusesLabelsThatAreNotZeroOrOne) {
  std::map<std::string, FloatTensor> t = Frames(2);
  t["labels"].data[7] = 0.5f;
  Write("a.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"a.safetensors", "'labels'", "frame 1, value 2", "0 or 1", "0.5"});
  t["labels"].data[7] = std::numeric_limits<float>::quiet_NaN();
  Write("a.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"a.safetensors", "'labels'", "0 or 1", "nan"});
}

TEST_F(ReaderTest, RefusesLabelCountsThatDiffer) {
  Write("a.safetensors", Frames(2, 5));
  Write("b.safetensors", Frames(2, 4));
  ExpectError(data::LoadFrameSplit(Dir()), {"b.safetensors", "'labels'", "[5] labels per frame", "found [4]"});
}

TEST_F(ReaderTest, RefusesNonFiniteValues) {
  std::map<std::string, FloatTensor> t = Frames(2);
  t["joints"].data[20] = std::numeric_limits<float>::infinity();
  Write("a.safetensors", t);
  ExpectError(data::LoadFrameSplit(Dir()), {"a.safetensors", "'joints'", "frame 1, value 4", "finite", "inf"});
}

TEST_F(ReaderTest, RefusesMoreValuesThanTheBound) {
  Write("a.safetensors", Frames(2));  // 2 x (12 + 16 + 5) = 66 values
  Write("b.safetensors", Frames(2));
  data::FrameLoadOptions options;
  options.max_total_floats = 100;
  ExpectError(data::LoadFrameSplit(Dir(), options), {"b.safetensors", "at most 100", "found 132"});
  options.max_total_floats = 132;
  EXPECT_TRUE(data::LoadFrameSplit(Dir(), options).ok());
}

TEST_F(ReaderTest, RefusesTrainAndTestThatDisagree) {
  Write("a.safetensors", Frames(2));
  std::map<std::string, FloatTensor> t = Frames(2);
  t["joints"] = Filled({2, 15}, 0.f);
  Write("a.safetensors", t, "test");
  ExpectError(data::LoadFrameDataset(tmp.path().string()), {"test", "'joints'", "[16] per frame", "[15] per frame"});
  Write("a.safetensors", Frames(2), "test");
  ASSERT_TRUE(WriteFileAtomically(tmp.file("dataset.json"), R"({"format": "other/2"})").ok());
  ExpectError(data::LoadFrameDataset(tmp.path().string()), {"dataset.json", "'format'", "taxel-frames/1"});
  ASSERT_TRUE(WriteFileAtomically(tmp.file("dataset.json"), R"({"properties": ["a", "b"]})").ok());
  ExpectError(data::LoadFrameDataset(tmp.path().string()), {"dataset.json", "'properties'", "expected 5", "found 2"});
}

TEST(SafetensorsMetadataTest, WrittenAndExposed) {
  TempDir tmp;
  const std::string path = tmp.file("m.safetensors");
  ASSERT_TRUE(WriteSafetensors(path, {{"x", Filled({2}, 1.f)}}, {{"object", "wallet"}, {"trial", "3"}}).ok());
  auto file = SafetensorsFile::Open(path);
  ASSERT_TRUE(file.ok());
  EXPECT_EQ(file->names(), std::vector<std::string>{"x"});
  EXPECT_EQ(file->metadata().at("object"), "wallet");
  EXPECT_EQ(file->metadata().at("trial"), "3");
  ExpectError(WriteSafetensors(path, {{"x", Filled({2}, 1.f)}}, {{"bad", std::string("\xff")}}), {"UTF-8"});
}

// ---------------------------------------------------------------------------------------------
// The `taxel simulate` verb.

TEST(SimulateCommandTest, WritesRefusesAndExplains) {
  TAXEL_REQUIRE_HAND(hand);
  TempDir tmp;
  const std::string out = tmp.file("sim");
  const std::string common = " --seed 2 --trials-per-object 2 --frames 4 --objects sponge,wallet --sensor " +
                             testing::SensorPath();
  auto run = testing::Taxel("simulate " + out + common + " --kinematics " + testing::KinematicsPath());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("SIMULATED"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("8 train frames"), std::string::npos) << run.output;
  EXPECT_TRUE(fs::exists(out + "/train/sponge_t00.safetensors") || fs::exists(out + "/test/sponge_t00.safetensors"));
  auto again = testing::Taxel("simulate " + out + common + " --kinematics " + testing::KinematicsPath());
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  auto forced = testing::Taxel("simulate " + out + common + " --force --kinematics " + testing::KinematicsPath());
  EXPECT_EQ(forced.exit_code, 0) << forced.output;
  // Without --kinematics and TAXEL_SHARED_DIR, a clear message (the child inherits the unset).
  const char* shared = std::getenv("TAXEL_SHARED_DIR");
  const std::string saved = shared ? shared : "";
  ::unsetenv("TAXEL_SHARED_DIR");
  auto unset = testing::Taxel("simulate " + tmp.file("x") + common);
  if (shared) ::setenv("TAXEL_SHARED_DIR", saved.c_str(), 1);
  EXPECT_EQ(unset.exit_code, 1);
  EXPECT_NE(unset.output.find("--kinematics"), std::string::npos) << unset.output;
  EXPECT_NE(unset.output.find("TAXEL_SHARED_DIR"), std::string::npos) << unset.output;
  EXPECT_FALSE(fs::exists(tmp.file("x")));
}

}  // namespace
}  // namespace taxel
