// Hostile input through the CLI: each input that once crashed, hung or exhausted taxel now gets
// a clear error (exit status 1) within 10 s and 1 GB of address space, the bounds a shared
// machine can afford. Inputs are made here, small as they were found.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <filesystem>
#include <fstream>
#include <string>

#include "plan/plan_io.h"
#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/temp_dir.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;
using testing::Outcome;

// The CLI under `ulimit -v` (1 GiB) and `timeout 10`: an exhaustion shows as a non-1 status.
Outcome LimitedTaxel(const std::string& args) {
  return testing::Taxel(args, "ulimit -v 1048576; exec timeout 10 ");
}

class HostileInput : public ::testing::Test {
 protected:
  std::string Path(const std::string& name) const { return temp_.file(name); }
  void Write(const std::string& name, const std::string& bytes) const {
    ASSERT_TRUE(WriteFileAtomically(Path(name), bytes).ok());
  }
  std::string Model() const { return testing::ModelPath("sgcn_objects.pbtxt"); }
  std::string CompiledPlan() const {
    const std::string plan = Path("sgcn.plan");
    const Outcome o = testing::Taxel("compile " + Model() + " -o " + plan);
    EXPECT_EQ(o.exit_code, 0) << o.output;
    return plan;
  }
  // Refused with status 1 and a message holding `expected`, within the limits.
  static void ExpectRefused(const std::string& args, const std::string& expected) {
    const Outcome o = LimitedTaxel(args);
    EXPECT_EQ(o.exit_code, 1) << args << "\n" << o.output;
    EXPECT_NE(o.output.find("taxel: error: "), std::string::npos) << o.output;
    EXPECT_NE(o.output.find(expected), std::string::npos) << "expected '" << expected << "' in:\n" << o.output;
  }
  testing::TempDir temp_;  // removed with the test
  const fs::path& dir_ = temp_.path();
};

std::string LittleEndian(uint64_t value, int bytes) {
  std::string out;
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  return out;
}

std::string NpyFile(const std::string& header) {
  return std::string("\x93NUMPY\x01\x00", 8) + LittleEndian(header.size(), 2) + header;
}

TEST_F(HostileInput, NestedJsonWeightsDoNotOverflowTheStack) {
  const std::string nested = std::string(100000, '[') + std::string(100000, ']');
  const std::string header = R"({"conv1.bias":{"dtype":"F32","shape":)" + nested + R"(,"data_offsets":[0,4]}})";
  Write("deep.safetensors", LittleEndian(header.size(), 8) + header + std::string(4, '\0'));
  ExpectRefused("compile " + Model() + " --weights " + Path("deep.safetensors") + " -o " + Path("x.plan"),
                "JSON nested deeper than 3 levels");
  EXPECT_FALSE(fs::exists(Path("x.plan")));
}

TEST_F(HostileInput, ZeroDimensionNpyDoesNotBecomeBillionsOfSamples) {
  const std::string plan = CompiledPlan();
  Write("zero.npy", NpyFile("{'descr': '<f4', 'fortran_order': False, 'shape': (1099511627776, 0, 2, 250), }\n"));
  ExpectRefused("run " + plan + " " + Path("zero.npy"), "counting each zero dimension as 1");
  Write("zero_taxels.npy", NpyFile("{'descr': '<f4', 'fortran_order': False, 'shape': (100000, 0, 2, 250), }\n"));
  ExpectRefused("bench " + plan + " " + Path("zero_taxels.npy"), "expected samples of at least one value");
  Write("twice.npy", NpyFile("{'descr': '<f4', 'fortran_order': False, 'shape': (39, 2), 'shape': (250,), }\n") +
                         std::string(39 * 2 * 250 * 4, '\0'));
  ExpectRefused("run " + plan + " " + Path("twice.npy"), "header has the key 'shape' twice");
}

TEST_F(HostileInput, PlanWhoseStreamStateIsTooLarge) {
  plan::Plan huge;
  huge.model_name = "huge";
  huge.inputs = {plan::InputSpec{"events", 1u << 23, 2, 1u << 20, true, 0, {}}};
  huge.steps = {plan::Step{"pool", plan::TemporalMaxPoolOp{1024, 1}, 1u << 24, 1u << 24, true, (1u << 20) - 1023, {0}, 0}};
  huge.output = 1;
  ASSERT_TRUE(plan::WritePlanFile(huge, Path("huge.plan")).ok());
  for (const char* verb : {"inspect ", "bench "}) {
    ExpectRefused(std::string(verb) + Path("huge.plan"), "the plan's streaming state passes 1024 MiB");
  }
}

TEST_F(HostileInput, HopOrderPlanWithShortEventColumns) {
  auto plan = plan::ReadPlanFile(CompiledPlan());
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  bool changed = false;
  for (plan::Step& step : plan->steps) {
    if (auto* conv = std::get_if<plan::GraphConvOp>(&step.op); conv && conv->strategy != plan::ConvStrategy::kEventColumns) {
      conv->event_columns = {1.f};
      changed = true;
    }
  }
  ASSERT_TRUE(changed) << "the shipped SGCN plan has no hop-order conv to damage";
  ASSERT_TRUE(plan::WritePlanFile(*plan, Path("short.plan")).ok());
  const std::string sample = Path("s.npy");
  ASSERT_TRUE(WriteNpy(sample, FloatTensor{{39, 2, 250}, std::vector<float>(39 * 2 * 250, 0.f)}).ok());
  ExpectRefused("bench " + Path("short.plan") + " " + sample, "expected no event columns for the");
}

TEST_F(HostileInput, SpecialFilesAreRefusedAtOnce) {
  const std::string plan = CompiledPlan();
  ExpectRefused("run " + plan + " /dev/zero", "/dev/zero: expected a regular file, found a character device");
  ExpectRefused("run /dev/zero " + Path("x.npy"), "expected a regular file");
  ExpectRefused("compile /dev/zero -o " + Path("x.plan"), "/dev/zero: expected a regular file, found a character device");
  ExpectRefused("compile " + Model() + " --weights /dev/zero -o " + Path("x.plan"),
                "/dev/zero: expected a regular file, found a character device");
  ExpectRefused("inspect /dev/zero", "expected a regular file");
  const std::string fifo = Path("pipe.pbtxt");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  ExpectRefused("compile " + fifo + " -o " + Path("x.plan"), "expected a regular file, found a FIFO (named pipe)");
  ExpectRefused("inspect " + fifo, "found a FIFO (named pipe)");
  ExpectRefused("run " + plan + " " + fifo, "found a FIFO (named pipe)");
  EXPECT_FALSE(fs::exists(Path("x.plan")));
}

// A sensor of n taxels on a line with a graph rule, conv 2->1, and a linear readout, whose
// weights `taxel init` draws.
std::string RuleGraphModel(uint32_t n, const std::string& rule) {
  std::string text = "ir_version: 1\nname: \"line\"\nnum_classes: 2\nweights_file: \"line.safetensors\"\nsensor {\n  num_taxels: " +
                     std::to_string(n) + "\n";
  for (uint32_t i = 0; i < n; ++i) text += "  positions { x: " + std::to_string(i) + " y: 0 }\n";
  text += "  " + rule + "\n}\n";
  text += "input { name: \"events\" taxels: " + std::to_string(n) + " channels: 2 time_bins: 4 kind: BINARY_SPIKES }\n";
  text +=
      "layers { name: \"conv\" input: \"events\" tag_conv { k: 1 in_channels: 2 out_channels: 1 normalization: SYMMETRIC\n"
      "  hop_weights { external { key: \"conv.lins.0.weight\" } } hop_weights { external { key: \"conv.lins.1.weight\" } }\n"
      "  bias { external { key: \"conv.bias\" } } } }\n"
      "layers { name: \"spike1\" input: \"conv\" lif { decay: 0.5 threshold: 0.5 reset: TO_ZERO } }\n"
      "layers { name: \"flat\" input: \"spike1\" flatten {} }\n"
      "layers { name: \"fc\" input: \"flat\" linear { in_features: " + std::to_string(n) +
      " out_features: 2 weight { external { key: \"fc.weight\" } } bias { external { key: \"fc.bias\" } } } }\n"
      "layers { name: \"spike2\" input: \"fc\" lif { decay: 0.5 threshold: 0.5 reset: TO_ZERO } }\n"
      "layers { name: \"rate\" input: \"spike2\" spike_rate {} }\noutput: \"rate\"\n";
  return text;
}

TEST_F(HostileInput, GraphRulesThatWouldTakeMinutesOrGigabytes) {
  // A radius of 1e9 joins every pair; 4,000 taxels would be 8 million pairs.
  Write("line.pbtxt", RuleGraphModel(4000, "mst { root: 0 radius: 1e9 }"));
  ASSERT_EQ(testing::Taxel("init " + Path("line.pbtxt") + " -o " + Path("line.safetensors")).exit_code, 0);
  ExpectRefused("compile " + Path("line.pbtxt") + " -o " + Path("line.plan"), "joins more than 4194304 pairs");
  // kNN with k = 10,000 on 65,536 taxels would be 1.3 billion directed edges (10 GB); the bound
  // is (2^30 - 65,536) / (2 x 65,536) = 8191 neighbours per taxel.
  Write("wide.pbtxt", RuleGraphModel(65536, "knn { k: 10000 }"));
  ExpectRefused("init " + Path("wide.pbtxt") + " -o " + Path("wide.safetensors"),
                "field 'knn.k': expected at most 8191 on 65536 taxels");
}

// A defined op's sizes come from its own fields: init, inspect (without weights) and train refuse
// absurd ones before drawing anything, within 1 GiB.
TEST_F(HostileInput, DefinedOpsWithAbsurdSizes) {
  const std::string head = R"(ir_version: 3
name: "cheb"
num_classes: 2
weights_file: "cheb.safetensors"
sensor { num_taxels: 3 edges { source: [0, 1] target: [1, 0] } }
input { name: "events" taxels: 3 channels: 2 time_bins: 4 kind: BINARY_SPIKES }
layers { name: "cheb" input: "events" cheb_conv { )";
  const std::string tail = R"( lins { external { key: "cheb.lins.0.weight" } } } }
layers { name: "spike" input: "cheb" lif { decay: 0.5 threshold: 0.5 reset: TO_ZERO } }
layers { name: "flat" input: "spike" flatten {} }
layers { name: "rate" input: "flat" spike_rate {} }
output: "rate"
)";
  Write("terms.pbtxt", head + "k: 4000000000 in_channels: 2 out_channels: 2" + tail);
  for (const char* verb : {"init ", "inspect ", "train "}) {
    ExpectRefused(verb + Path("terms.pbtxt") + (std::string(verb) == "train " ? " --data " + Path("none") : ""),
                  "layer 'cheb' (cheb_conv), field 'k': expected 1..6 Chebyshev terms, found 4000000000");
  }
  Write("wide.pbtxt", head + "k: 6 in_channels: 2 out_channels: 4000000000" + tail);
  ExpectRefused("init " + Path("wide.pbtxt"), "weights to draw, found layers declaring");
  ExpectRefused("inspect " + Path("wide.pbtxt"), "weights to draw, found layers declaring");
}

TEST_F(HostileInput, ModelFilesWithUnknownEnumNumbers) {
  std::ifstream in(Model());
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string weights = testing::ModelPath("sgcn_objects.safetensors");
  auto with = [&](const std::string& from, const std::string& to) {
    std::string edited = text;
    edited.replace(edited.find(from), from.size(), to);
    return edited;
  };
  Write("kind.pbtxt", with("kind: BINARY_SPIKES", "kind: 3"));
  ExpectRefused("compile " + Path("kind.pbtxt") + " --weights " + weights + " -o " + Path("x.plan"),
                "field 'input.kind': expected one of KIND_UNSPECIFIED, BINARY_SPIKES, REAL_VALUES, found enum value 3");
  Write("norm.pbtxt", with("normalization: SYMMETRIC", "normalization: 7"));
  ExpectRefused("compile " + Path("norm.pbtxt") + " --weights " + weights + " -o " + Path("x.plan"),
                "field 'layers[1].tag_conv.normalization': expected one of");
}

TEST_F(HostileInput, OptionsThatAreNotNumbers) {
  ExpectRefused("compile " + Model() + " --input-density nan -o " + Path("x.plan"),
                "--input-density: expected a fraction in [0, 1], found nan");
}

TEST_F(HostileInput, NonBinaryTrainingSamplesForASpikingModel) {
  for (const char* split : {"train", "test"}) {
    fs::create_directories(dir_ / "data" / split);
    std::vector<float> values(39 * 2 * 250, 0.f);
    values[17] = 0.5f;
    ASSERT_TRUE(WriteNpy((dir_ / "data" / split / "sample_0_label_1.npy").string(), FloatTensor{{39, 2, 250}, values}).ok());
  }
  ExpectRefused("train " + Model() + " --data " + Path("data") + " --epochs 1 -o " + Path("run"),
                "sample 0 has the value 0.500000 at element 17, expected 0 or 1 (the model takes binary spikes)");
  EXPECT_FALSE(fs::exists(Path("run/final.safetensors")));
}

// An interrupted write leaves no <file>.tmp.<pid>.<n>: the CLI's SIGTERM handler removes it. A
// 260 MB weights file from `taxel init` is interrupted while it is being written (the test
// waits for the temporary file to appear); a kill that lands after the rename is retried.
TEST_F(HostileInput, InterruptedWriteLeavesNoTemporaryFile) {
  std::string text = RuleGraphModel(4096, "knn { k: 2 }");
  text.replace(text.find("out_channels: 1"), 15, "out_channels: 1000");
  text.replace(text.find("in_features: 4096"), 17, "in_features: 4096000");
  text.replace(text.find("out_features: 2"), 15, "out_features: 16");
  text.replace(text.find("num_classes: 2"), 14, "num_classes: 16");
  Write("big.pbtxt", text);
  const std::string out = Path("big.safetensors");
  bool interrupted_mid_write = false;
  for (int attempt = 0; attempt < 3 && !interrupted_mid_write; ++attempt) {
    fs::remove(out);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      const std::string binary = std::string(TAXEL_BINARY_DIR) + "/cli/taxel";
      const std::string model = Path("big.pbtxt");
      ::freopen("/dev/null", "w", stdout);
      ::execl(binary.c_str(), binary.c_str(), "init", model.c_str(), "-o", out.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    // Wait (up to 60 s) for the temporary file, then interrupt.
    bool seen = false;
    for (int i = 0; i < 60000 && !seen; ++i) {
      for (const auto& entry : fs::directory_iterator(dir_)) {
        if (entry.path().filename().string().rfind("big.safetensors.tmp.", 0) == 0) seen = true;
      }
      if (!seen) ::usleep(1000);
    }
    ::kill(child, SIGTERM);
    int status = 0;
    ::waitpid(child, &status, 0);
    interrupted_mid_write = seen && WIFSIGNALED(status) && !fs::exists(out);
    for (const auto& entry : fs::directory_iterator(dir_)) {
      EXPECT_EQ(entry.path().filename().string().find(".tmp."), std::string::npos)
          << "left behind: " << entry.path() << " (attempt " << attempt << ")";
    }
  }
  EXPECT_TRUE(interrupted_mid_write) << "the write always finished before the signal; nothing was tested";
}

}  // namespace
}  // namespace taxel
