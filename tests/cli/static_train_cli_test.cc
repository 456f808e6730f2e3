// `taxel train` and `taxel run` on a static model and a frames folder (the layout `taxel
// simulate` writes), with a tiny hand (8 taxels, 2 patches) written by the test: training
// writes metrics, checkpoints and a summary, resumes bit-identically, does not depend on the
// thread count, and the compiled checkpoint scores the test split as the trainer did. Frames
// that do not fit the model are refused before anything is written.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/temp_dir.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;
using testing::Outcome;
using testing::Taxel;

const char* kModel = R"(ir_version: 2
name: "tiny_hand"
execution: STATIC
weights_file: "tiny_hand.safetensors"
sensor { name: "tiny" num_taxels: 8
  hypergraphs { name: "H" hyperedges { taxels: [0, 1, 2, 3] } hyperedges { taxels: [4, 5, 6, 7] }
                hyperedges { taxels: [2, 3, 4, 5] } } }
inputs { name: "x" taxels: 8 channels: 2 kind: REAL_VALUES fields: "tactile" }
inputs { name: "joints" features: 3 kind: REAL_VALUES }
layers { name: "h1" input: "x" hypergraph_conv { hypergraph: "H" in_channels: 2 out_channels: 4 normalization: SYMMETRIC
  weight { external { key: "h1.weight" } } bias { external { key: "h1.bias" } } } }
layers { name: "r1" input: "h1" relu {} }
layers { name: "flat" input: "r1" flatten {} }
layers { name: "cat" inputs: ["flat", "joints"] concat {} }
layers { name: "fc" input: "cat" linear { in_features: 35 out_features: 2
  weight { external { key: "fc.weight" } } bias { external { key: "fc.bias" } } } }
layers { name: "out" input: "fc" sigmoid {} }
output: "out"
)";

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct FrameShapes {
  int64_t taxels = 8, channels = 2, joints = 3, labels = 2;
  float bad_label = -1;  // >= 0: written into the first label
};

// One trial file of `frames` frames: label 0 = the first patch presses harder, label 1 = joint 0 > 0.
void WriteTrial(const std::string& path, int64_t frames, uint32_t seed, const FrameShapes& s, bool with_joints = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  FloatTensor tactile{{frames, s.taxels, s.channels}, {}}, joints{{frames, s.joints}, {}}, labels{{frames, s.labels}, {}};
  for (int64_t f = 0; f < frames; ++f) {
    float first = 0, second = 0;
    for (int64_t t = 0; t < s.taxels; ++t) {
      for (int64_t c = 0; c < s.channels; ++c) {
        const float v = u(rng);
        tactile.data.push_back(v);
        if (c == 0) (t < 4 ? first : second) += v;
      }
    }
    for (int64_t j = 0; j < s.joints; ++j) joints.data.push_back(u(rng));
    for (int64_t l = 0; l < s.labels; ++l) {
      labels.data.push_back(l == 0 ? (first > second ? 1.f : 0.f) : (joints.data[f * s.joints] > 0 ? 1.f : 0.f));
    }
  }
  if (s.bad_label >= 0) labels.data[0] = s.bad_label;
  std::map<std::string, FloatTensor> tensors{{"tactile", tactile}, {"labels", labels}};
  if (with_joints) tensors["joints"] = joints;
  ASSERT_TRUE(WriteSafetensors(path, tensors).ok()) << path;
}

void WriteFolder(const std::string& dir, const FrameShapes& s = {}, bool with_joints = true) {
  for (const char* split : {"train", "test"}) fs::create_directories(fs::path(dir) / split);
  for (uint32_t t = 0; t < 6; ++t) WriteTrial(dir + "/train/t" + std::to_string(t) + ".safetensors", 40, t, s, with_joints);
  for (uint32_t t = 0; t < 2; ++t) WriteTrial(dir + "/test/t" + std::to_string(t) + ".safetensors", 40, 100 + t, s, with_joints);
}

class StaticTrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    model_ = (dir_.path() / "tiny_hand.pbtxt").string();
    std::ofstream(model_) << kModel;
    data_ = (dir_.path() / "frames").string();
    WriteFolder(data_);
  }
  std::string Train(const std::string& out, const std::string& extra) {
    return model_ + " --data " + data_ + " --seed 4 --lr 0.01 --batch-size 8 -o " + out + " " + extra;
  }
  testing::TempDir dir_;
  std::string model_, data_;
};

TEST_F(StaticTrainCli, TrainsResumesAndDoesNotDependOnThreads) {
  const std::string a = (dir_.path() / "a").string(), b = (dir_.path() / "b").string();
  Outcome first = Taxel("train " + Train(a, "--epochs 2"));
  ASSERT_EQ(first.exit_code, 0) << first.output;
  EXPECT_NE(first.output.find("final epoch 2: test exact-match"), std::string::npos) << first.output;
  const std::string header = Read(a + "/metrics.csv").substr(0, 200);
  EXPECT_EQ(header.rfind("epoch,learning_rate,train_loss,train_exact_match,", 0), 0u) << header;
  Outcome resumed = Taxel("train " + Train(a, "--epochs 12"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("resuming after epoch 2 of 12"), std::string::npos) << resumed.output;
  Outcome straight = Taxel("train " + Train(b, "--epochs 12 --threads 2"));
  ASSERT_EQ(straight.exit_code, 0) << straight.output;
  EXPECT_EQ(Read(a + "/final.safetensors"), Read(b + "/final.safetensors"))
      << "resumed on 1 thread and straight on 2 threads differ";
  EXPECT_EQ(Read(a + "/metrics.csv").size(), Read(b + "/metrics.csv").size());

  const nlohmann::json summary = nlohmann::json::parse(Read(a + "/summary.json"));
  EXPECT_EQ(summary["epochs"], 12);
  EXPECT_EQ(summary["train_frames"], 240);
  EXPECT_EQ(summary["test_frames"], 80);
  const double exact = summary["final_epoch"]["test"]["exact_match"];
  EXPECT_GT(exact, 0.6) << "the tiny task is learnable";
  EXPECT_GT(summary["peak_rss_mb"].get<double>(), 0.0);

  // The compiled checkpoint, run by the executor on the test split, scores what the trainer did.
  const std::string plan = (dir_.path() / "final.plan").string();
  Outcome compiled = Taxel("compile " + a + "/final.pbtxt -o " + plan);
  ASSERT_EQ(compiled.exit_code, 0) << compiled.output;
  const std::string predictions = (dir_.path() / "pred.csv").string();
  Outcome run = Taxel("run " + plan + " " + data_ + "/test --json -p " + predictions);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json report = nlohmann::json::parse(run.output.substr(run.output.find('{')));
  EXPECT_EQ(report["samples"], 80);
  // The run records its metrics as its state file keeps them, in float (one frame is 1.25 points).
  EXPECT_NEAR(report["exact_match_accuracy_percent"].get<double>(), 100 * exact, 1e-4);
  // Beside the predictions, one 2 x 2 panel per output whose counts add up to the 80 frames.
  const std::string svg = Read((dir_.path() / "pred.confusion.svg").string());
  for (int o = 0; o < 2; ++o) {
    char title[64];
    std::snprintf(title, sizeof title, ">output %d: %.2f%%<", o,
                  report["per_output_accuracy_percent"][o].get<double>());
    EXPECT_NE(svg.find(title), std::string::npos) << title;
  }
  int total = 0;
  for (size_t at = svg.find("text-anchor='middle' fill="); at != std::string::npos;
       at = svg.find("text-anchor='middle' fill=", at + 1)) {
    total += std::stoi(svg.substr(svg.find('>', at) + 1));
  }
  EXPECT_EQ(total, 2 * 80);
}

// The epoch the held-out trials choose, from metrics.csv's columns (the rule written out again):
// the highest validation exact match, then the lowest validation loss, then the earliest.
uint32_t ChosenFromMetrics(const std::string& csv) {
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  std::vector<std::string> header;
  for (std::stringstream cells(line); std::getline(cells, line, ',');) header.push_back(line);
  const auto column = [&](const std::string& name) {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const size_t exact = column("validation_exact_match"), loss = column("validation_loss");
  EXPECT_LT(exact, header.size());
  uint32_t chosen = 0;
  double best_exact = -1, best_loss = 0;
  while (std::getline(lines, line)) {
    std::vector<double> row;
    for (std::stringstream cells(line); std::getline(cells, line, ',');) row.push_back(std::stod(line));
    if (row[exact] > best_exact || (row[exact] == best_exact && row[loss] < best_loss)) {
      chosen = static_cast<uint32_t>(row[0]), best_exact = row[exact], best_loss = row[loss];
    }
  }
  return chosen;
}

TEST_F(StaticTrainCli, HoldsOutWholeTrialsAndChoosesTheEpochOnThem) {
  const std::string a = (dir_.path() / "a").string(), b = (dir_.path() / "b").string();
  Outcome first = Taxel("train " + Train(a, "--epochs 3 --validation 0.34"));
  ASSERT_EQ(first.exit_code, 0) << first.output;
  Outcome resumed = Taxel("train " + Train(a, "--epochs 8 --validation 0.34"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("epoch chosen on the validation part"), std::string::npos) << resumed.output;
  Outcome straight = Taxel("train " + Train(b, "--epochs 8 --validation 0.34"));
  ASSERT_EQ(straight.exit_code, 0) << straight.output;
  for (const char* file : {"/final.safetensors", "/best.safetensors", "/selected.safetensors", "/validation.txt",
                           "/metrics.csv"}) {
    const std::string resumed_bytes = Read(a + file), straight_bytes = Read(b + file);
    if (std::string(file) == "/metrics.csv") {  // all but the seconds each epoch took
      EXPECT_EQ(resumed_bytes.size(), straight_bytes.size());
      continue;
    }
    EXPECT_EQ(resumed_bytes, straight_bytes) << file << ": resumed and straight differ";
  }
  const nlohmann::json resumed_summary = nlohmann::json::parse(Read(a + "/summary.json"));
  const nlohmann::json straight_summary = nlohmann::json::parse(Read(b + "/summary.json"));
  EXPECT_EQ(resumed_summary["best_test_epoch"], straight_summary["best_test_epoch"]);
  EXPECT_EQ(resumed_summary["validation_chosen_epoch"], straight_summary["validation_chosen_epoch"]);

  // Whole trial files are held out (no frame of them is trained on).
  std::vector<std::string> held;
  std::istringstream names(Read(a + "/validation.txt"));
  for (std::string line; std::getline(names, line);) {
    if (!line.empty() && line[0] != '#') held.push_back(line);
  }
  ASSERT_FALSE(held.empty());
  for (const std::string& name : held) EXPECT_TRUE(fs::exists(data_ + "/train/" + name)) << name;
  const nlohmann::json summary = nlohmann::json::parse(Read(a + "/summary.json"));
  EXPECT_EQ(summary["validation_trials"], held.size());
  EXPECT_EQ(summary["validation_frames"], 40 * held.size());
  EXPECT_EQ(summary["train_frames"], 240 - 40 * held.size());

  const uint32_t chosen = ChosenFromMetrics(Read(a + "/metrics.csv"));
  EXPECT_EQ(summary["validation_chosen_epoch"]["epoch"], chosen);
  const std::string selected = Read(a + "/selected.pbtxt");
  EXPECT_NE(selected.find("epoch " + std::to_string(chosen) + ","), std::string::npos) << selected.substr(0, 300);

  // The file the run wrote chooses the same trials when given back.
  const std::string c = (dir_.path() / "c").string();
  Outcome from_file = Taxel("train " + Train(c, "--epochs 1 --validation " + a + "/validation.txt"));
  ASSERT_EQ(from_file.exit_code, 0) << from_file.output;
  const std::string text = Read(c + "/validation.txt");
  for (const std::string& name : held) EXPECT_NE(text.find(name), std::string::npos) << name;
}

// A static model swept over seeds: each run is `taxel train --seed S` with the same options, the
// table's means are those of the runs' own summaries, and a compression configuration is refused.
TEST_F(StaticTrainCli, SweepsOverSeedsAsTrainDoes) {
  const std::string sweep = (dir_.path() / "sweep").string();
  const std::string options = " --data " + data_ + " --lr 0.01 --batch-size 8 --epochs 3 --validation 0.34";
  Outcome o = Taxel("sweep " + model_ + options + " --configs model --seeds 2 --seed 5 -o " + sweep);
  ASSERT_EQ(o.exit_code, 0) << o.output;
  double exact_sum = 0;
  for (int seed : {5, 6}) {
    const std::string run = sweep + "/model-seed" + std::to_string(seed);
    const std::string alone = (dir_.path() / ("alone" + std::to_string(seed))).string();
    Outcome train = Taxel("train " + model_ + options + " --seed " + std::to_string(seed) + " -o " + alone);
    ASSERT_EQ(train.exit_code, 0) << train.output;
    EXPECT_EQ(Read(run + "/final.safetensors"), Read(alone + "/final.safetensors")) << seed;
    EXPECT_EQ(Read(run + "/validation.txt"), Read(alone + "/validation.txt")) << seed;
    exact_sum += nlohmann::json::parse(Read(run + "/summary.json"))["final_epoch"]["test"]["exact_match"].get<double>();
  }
  const std::string summary = Read(sweep + "/summary.md");
  char mean[32];
  std::snprintf(mean, sizeof mean, "| tiny_hand | 3 | 2 | %.2f +- ", 100 * exact_sum / 2);
  EXPECT_NE(summary.find(mean), std::string::npos) << mean << "\n" << summary;
  EXPECT_NE(summary.find("exact match at the validation-chosen epoch (%)"), std::string::npos) << summary;

  // Swept again: every run is finished, nothing trains; status agrees.
  o = Taxel("sweep " + model_ + options + " --configs model --seeds 2 --seed 5 -o " + sweep);
  ASSERT_EQ(o.exit_code, 0) << o.output;
  o = Taxel("sweep status " + sweep);
  EXPECT_NE(o.output.find("2 done, 0 running, 0 failed, 0 interrupted, 0 pending"), std::string::npos) << o.output;

  // Without --batch-size a static sweep trains at taxel train's static default, 32.
  const std::string defaults = (dir_.path() / "defaults").string();
  o = Taxel("sweep " + model_ + " --data " + data_ + " --configs model --seeds 1 --epochs 1 -o " + defaults);
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_EQ(nlohmann::json::parse(Read(defaults + "/model-seed0/summary.json"))["batch_size"], 32);
  EXPECT_EQ(nlohmann::json::parse(Read(defaults + "/sweep.json"))["common"]["batch_size"], 32);

  // A sweep whose every task would fail is refused before anything is submitted (no sbatch is
  // needed for a dry run): frames that do not fit the model, and a loss the model cannot take.
  const std::string unfit = (dir_.path() / "unfit").string();
  FrameShapes three_labels;
  three_labels.labels = 3;
  WriteFolder(unfit, three_labels);
  o = Taxel("sweep " + model_ + " --data " + unfit + " --configs model --seeds 2 --backend slurm --dry-run -o " +
            (dir_.path() / "unfit_sweep").string());
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("labels have 3 values per frame, the model has 2 outputs"), std::string::npos) << o.output;
  o = Taxel("sweep " + model_ + " --data " + data_ + " --configs model --lr-schedule cosine --backend slurm "
            "--dry-run -o " + (dir_.path() / "spiking_options").string());
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("are for spiking models; this model is static"), std::string::npos) << o.output;

  const std::string bad = (dir_.path() / "bad").string();
  o = Taxel("sweep " + model_ + options + " --configs 5-2 -o " + bad);
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("a static model is swept over seeds only, as it is: expected --configs model, found '5-2'"),
            std::string::npos)
      << o.output;
  EXPECT_FALSE(fs::exists(bad));
}

struct BadFrames {
  const char* name;
  FrameShapes shapes;
  bool with_joints;
  const char* expected;
};
void PrintTo(const BadFrames& c, std::ostream* os) { *os << c.name; }

class StaticTrainCliRejects : public StaticTrainCli, public ::testing::WithParamInterface<BadFrames> {};

TEST_P(StaticTrainCliRejects, BeforeWritingAnything) {
  const BadFrames& c = GetParam();
  const std::string bad = (dir_.path() / "bad").string();
  WriteFolder(bad, c.shapes, c.with_joints);
  const std::string out = (dir_.path() / "out").string();
  Outcome o = Taxel("train " + model_ + " --data " + bad + " --epochs 1 -o " + out);
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find(c.expected), std::string::npos) << o.output;
  EXPECT_FALSE(fs::exists(out)) << "wrote " << out << " for data that cannot train";
}

INSTANTIATE_TEST_SUITE_P(
    Frames, StaticTrainCliRejects,
    ::testing::Values(
        BadFrames{"taxel_count", {9, 2, 3, 2, -1}, true,
                  "model input 'x': field 'tactile' has frames of shape [9, 2], expected [8, channels]"},
        BadFrames{"channel_count", {8, 1, 3, 2, -1}, true, "model input 'x': fields give 1 channels per taxel, the input has 2"},
        BadFrames{"joint_count", {8, 2, 4, 2, -1}, true, "model input 'joints': field 'joints' has frames of shape [4]"},
        BadFrames{"missing_field", {8, 2, 3, 2, -1}, false, "model input 'joints': expected a data field 'joints'"},
        BadFrames{"label_count", {8, 2, 3, 3, -1}, true, "labels have 3 values per frame, the model has 2 outputs"},
        BadFrames{"label_not_binary", {8, 2, 3, 2, 0.5f}, true, "field 'labels'"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST_F(StaticTrainCli, RefusesAnEmptySplit) {
  const std::string empty = (dir_.path() / "empty").string();
  WriteFolder(empty);
  for (const auto& entry : fs::directory_iterator(empty + "/test")) fs::remove(entry.path());
  const std::string out = (dir_.path() / "out").string();
  Outcome o = Taxel("train " + model_ + " --data " + empty + " --epochs 1 -o " + out);
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("expected at least one .safetensors frame file, found none"), std::string::npos) << o.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(StaticTrainCli, RefusesTheSpikingOnlyOptions) {
  const std::string data = (dir_.path() / "frames").string();
  WriteFolder(data);
  const std::string out = (dir_.path() / "out").string();
  for (const char* option : {"--lr-schedule cosine", "--augment-shift 2", "--weight-decay 0.1"}) {
    Outcome o = Taxel("train " + model_ + " --data " + data + " --epochs 1 " + option + " -o " + out);
    EXPECT_EQ(o.exit_code, 1) << option << "\n" << o.output;
    EXPECT_NE(o.output.find("are for spiking models; this model is static"), std::string::npos) << o.output;
    EXPECT_FALSE(fs::exists(out)) << option;
  }
}

// The trained hand models in models/, compiled and run by the executor over the simulated test
// grasps, score the test exact match their training run recorded (scripts/train_hand_models.sh
// makes the weights and the runs; without them there is nothing to check).
TEST(ShippedHandModels, ScoreWhatTheirTrainingRunRecorded) {
  const std::string runs = testing::SourceDir() + "/runs/hand";
  testing::TempDir dir;
  for (const char* name : {"hgcn_A_tacpos", "gcn_tacpos"}) {
    const std::string weights = testing::ModelPath(std::string(name) + "_sim.safetensors");
    const std::string summary_path = runs + "/shipped/" + name + "/summary.json";
    if (!fs::exists(weights) || !fs::exists(summary_path)) {
      GTEST_SKIP() << "no " << weights << " or " << summary_path << ": run scripts/train_hand_models.sh";
    }
    const nlohmann::json summary = nlohmann::json::parse(Read(summary_path));
    const double recorded = 100 * summary["final_epoch"]["test"]["exact_match"].get<double>();
    const std::string plan = (dir.path() / (std::string(name) + ".plan")).string();
    Outcome compiled = Taxel("compile " + testing::ModelPath(std::string(name) + "_sim.pbtxt") + " -o " + plan);
    ASSERT_EQ(compiled.exit_code, 0) << compiled.output;
    Outcome run = Taxel("run " + plan + " " + runs + "/data/test --json");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    const nlohmann::json report = nlohmann::json::parse(run.output.substr(run.output.find('{')));
    // One frame of 640 may fall on the other side of 0.5 between the trainer and the executor.
    EXPECT_NEAR(report["exact_match_accuracy_percent"].get<double>(), recorded, 0.16) << name;
  }
}

}  // namespace
}  // namespace taxel
