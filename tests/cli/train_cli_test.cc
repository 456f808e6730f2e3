// `taxel train` and `taxel sweep` end to end on a tiny synthetic data set in the EvTouch layout:
// checkpoints that `taxel run` takes as they are, metrics and curves, a resumed run identical to
// an uninterrupted one, and clear errors (exit 1, no checkpoint written) on bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/temp_dir.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;
using testing::Taxel;

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

size_t Lines(const std::string& text) { return static_cast<size_t>(std::count(text.begin(), text.end(), '\n')); }

// 9 taxels in a ring, 2 polarities, 16 bins; `pool` adds a temporal max-pool for sweeps.
std::string TinyModel(bool pool, bool voting = false) {
  std::string text = R"(ir_version: 1
name: "tiny"
num_classes: 3
weights_file: "tiny.safetensors"
sensor {
  num_taxels: 9
  edges { source: [0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 0]
          target: [1, 0, 2, 1, 3, 2, 4, 3, 5, 4, 6, 5, 7, 6, 8, 7, 0, 8] }
}
input { name: "events" taxels: 9 channels: 2 time_bins: 16 kind: BINARY_SPIKES }
)";
  std::string conv_input = "events";
  if (pool) {
    text += "layers { name: \"compress\" input: \"events\" temporal_max_pool { window: 2 stride: 2 } }\n";
    conv_input = "compress";
  }
  text += "layers { name: \"conv1\" input: \"" + conv_input + R"(" tag_conv {
  k: 2 in_channels: 2 out_channels: 4 normalization: SYMMETRIC
  hop_weights { external { key: "conv1.lins.0.weight" } }
  hop_weights { external { key: "conv1.lins.1.weight" } }
  hop_weights { external { key: "conv1.lins.2.weight" } }
  bias { external { key: "conv1.bias" } } } }
layers { name: "spike1" input: "conv1" lif { decay: 0.2 threshold: 0.5 reset: TO_ZERO } }
layers { name: "flatten" input: "spike1" flatten {} }
layers { name: "fc1" input: "flatten" linear { in_features: 36 out_features: )" +
          std::string(voting ? "6" : "3") + R"(
  weight { external { key: "fc1.weight" } } bias { external { key: "fc1.bias" } } } }
layers { name: "spike2" input: "fc1" lif { decay: 0.2 threshold: 0.5 reset: TO_ZERO } }
layers { name: "rate" input: "spike2" spike_rate {} }
)";
  if (voting) {
    text += "layers { name: \"vote\" input: \"rate\" voting { num_classes: 3 group_size: 2 } }\noutput: \"vote\"\n";
  } else {
    text += "output: \"rate\"\n";
  }
  return text;
}

class TrainCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteModel("tiny.pbtxt", TinyModel(false));
    WriteModel("tiny_pooled.pbtxt", TinyModel(true));
    WriteSplit("data/train", 24, 1);
    WriteSplit("data/test", 9, 2);
  }
  void WriteModel(const std::string& name, const std::string& text) {
    ASSERT_TRUE(WriteFileAtomically(dir_.file(name), text).ok());
  }
  // Class c: taxels 3c..3c+2 fire often, the others rarely.
  void WriteSplit(const std::string& sub, int count, uint32_t seed, int label_offset = 0) {
    fs::create_directories(dir_.path() / sub);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (int i = 0; i < count; ++i) {
      const int label = i % 3;
      FloatTensor sample{{9, 2, 16}, {}};
      for (int n = 0; n < 9; ++n) {
        for (int k = 0; k < 32; ++k) sample.data.push_back(u(rng) < (n / 3 == label ? 0.5f : 0.02f) ? 1.f : 0.f);
      }
      const std::string name = "sample_" + std::to_string(i) + "_label_" + std::to_string(label + label_offset) + ".npy";
      ASSERT_TRUE(WriteNpy((dir_.path() / sub / name).string(), sample).ok());
    }
  }
  std::string P(const std::string& name) const { return dir_.file(name); }
  bool HasCheckpoint(const std::string& out) const {
    return fs::exists(P(out) + "/best.pbtxt") || fs::exists(P(out) + "/final.pbtxt") ||
           fs::exists(P(out) + "/final.safetensors");
  }
  testing::TempDir dir_;
};

TEST_F(TrainCliTest, TrainsWritesCheckpointsThatRunAndResumesBitIdentically) {
  const std::string common = P("tiny.pbtxt") + " --data " + P("data") + " --lr 0.01 --seed 3";
  Outcome o = Taxel("train " + common + " --epochs 2 -o " + P("run"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("best test accuracy"), std::string::npos) << o.output;
  EXPECT_EQ(Lines(Read(P("run/metrics.csv"))), 3u) << "header and two epochs";
  EXPECT_NE(Read(P("run/metrics.csv")).find("epoch,learning_rate,train_loss,train_accuracy,test_loss,test_accuracy"),
            std::string::npos);
  EXPECT_NE(Read(P("run/curves.svg")).find("<svg"), std::string::npos);
  EXPECT_NE(Read(P("run/curves.svg")).find("polyline"), std::string::npos);
  for (const char* f : {"best.pbtxt", "best.safetensors", "final.pbtxt", "final.safetensors", "state.safetensors"}) {
    EXPECT_TRUE(fs::exists(P("run/") + f)) << f;
  }
  // The checkpoint is an ordinary model file.
  o = Taxel("run " + P("run/final.pbtxt") + " " + P("data/test"));
  EXPECT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("accuracy"), std::string::npos) << o.output;
  o = Taxel("compile " + P("run/best.pbtxt") + " -o " + P("best.plan"));
  EXPECT_EQ(o.exit_code, 0) << o.output;

  // Extending to 3 epochs resumes; a straight 3-epoch run ends with the same bytes.
  o = Taxel("train " + common + " --epochs 3 -o " + P("run"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("resuming after epoch 2 of 3"), std::string::npos) << o.output;
  o = Taxel("train " + common + " --epochs 3 -o " + P("straight"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_EQ(Read(P("run/final.safetensors")), Read(P("straight/final.safetensors")));
  EXPECT_EQ(Lines(Read(P("run/metrics.csv"))), 4u);

  // Other settings into the same folder are refused, and --restart starts over.
  o = Taxel("train " + P("tiny.pbtxt") + " --data " + P("data") + " --lr 0.02 --seed 3 --epochs 3 -o " + P("run"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("holds the state of a different run"), std::string::npos) << o.output;
  o = Taxel("train " + P("tiny.pbtxt") + " --data " + P("data") + " --lr 0.02 --seed 3 --epochs 1 --restart -o " + P("run"));
  EXPECT_EQ(o.exit_code, 0) << o.output;
}

TEST_F(TrainCliTest, BadInputIsRefusedWithoutWritingACheckpoint) {
  struct Case {
    std::string args, message;
  };
  fs::create_directories(P("no_split"));
  fs::create_directories(P("empty/train"));
  fs::create_directories(P("empty/test"));
  WriteSplit("high_labels/train", 6, 1, 5);
  WriteSplit("high_labels/test", 3, 1);
  WriteSplit("mixed/train", 3, 1);
  WriteSplit("mixed/test", 3, 1);
  FloatTensor odd{{9, 2, 8}, std::vector<float>(144, 0.f)};
  ASSERT_TRUE(WriteNpy(P("mixed/train/sample_9_label_0.npy"), odd).ok());
  const std::vector<Case> cases = {
      {P("tiny.pbtxt") + " --data " + P("no_split"), "found no train/"},
      {P("tiny.pbtxt") + " --data " + P("empty"), "found none"},
      {P("tiny.pbtxt") + " --data " + P("high_labels"), "has label 5, expected 0..2"},
      {P("tiny.pbtxt") + " --data " + P("mixed"), "expected shape [9, 2, 16]"},
      {P("missing.pbtxt") + " --data " + P("data"), "missing.pbtxt"},
      {P("tiny.pbtxt") + " --data " + P("data") + " --batch-size 0", "batch-size"},
  };
  for (const Case& c : cases) {
    const Outcome o = Taxel("train " + c.args + " --epochs 1 -o " + P("out"));
    EXPECT_EQ(o.exit_code, c.message == "batch-size" ? 105 : 1) << c.args << "\n" << o.output;
    EXPECT_NE(o.output.find(c.message), std::string::npos) << c.args << "\n" << o.output;
    EXPECT_FALSE(HasCheckpoint("out")) << c.args;
  }
}

TEST_F(TrainCliTest, SweepTrainsEveryConfigurationAndSummarizesOverSeeds) {
  Outcome o = Taxel("sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") +
                    " --configs 2-2,3-1 --tdbn on,off --seeds 2 --epochs 1 -j 2 -o " + P("sweep"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  const std::string summary = Read(P("sweep/summary.md"));
  for (const char* row : {"| 2-2 | yes |", "| 2-2 | no |", "| 3-1 | yes |", "| 3-1 | no |"}) {
    EXPECT_NE(summary.find(row), std::string::npos) << row << "\n" << summary;
  }
  EXPECT_NE(summary.find("+-"), std::string::npos);
  const std::string plot = Read(P("sweep/summary.svg"));
  for (const char* column : {">2-2 BN<", ">2-2<", ">3-1 BN<", ">3-1<"}) {
    EXPECT_NE(plot.find(column), std::string::npos) << column;
  }
  size_t seeds = 0;
  for (size_t at = plot.find("<circle"); at != std::string::npos; at = plot.find("<circle", at + 1)) ++seeds;
  EXPECT_EQ(seeds, 8u) << "one dot per run";
  for (const char* run : {"w2s2-tdbn-seed0", "w2s2-nobn-seed1", "w3s1-tdbn-seed1", "w3s1-nobn-seed0"}) {
    EXPECT_TRUE(fs::exists(P("sweep/") + run + "/best.pbtxt")) << run;
  }
  // A variant is a model file like any other: the tdBN one compiles with its statistics folded.
  o = Taxel("compile " + P("sweep/w3s1-tdbn-seed0/best.pbtxt") + " -o " + P("v.plan") + " -v");
  EXPECT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("fold_batch_norm"), std::string::npos) << o.output;

  o = Taxel("sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") + " --configs 5x2 -o " + P("bad"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("expected window-stride pairs such as 5-2, found '5x2'"), std::string::npos) << o.output;
  o = Taxel("sweep " + P("tiny.pbtxt") + " --data " + P("data") + " -o " + P("bad"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("this model has none"), std::string::npos) << o.output;
  // A model without a temporal pool sweeps over seeds as it is, like taxel train with each seed.
  o = Taxel("sweep " + P("tiny.pbtxt") + " --data " + P("data") + " --configs model --seeds 2 --epochs 1 --seed 3 -o " +
            P("as_is"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(Read(P("as_is/summary.md")).find("| as in the model | - |"), std::string::npos) << Read(P("as_is/summary.md"));
  o = Taxel("train " + P("tiny.pbtxt") + " --data " + P("data") + " --epochs 1 --seed 4 -o " + P("as_is_train"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_EQ(Read(P("as_is/model-seed4/final.safetensors")), Read(P("as_is_train/final.safetensors")));
  // A window longer than the input leaves no time steps: refused before any training.
  o = Taxel("sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") + " --configs 20-2 -o " + P("bad"));
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("sweep configuration 20-2"), std::string::npos) << o.output;
}

// The Slurm backend's batch script, printed and not submitted (no sbatch needed); then status and
// collect on a sweep trained locally. tests/slurm/ runs it through a real Slurm.
TEST_F(TrainCliTest, SweepDryRunPrintsTheJobArrayAndStatusCollectReadTheFolder) {
  const std::string sweep = "sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") +
                            " --configs 2-2,3-1 --tdbn off --seeds 2 --epochs 2 --threads 2 -o " + P("sl");
  Outcome o = Taxel(sweep + " --backend slurm --dry-run --partition short --time 1:00:00 --throttle 3 "
                    "--sbatch-flag=--account=lab --sbatch-flag=--mem=2G");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  for (const std::string& line :
       {std::string("#SBATCH --array=0-3%3\n"), std::string("#SBATCH --cpus-per-task=2\n"),
        std::string("#SBATCH --partition=short\n"), std::string("#SBATCH --time=1:00:00\n"),
        std::string("#SBATCH --account=lab\n"), std::string("#SBATCH --mem=2G\n"),
        "#SBATCH --output=" + P("sl") + "/slurm/%A_%a.out\n", "sweep task '" + P("sl") + "' \"$SLURM_ARRAY_TASK_ID\" --token "}) {
    EXPECT_NE(o.output.find(line), std::string::npos) << line << "\n" << o.output;
  }
  EXPECT_FALSE(fs::exists(P("sl"))) << "a dry run writes nothing";
  o = Taxel(sweep + " --dry-run");
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("are for --backend slurm"), std::string::npos) << o.output;

  // Trained here, two of four runs: status tells them apart; collect tables what is finished.
  o = Taxel("sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") +
            " --configs 2-2 --tdbn off --seeds 2 --epochs 2 --threads 2 -o " + P("sl"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  o = Taxel("sweep status " + P("sl"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("w2s2-nobn-seed1              done         2/2"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("2 done, 0 running, 0 failed, 0 interrupted, 0 pending"), std::string::npos) << o.output;
  // More configurations in the same folder: only the runs not finished go into the array.
  o = Taxel(sweep + " --backend slurm --dry-run");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("#SBATCH --array=2-3\n"), std::string::npos) << o.output;
  // Other training options are another sweep: refused, nothing submitted.
  o = Taxel(sweep + " --lr 0.5 --backend slurm --dry-run");
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("describes a sweep of another model, data set or training options"), std::string::npos)
      << o.output;
  ASSERT_TRUE(fs::remove(P("sl/w2s2-nobn-seed1/summary.json")));
  o = Taxel("sweep collect " + P("sl"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("| 2-2 | no |"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("1 of 2 runs finished; not yet: w2s2-nobn-seed1"), std::string::npos) << o.output;
  o = Taxel("sweep status " + P("sl"));
  EXPECT_NE(o.output.find("w2s2-nobn-seed1              interrupted  2/2"), std::string::npos) << o.output;
  o = Taxel("sweep status " + P("nothing"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("no sweep.json"), std::string::npos) << o.output;
  // A task whose folder was never submitted to: no marker.
  o = Taxel("sweep task " + P("sl") + " 0 --token abc");
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("must be on a filesystem every node mounts"), std::string::npos) << o.output;
}

TEST_F(TrainCliTest, ValidationPartChoosesTheEpochAndIsWrittenToBeReused) {
  const std::string common = P("tiny.pbtxt") + " --data " + P("data") + " --lr 0.01 --seed 3 --epochs 3";
  Outcome o = Taxel("train " + common + " --validation 0.25 -o " + P("held"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("epoch chosen on the validation part (6 samples)"), std::string::npos) << o.output;
  const std::string metrics = Read(P("held/metrics.csv"));
  EXPECT_NE(metrics.find(",validation_loss,validation_accuracy\n"), std::string::npos) << metrics;
  for (const char* f : {"selected.pbtxt", "selected.safetensors", "validation.txt", "summary.json"}) {
    EXPECT_TRUE(fs::exists(P("held/") + f)) << f;
  }
  const auto summary = nlohmann::json::parse(Read(P("held/summary.json")));
  EXPECT_EQ(summary["train_samples"], 18) << "24 training samples, 2 of each class's 8 held out";
  EXPECT_EQ(summary["validation_samples"], 6);
  const int chosen = summary["validation_chosen_epoch"]["epoch"];
  EXPECT_GE(chosen, 1);
  EXPECT_LE(chosen, 3);
  EXPECT_NE(Read(P("held/selected.pbtxt")).find("validation accuracy"), std::string::npos);
  EXPECT_NE(Read(P("held/curves.svg")).find(">validation<"), std::string::npos) << "a validation curve";
  ASSERT_EQ(Taxel("train " + common + " -o " + P("plain")).exit_code, 0);
  EXPECT_EQ(Read(P("plain/curves.svg")).find(">validation<"), std::string::npos);
  // The held-out file names 6 training samples and, given back, holds out the same ones.
  EXPECT_EQ(Lines(Read(P("held/validation.txt"))), 7u) << "a comment and 6 names";
  o = Taxel("train " + common + " --validation " + P("held/validation.txt") + " -o " + P("from_file"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_EQ(Read(P("from_file/final.safetensors")), Read(P("held/final.safetensors")));
  // It resumes like any run: 2 epochs, then 3, ends with the bytes of a straight 3-epoch run.
  o = Taxel("train " + P("tiny.pbtxt") + " --data " + P("data") + " --lr 0.01 --seed 3 --epochs 2 --validation 0.25 -o " +
            P("resumed"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  o = Taxel("train " + common + " --validation 0.25 -o " + P("resumed"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("resuming after epoch 2 of 3"), std::string::npos) << o.output;
  EXPECT_EQ(Read(P("resumed/final.safetensors")), Read(P("held/final.safetensors")));
  EXPECT_EQ(nlohmann::json::parse(Read(P("resumed/summary.json")))["validation_chosen_epoch"],
            summary["validation_chosen_epoch"]);

  // A sweep reports both protocols.
  o = Taxel("sweep " + P("tiny_pooled.pbtxt") + " --data " + P("data") +
            " --configs 2-2 --tdbn off --seeds 2 --epochs 2 --validation 0.25 -j 2 -o " + P("sweep"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  const std::string table = Read(P("sweep/summary.md"));
  EXPECT_NE(table.find("test accuracy at the validation-chosen epoch"), std::string::npos) << table;
  EXPECT_NE(table.find("chosen on 6 samples held out of the training split"), std::string::npos) << table;
}

TEST_F(TrainCliTest, TrainingOptionsAreRefusedWhereTheyCannotApply) {
  struct Case {
    std::string args, message;
  };
  ASSERT_TRUE(WriteFileAtomically(P("names.txt"), "sample_99_label_0.npy\n").ok());
  const std::vector<Case> cases = {
      {"--validation 1.5", "expected a fraction in (0, 1) or a file of sample names, found 1.5"},
      {"--validation " + P("names.txt"), "names.txt:1: expected the name of a training sample file"},
      {"--augment-mirror x", "augmentation: mirror: the model's sensor has no taxel positions"},
      {"--augment-shift 16", "augmentation: temporal shift and jitter: expected fewer bins than the input's 16"},
  };
  for (const Case& c : cases) {
    const Outcome o = Taxel("train " + P("tiny.pbtxt") + " --data " + P("data") + " " + c.args + " --epochs 1 -o " + P("out"));
    EXPECT_EQ(o.exit_code, 1) << c.args << "\n" << o.output;
    EXPECT_NE(o.output.find(c.message), std::string::npos) << c.args << "\n" << o.output;
    EXPECT_FALSE(HasCheckpoint("out")) << c.args;
  }
}

}  // namespace
}  // namespace taxel
