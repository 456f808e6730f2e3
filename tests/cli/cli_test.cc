// The taxel command line end to end: every verb's help, compile -> inspect -> run -> bench on
// the golden case, and clear errors with exit status 1 (and nothing half-written) on bad input.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/wait.h>

#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;
using testing::Taxel;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("taxel_cli_" + std::to_string(::getpid()) + "_" +
                                              ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string GoldenWeights() const { return testing::GoldenDir("sgnet_objects_mst_k3") + "/weights.safetensors"; }
  std::string Model() const { return testing::ModelPath("tactile_sgnet_objects.pbtxt"); }
  std::string CompilePlan() {
    const std::string plan = Path("sgnet.plan");
    const Outcome o = Taxel("compile " + Model() + " --weights " + GoldenWeights() + " -o " + plan + " -v");
    EXPECT_EQ(o.exit_code, 0) << o.output;
    EXPECT_NE(o.output.find("choose_conv_order: conv1"), std::string::npos) << o.output;
    return plan;
  }
  fs::path dir_;
};

TEST_F(CliTest, EveryVerbHasHelp) {
  const Outcome top = Taxel("--help");
  EXPECT_EQ(top.exit_code, 0);
  for (const char* verb : {"compile", "run", "inspect", "bench", "train", "sweep"}) {
    EXPECT_NE(top.output.find(verb), std::string::npos) << verb;
    const Outcome o = Taxel(std::string(verb) + " --help");
    EXPECT_EQ(o.exit_code, 0) << verb;
    EXPECT_NE(o.output.find("Usage"), std::string::npos) << o.output;
  }
  EXPECT_NE(Taxel("frobnicate").exit_code, 0);
}

TEST_F(CliTest, CompileRunMatchesTheReferencePredictions) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  const std::string input = testing::GoldenDir("sgnet_objects_mst_k3") + "/input.npy";
  const Outcome o = Taxel("run " + plan + " " + input + " --json -p " + Path("pred.json"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  auto expected = ReadNpy(testing::GoldenDir("sgnet_objects_mst_k3") + "/expected_output.npy");
  ASSERT_TRUE(expected.ok());
  std::ifstream in(Path("pred.json"));
  const nlohmann::json report = nlohmann::json::parse(in);
  ASSERT_EQ(report["predictions"].size(), 4u);
  for (size_t b = 0; b < 4; ++b) {
    const float* row = expected->data.data() + b * 36;
    const size_t want = std::max_element(row, row + 36) - row;  // first maximum, as taxel documents
    EXPECT_EQ(report["predictions"][b]["predicted"].get<size_t>(), want) << "sample " << b;
    for (size_t c = 0; c < 36; ++c) EXPECT_EQ(report["predictions"][b]["scores"][c].get<float>(), row[c]);
  }
}

TEST_F(CliTest, RunsADirectoryWithAccuracyAndCsv) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  auto batch = ReadNpy(testing::GoldenDir("sgnet_objects_mst_k3") + "/input.npy");
  ASSERT_TRUE(batch.ok());
  auto expected = ReadNpy(testing::GoldenDir("sgnet_objects_mst_k3") + "/expected_output.npy");
  ASSERT_TRUE(expected.ok());
  fs::create_directories(Path("split"));
  const size_t per = 39 * 2 * 250;
  std::vector<size_t> predicted;
  for (size_t b = 0; b < 2; ++b) {
    const float* row = expected->data.data() + b * 36;
    predicted.push_back(std::max_element(row, row + 36) - row);
    // Label each sample with its reference prediction: expected accuracy 100%.
    FloatTensor one{{39, 2, 250}, {batch->data.begin() + b * per, batch->data.begin() + (b + 1) * per}};
    ASSERT_TRUE(WriteNpy(Path("split/sample_" + std::to_string(b) + "_label_" + std::to_string(predicted[b]) + ".npy"), one).ok());
  }
  for (const char* mode : {"batch", "stream"}) {
    const Outcome o = Taxel("run " + plan + " " + Path("split") + " --mode " + mode + " -j 2 -p " + Path("p.csv"));
    ASSERT_EQ(o.exit_code, 0) << o.output;
    EXPECT_NE(o.output.find("accuracy: 100.00% (2/2)"), std::string::npos) << o.output;
    EXPECT_NE(o.output.find("confusion matrix"), std::string::npos);
    std::ifstream csv(Path("p.csv"));
    std::string header, line;
    std::getline(csv, header);
    EXPECT_EQ(header, "file,label,predicted,correct");
    std::getline(csv, line);
    EXPECT_EQ(line, "sample_0_label_" + std::to_string(predicted[0]) + ".npy," + std::to_string(predicted[0]) + "," +
                        std::to_string(predicted[0]) + ",1");
    // The picture beside the CSV: a 36 x 36 grid whose only filled cells are the two predictions.
    std::ifstream svg_file(Path("p.confusion.svg"));
    const std::string svg((std::istreambuf_iterator<char>(svg_file)), std::istreambuf_iterator<char>());
    EXPECT_NE(svg.find("2 samples, accuracy 100.00%"), std::string::npos) << svg.substr(0, 300);
    size_t cells = 0, filled = 0;
    for (size_t at = svg.find("<rect x="); at != std::string::npos; at = svg.find("<rect x=", at + 1)) {
      ++cells;
      filled += svg.compare(svg.find("fill='", at) + 6, 7, "#ffffff") != 0;
    }
    EXPECT_EQ(cells, 36u * 36u);
    EXPECT_EQ(filled, predicted[0] == predicted[1] ? 1u : 2u);
  }
}

TEST_F(CliTest, InspectShowsLayersParametersAndPlanSteps) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  const Outcome p = Taxel("inspect " + plan + " --json");
  ASSERT_EQ(p.exit_code, 0) << p.output;
  const nlohmann::json j = nlohmann::json::parse(p.output);
  EXPECT_EQ(j["version"], 5);
  EXPECT_EQ(j["steps"][0]["in_width"], 78);
  // What each step reads: the model input first, then the step before it (a chain).
  EXPECT_EQ(j["steps"][0]["reads"], nlohmann::json::array({"events"}));
  EXPECT_EQ(j["steps"][1]["reads"], nlohmann::json::array({j["steps"][0]["name"]}));
  // Parameter count of the model, against the weights file itself.
  const Outcome m = Taxel("inspect " + Model() + " --json");
  if (m.exit_code == 0) {  // the model's own weights_file resolves only with ../shared beside the repo
    auto weights = SafetensorsFile::Open(GoldenWeights());
    ASSERT_TRUE(weights.ok());
    uint64_t total = 0;
    for (const std::string& name : weights->names()) total += weights->Get(name)->data.size();
    EXPECT_EQ(nlohmann::json::parse(m.output)["parameters"].get<uint64_t>(), total);
  }
}

// Bytes per sample, worked by hand for the seed plans: the tiny spiking plan's pool+conv reads 10
// input bins of 8 floats (320 B), runs for 4 pooled steps (4 x 396 B of parameters) and writes 4
// steps of 12 floats (192 B); its fc runs 4 times (4 x 104 B). The static plan's first step reads
// 12 floats, writes 8 and its 128 B of parameters once.
TEST_F(CliTest, InspectReportsBytesPerSampleOfEachStep) {
  const std::string corpus = testing::SourceDir() + "/fuzz/corpus/plan/";
  Outcome o = Taxel("inspect " + corpus + "spiking_tiny.plan --json");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  nlohmann::json j = nlohmann::json::parse(o.output);
  const nlohmann::json& conv = j["steps"][0]["bytes_per_sample"];
  EXPECT_EQ(conv["weights"], 4 * 396);
  EXPECT_EQ(conv["activations_read"], 320);
  EXPECT_EQ(conv["activations_written"], 192);
  EXPECT_EQ(j["steps"][2]["bytes_per_sample"]["weights"], 4 * 104);
  EXPECT_EQ(j["steps"][4]["bytes_per_sample"]["activations_written"], 8) << "the rates, once";
  EXPECT_EQ(j["bytes_per_sample"]["weights"], 4 * 396 + 4 * 104);
  o = Taxel("inspect " + corpus + "static_tiny.plan --json");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  j = nlohmann::json::parse(o.output);
  EXPECT_EQ(j["steps"][0]["bytes_per_sample"], (nlohmann::json{{"weights", 128}, {"activations_read", 48},
                                                                {"activations_written", 32}}));
  o = Taxel("inspect " + corpus + "spiking_tiny.plan");
  EXPECT_NE(o.output.find("bytes per sample, one sample at a time: weights 2.0 KiB"), std::string::npos) << o.output;
}

TEST_F(CliTest, BenchWritesLatencyPercentiles) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  const std::string input = testing::GoldenDir("sgnet_objects_mst_k3") + "/input.npy";
  const Outcome o = Taxel("bench " + plan + " " + input + " -n 3 --warmup 1 --json " + Path("b.json"));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  std::ifstream in(Path("b.json"));
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["runs"], 3);
  EXPECT_LE(j["latency"]["p50"].get<double>(), j["latency"]["max"].get<double>());
  EXPECT_GT(j["synaptic_ops_per_sample"]["dense"].get<double>(), j["synaptic_ops_per_sample"]["event_driven"].get<double>());
}

// examples/control_loop.cc, the streaming API as a robot would use it: its final prediction for
// golden sample 0 is the reference's.
TEST_F(CliTest, ControlLoopExamplePredictsTheReferenceClass) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  auto batch = ReadNpy(testing::GoldenDir("sgnet_objects_mst_k3") + "/input.npy");
  auto expected = ReadNpy(testing::GoldenDir("sgnet_objects_mst_k3") + "/expected_output.npy");
  ASSERT_TRUE(batch.ok() && expected.ok());
  const size_t per = 39 * 2 * 250;
  ASSERT_TRUE(WriteNpy(Path("s0.npy"), FloatTensor{{39, 2, 250}, {batch->data.begin(), batch->data.begin() + per}}).ok());
  const size_t want = std::max_element(expected->data.begin(), expected->data.begin() + 36) - expected->data.begin();
  const std::string cmd = std::string(TAXEL_BINARY_DIR) + "/examples/control_loop " + plan + " " + Path("s0.npy");
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  std::array<char, 4096> buf;
  for (size_t n; (n = fread(buf.data(), 1, buf.size(), pipe)) > 0;) output.append(buf.data(), n);
  EXPECT_EQ(pclose(pipe), 0) << output;
  EXPECT_NE(output.find("bin 250: class " + std::to_string(want) + " "), std::string::npos) << output;
}

TEST_F(CliTest, BadInputGivesAClearErrorAndExitOne) {
  // Reference scores are compared for static plans only.
  const std::string tiny = testing::SourceDir() + "/fuzz/corpus/model/spiking_tiny.pbtxt";
  Outcome spiking = Taxel("run " + tiny + " " + Path("nothing.npy") + " --expect " + Path("e.npy"));
  EXPECT_EQ(spiking.exit_code, 1);
  EXPECT_NE(spiking.output.find("--expect: compares a static plan's scores; " + tiny + " is spiking"),
            std::string::npos)
      << spiking.output;

  std::ofstream(Path("bad.pbtxt")) << "ir_version: 1\nlayers { nme: \"x\" }\n";
  Outcome o = Taxel("compile " + Path("bad.pbtxt") + " -o " + Path("bad.plan"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("taxel: error: " + Path("bad.pbtxt") + ": line 2"), std::string::npos) << o.output;
  EXPECT_FALSE(fs::exists(Path("bad.plan")));

  o = Taxel("compile " + Path("missing.pbtxt"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("missing.pbtxt"), std::string::npos) << o.output;

  std::ofstream(Path("newer.pbtxt")) << "ir_version: 7\n";
  o = Taxel("compile " + Path("newer.pbtxt"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("version 7"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("up to version 3"), std::string::npos) << o.output;

  std::ofstream(Path("garbage.plan")) << "not a plan";
  o = Taxel("run " + Path("garbage.plan") + " " + Path("x.npy"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("not a taxel plan"), std::string::npos) << o.output;
}

TEST_F(CliTest, BadSamplesAreRefusedWithoutTouchingOutputs) {
  TAXEL_SKIP_UNLESS_EXISTS(GoldenWeights());
  const std::string plan = CompilePlan();
  ASSERT_TRUE(WriteNpy(Path("short.npy"), FloatTensor{{39, 2, 100}, std::vector<float>(39 * 2 * 100, 0.f)}).ok());
  std::ofstream(Path("p.csv")) << "previous";
  Outcome o = Taxel("run " + plan + " " + Path("short.npy") + " -p " + Path("p.csv"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("expected shape [batch, 39, 2, 250]"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("found [39, 2, 100]"), std::string::npos) << o.output;
  std::ifstream kept(Path("p.csv"));
  std::string content((std::istreambuf_iterator<char>(kept)), {});
  EXPECT_EQ(content, "previous");

  // A truncated sample: the header promises more data than the file holds.
  auto bytes = ReadFileToString(testing::GoldenDir("sgnet_objects_mst_k3") + "/input.npy");
  ASSERT_TRUE(bytes.ok());
  std::ofstream(Path("trunc.npy"), std::ios::binary) << bytes->substr(0, 1000);
  o = Taxel("run " + plan + " " + Path("trunc.npy"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("trunc.npy"), std::string::npos) << o.output;

  // An empty batch.
  ASSERT_TRUE(WriteNpy(Path("empty.npy"), FloatTensor{{0, 39, 2, 250}, {}}).ok());
  o = Taxel("run " + plan + " " + Path("empty.npy"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("expected at least one sample, found shape [0, 39, 2, 250]"), std::string::npos) << o.output;

  // Non-binary values for a binary-spike model.
  ASSERT_TRUE(WriteNpy(Path("real.npy"), FloatTensor{{39, 2, 250}, std::vector<float>(39 * 2 * 250, 0.5f)}).ok());
  o = Taxel("run " + plan + " " + Path("real.npy"));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_NE(o.output.find("binary spikes, found 0.5"), std::string::npos) << o.output;

  // A compile that fails leaves an existing plan as it was.
  const auto before = fs::file_size(plan);
  std::ofstream(Path("bad.pbtxt")) << "ir_version: 1\n";
  EXPECT_EQ(Taxel("compile " + Path("bad.pbtxt") + " -o " + plan).exit_code, 1);
  EXPECT_EQ(fs::file_size(plan), before);
  EXPECT_EQ(Taxel("compile " + Model() + " --weights " + GoldenWeights() + " -o " + Path("no/such/dir/x.plan")).exit_code, 1);
}

// The model's class count, read from its model file (`num_classes: N`), independently of taxel.
size_t NumClassesInModelFile(const std::string& path) {
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("num_classes:", 0) == 0) return std::stoul(line.substr(line.find(':') + 1));
  }
  ADD_FAILURE() << "no num_classes in " << path;
  return 0;
}

// A single sample's confusion matrix has one row and one column per class of the model, not up
// to the largest label seen; a label outside the model's classes is refused, naming the file.
// Uses the trained SGCN in models/ and an all-zero sample, so it needs no reference material.
TEST_F(CliTest, OneSampleConfusionMatrixHasTheModelsClasses) {
  const std::string model = testing::ModelPath("sgcn_objects.pbtxt");
  const size_t classes = NumClassesInModelFile(model);
  ASSERT_EQ(classes, 36u);  // EvTouch-Objects
  const std::string plan = Path("sgcn.plan");
  Outcome o = Taxel("compile " + model + " -o " + plan);
  ASSERT_EQ(o.exit_code, 0) << o.output;
  const FloatTensor zeros{{39, 2, 250}, std::vector<float>(39 * 2 * 250, 0.f)};
  const std::string sample = Path("sample_0_label_20.npy");
  ASSERT_TRUE(WriteNpy(sample, zeros).ok());

  o = Taxel("run " + plan + " " + sample + " --json");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  const nlohmann::json report = nlohmann::json::parse(o.output);
  ASSERT_EQ(report["confusion"].size(), classes);
  for (const auto& row : report["confusion"]) EXPECT_EQ(row.size(), classes);
  uint32_t total = 0, in_row_20 = 0;
  for (size_t r = 0; r < classes; ++r) {
    for (uint32_t v : report["confusion"][r].get<std::vector<uint32_t>>()) {
      total += v;
      if (r == 20) in_row_20 += v;
    }
  }
  EXPECT_EQ(total, 1u);
  EXPECT_EQ(in_row_20, 1u);  // the one sample, in its label's row

  // The printed matrix: a header of column numbers 0..N-1, then one row per class.
  o = Taxel("run " + plan + " " + sample);
  ASSERT_EQ(o.exit_code, 0) << o.output;
  std::istringstream text(o.output.substr(o.output.find("confusion matrix")));
  std::string line;
  std::getline(text, line);  // the title
  std::getline(text, line);  // the column numbers
  std::istringstream header(line);
  std::vector<size_t> columns;
  for (size_t c; header >> c;) columns.push_back(c);
  ASSERT_EQ(columns.size(), classes) << o.output;
  EXPECT_EQ(columns.back(), classes - 1);
  size_t rows = 0;
  while (std::getline(text, line)) {
    std::istringstream row(line);
    size_t r;
    if (!(row >> r) || r != rows) break;
    ++rows;
  }
  EXPECT_EQ(rows, classes) << o.output;

  // Label 36 does not exist in a 36-class model: refused, in a file and in a folder, before
  // anything is written.
  fs::create_directories(Path("split"));
  ASSERT_TRUE(WriteNpy(Path("split/sample_0_label_20.npy"), zeros).ok());
  const std::string bad = Path("split/sample_1_label_36.npy");
  ASSERT_TRUE(WriteNpy(bad, zeros).ok());
  for (const std::string& input : {bad, Path("split")}) {
    o = Taxel("run " + plan + " " + input + " -p " + Path("p.csv"));
    EXPECT_EQ(o.exit_code, 1) << o.output;
    EXPECT_NE(o.output.find(bad + ": expected a label in 0..35 (the model has 36 classes), found 36"), std::string::npos)
        << o.output;
    EXPECT_FALSE(fs::exists(Path("p.csv")));
  }
}

// taxel init fills a defined op's tensors under their PyG keys; the model then compiles and
// inspects with them.
TEST_F(CliTest, InitWritesAChebConvsTensors) {
  const std::string model = Path("cheb.pbtxt");
  ASSERT_TRUE(WriteFileAtomically(model, R"(ir_version: 3
name: "cheb"
num_classes: 6
weights_file: "cheb.safetensors"
sensor { num_taxels: 3 edges { source: [0, 1, 1, 2] target: [1, 0, 2, 1] } }
input { name: "events" taxels: 3 channels: 2 time_bins: 4 kind: BINARY_SPIKES }
layers { name: "cheb" input: "events" cheb_conv { k: 3 in_channels: 2 out_channels: 2
  lins { external { key: "cheb.lins.0.weight" } } lins { external { key: "cheb.lins.1.weight" } }
  lins { external { key: "cheb.lins.2.weight" } } bias { external { key: "cheb.bias" } } } }
layers { name: "spike" input: "cheb" lif { decay: 0.5 threshold: 0.5 reset: TO_ZERO } }
layers { name: "flat" input: "spike" flatten {} }
layers { name: "rate" input: "flat" spike_rate {} }
output: "rate"
)").ok());
  Outcome o = Taxel("init " + model + " --seed 2");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("4 tensors, 14 parameters"), std::string::npos) << o.output;
  auto weights = SafetensorsFile::Open(Path("cheb.safetensors"));
  ASSERT_TRUE(weights.ok()) << weights.status().message();
  for (const char* key : {"cheb.lins.0.weight", "cheb.lins.1.weight", "cheb.lins.2.weight", "cheb.bias"}) {
    EXPECT_TRUE(weights->contains(key)) << key;
  }
  o = Taxel("compile " + model + " -o " + Path("cheb.plan"));
  EXPECT_EQ(o.exit_code, 0) << o.output;
  o = Taxel("inspect " + model + " --json");
  ASSERT_EQ(o.exit_code, 0) << o.output;
  const nlohmann::json facts = nlohmann::json::parse(o.output);
  EXPECT_TRUE(facts["weights_read"].get<bool>());
  EXPECT_EQ(facts["layers"][0]["kind"], "cheb_conv");
  EXPECT_EQ(facts["layers"][0]["parameters"], 14);
}

}  // namespace
}  // namespace taxel
