// The taxel command line on static models (HGCN on the 384-taxel Allegro hand): `taxel init`
// (seeded, reproducible, never overwriting by accident), init -> compile -> inspect -> run end to
// end, the golden HGCN through the CLI (scores against the reference, per-output and exact-match
// accuracy), every propagation form and Theta order giving the same scores, and clear errors
// (exit 1, the file named, nothing written) on bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/temp_dir.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;
using testing::Taxel;

constexpr size_t kTaxels = 384, kChannels = 6, kJoints = 16, kOutputs = 5;

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string Q(const std::string& path) { return "'" + path + "'"; }  // for the shell

// A predictions CSV of `taxel run` on a static plan: the header and its rows, split on commas.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  size_t Column(const std::string& name) const {
    for (size_t c = 0; c < header.size(); ++c) {
      if (header[c] == name) return c;
    }
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
  // <prefix>0..<prefix>{outputs-1} (e.g. score_, predicted_, label_) of every row, [samples][outputs].
  std::vector<float> Numbers(const std::string& prefix, size_t outputs) const {
    std::vector<float> out;
    for (const auto& row : rows) {
      for (size_t o = 0; o < outputs; ++o) out.push_back(std::stof(row.at(Column(prefix + std::to_string(o)))));
    }
    return out;
  }
};

Csv ParseCsv(const std::string& path) {
  Csv csv;
  std::istringstream in(Read(path));
  std::string line;
  auto split = [](const std::string& text) {
    std::vector<std::string> cells;
    std::stringstream s(text);
    for (std::string cell; std::getline(s, cell, ',');) cells.push_back(cell);
    return cells;
  };
  if (std::getline(in, line)) csv.header = split(line);
  while (std::getline(in, line)) {
    if (!line.empty()) csv.rows.push_back(split(line));
  }
  return csv;
}

class StaticCliTest : public ::testing::Test {
 protected:
  std::string Path(const std::string& name) const { return dir_.file(name); }
  static std::string Model() { return testing::ModelPath("hgcn_A_tacpos.pbtxt"); }
  static std::string Golden(const std::string& file) { return testing::GoldenDir("hgcn_22patches") + "/" + file; }

  // `taxel init` of hgcn_A_tacpos into a temp file.
  std::string InitWeights(uint64_t seed, const std::string& name) {
    const std::string path = Path(name);
    const Outcome o = Taxel("init " + Q(Model()) + " --seed " + std::to_string(seed) + " -o " + Q(path));
    EXPECT_EQ(o.exit_code, 0) << o.output;
    return path;
  }
  // Compiles hgcn_A_tacpos with `weights` into a temp plan.
  std::string Compile(const std::string& weights, const std::string& name, const std::string& extra = "") {
    const std::string plan = Path(name);
    const Outcome o = Taxel("compile " + Q(Model()) + " --weights " + Q(weights) + " -o " + Q(plan) + " " + extra);
    EXPECT_EQ(o.exit_code, 0) << o.output;
    EXPECT_NE(o.output.find("wrote " + plan), std::string::npos) << o.output;
    return plan;
  }
  // Random features [batch, 384, 6] in [0, 2) and joints [batch, 16] in [-1, 1), as the golden case draws them.
  void WriteInputs(size_t batch, const std::string& x, const std::string& joints) {
    std::mt19937 rng(12345);
    std::uniform_real_distribution<float> features(0.f, 2.f), angles(-1.f, 1.f);
    FloatTensor tx{{static_cast<int64_t>(batch), kTaxels, kChannels}, std::vector<float>(batch * kTaxels * kChannels)};
    FloatTensor tj{{static_cast<int64_t>(batch), kJoints}, std::vector<float>(batch * kJoints)};
    for (float& v : tx.data) v = features(rng);
    for (float& v : tj.data) v = angles(rng);
    ASSERT_TRUE(WriteNpy(x, tx).ok());
    ASSERT_TRUE(WriteNpy(joints, tj).ok());
  }
  // `run PLAN x joints -p csv --json`: the parsed JSON summary and the CSV.
  nlohmann::json RunToCsv(const std::string& plan, const std::string& x, const std::string& joints,
                          const std::string& csv, const std::string& extra = "") {
    const Outcome o = Taxel("run " + Q(plan) + " " + Q(x) + " " + Q(joints) + " -p " + Q(csv) + " --json " + extra);
    EXPECT_EQ(o.exit_code, 0) << o.output;
    if (o.exit_code != 0) return {};
    return nlohmann::json::parse(o.output);
  }

  testing::TempDir dir_;
};

// 1. `taxel init`: the same seed twice gives byte-identical files, another seed a different one;
// an existing file is refused (exit 1, file untouched) unless --force.
TEST_F(StaticCliTest, InitIsSeededAndNeverOverwritesWithoutForce) {
  const Outcome a = Taxel("init " + Q(Model()) + " --seed 7 -o " + Q(Path("a.safetensors")));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  // hgcn_A_tacpos: 5 hypergraph convs and 4 linears, each a weight and a bias.
  EXPECT_NE(a.output.find(Path("a.safetensors") + ": 18 tensors, "), std::string::npos) << a.output;
  EXPECT_NE(a.output.find("seed 7"), std::string::npos) << a.output;
  InitWeights(7, "b.safetensors");
  InitWeights(8, "c.safetensors");
  const std::string bytes_a = Read(Path("a.safetensors")), bytes_c = Read(Path("c.safetensors"));
  ASSERT_FALSE(bytes_a.empty());
  EXPECT_TRUE(bytes_a == Read(Path("b.safetensors"))) << "seed 7 twice gave different files";
  EXPECT_EQ(bytes_a.size(), bytes_c.size());  // same tensors and shapes...
  EXPECT_FALSE(bytes_a == bytes_c) << "seeds 7 and 8 gave the same file";  // ...other values

  // Every tensor the model names, with its shape ([out, in] for weights).
  auto file = SafetensorsFile::Open(Path("a.safetensors"));
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_EQ(file->names().size(), 18u);
  auto w1 = file->Get("hconv1.weight");
  ASSERT_TRUE(w1.ok()) << w1.status().message();
  EXPECT_EQ(w1->shape, (std::vector<int64_t>{14, 6}));
  auto fc1 = file->Get("fc1.weight");
  ASSERT_TRUE(fc1.ok()) << fc1.status().message();
  EXPECT_EQ(fc1->shape, (std::vector<int64_t>{1536, 2704}));
  auto b4 = file->Get("fc4.bias");
  ASSERT_TRUE(b4.ok()) << b4.status().message();
  EXPECT_EQ(b4->shape, (std::vector<int64_t>{5}));

  // No --force: refused, file unchanged.
  const Outcome again = Taxel("init " + Q(Model()) + " --seed 8 -o " + Q(Path("a.safetensors")));
  EXPECT_EQ(again.exit_code, 1) << again.output;
  EXPECT_NE(again.output.find("taxel: error: " + Path("a.safetensors") + ": exists"), std::string::npos)
      << again.output;
  EXPECT_NE(again.output.find("--force"), std::string::npos) << again.output;
  EXPECT_TRUE(Read(Path("a.safetensors")) == bytes_a) << "a refused init changed the file";

  // --force replaces it with exactly what seed 8 gives.
  const Outcome forced = Taxel("init " + Q(Model()) + " --seed 8 -o " + Q(Path("a.safetensors")) + " --force");
  EXPECT_EQ(forced.exit_code, 0) << forced.output;
  EXPECT_TRUE(Read(Path("a.safetensors")) == bytes_c) << "--force did not write seed 8's weights";
}

// 1. init -> inspect -> compile -> run, with the model copied to a temp folder so that init writes
// the weights file the model names (beside it) and compile and run find it without --weights.
TEST_F(StaticCliTest, InitCompileRunEndToEnd) {
  fs::copy_file(Model(), Path("hgcn_A_tacpos.pbtxt"));
  fs::copy_file(testing::ModelPath("allegro_hand_uskin.sensor.pbtxt"), Path("allegro_hand_uskin.sensor.pbtxt"));
  const std::string model = Path("hgcn_A_tacpos.pbtxt");

  // Before init the model's weights are missing: inspect describes the architecture and says
  // which file it did not read (its counts are checked against init's below).
  const Outcome missing = Taxel("inspect " + Q(model) + " --json");
  ASSERT_EQ(missing.exit_code, 0) << missing.output;
  const nlohmann::json architecture = nlohmann::json::parse(missing.output);
  EXPECT_FALSE(architecture["weights_read"].get<bool>());
  EXPECT_NE(architecture["weights_not_read"].get<std::string>().find(Path("hgcn_A_tacpos.safetensors")),
            std::string::npos)
      << missing.output;
  const Outcome missing_text = Taxel("inspect " + Q(model));
  EXPECT_NE(missing_text.output.find("weights: not read ("), std::string::npos) << missing_text.output;

  const Outcome init = Taxel("init " + Q(model) + " --seed 3");
  ASSERT_EQ(init.exit_code, 0) << init.output;
  ASSERT_TRUE(fs::exists(Path("hgcn_A_tacpos.safetensors"))) << init.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(init.output, m, std::regex("18 tensors, ([0-9]+) parameters"))) << init.output;
  const uint64_t parameters = std::stoull(m[1].str());
  // 5 hypergraph convs (6-14-28-56, 28-112, 28-112) and fc 2704-1536-768-384-192-96-48-5.
  const uint64_t want = (6 * 14 + 14) + (14 * 28 + 28) + (28 * 56 + 56) + 2 * (28 * 112 + 112) +
                        (2704 * 1536 + 1536) + (768 * 384 + 384) + (192 * 96 + 96) + (48 * 5 + 5);
  EXPECT_EQ(parameters, want);

  const Outcome inspect = Taxel("inspect " + Q(model) + " --json");
  ASSERT_EQ(inspect.exit_code, 0) << inspect.output;
  const nlohmann::json facts = nlohmann::json::parse(inspect.output);
  EXPECT_EQ(facts["parameters"].get<uint64_t>(), parameters);
  EXPECT_TRUE(facts["weights_read"].get<bool>());
  EXPECT_EQ(architecture["parameters"].get<uint64_t>(), parameters);
  EXPECT_EQ(architecture["layers"], facts["layers"]);
  EXPECT_EQ(facts["taxels"], 384);
  EXPECT_EQ(facts["layers"].back()["output"], "[5]");
  // The text form also shows the compiler's operator choices with their costs.
  const Outcome text = Taxel("inspect " + Q(model));
  ASSERT_EQ(text.exit_code, 0) << text.output;
  for (const char* part : {"static model; sensor: 384 taxels", "input 'joints': [16]",
                           "choose_propagation: hconv4: factored (cost)", "G nonzeros 6912, factors 768"}) {
    EXPECT_NE(text.output.find(part), std::string::npos) << part << " in: " << text.output;
  }

  const Outcome compiled = Taxel("compile " + Q(model));
  ASSERT_EQ(compiled.exit_code, 0) << compiled.output;
  const std::string plan = Path("hgcn_A_tacpos.plan");
  ASSERT_TRUE(fs::exists(plan)) << compiled.output;

  const Outcome plan_text = Taxel("inspect " + Q(plan));
  ASSERT_EQ(plan_text.exit_code, 0) << plan_text.output;
  EXPECT_NE(plan_text.output.find("static"), std::string::npos) << plan_text.output;
  EXPECT_NE(plan_text.output.find("input 'x': 384 taxels x 6 channels"), std::string::npos) << plan_text.output;
  EXPECT_NE(plan_text.output.find("input 'joints': 16 features"), std::string::npos) << plan_text.output;

  WriteInputs(3, Path("x.npy"), Path("joints.npy"));
  const nlohmann::json report = RunToCsv(plan, Path("x.npy"), Path("joints.npy"), Path("p.csv"));
  EXPECT_EQ(report["model"], "hgcn_A_tacpos");
  EXPECT_EQ(report["samples"], 3);
  EXPECT_FALSE(report.contains("exact_match_accuracy_percent"));  // no labels, no accuracy
  const Csv csv = ParseCsv(Path("p.csv"));
  ASSERT_EQ(csv.rows.size(), 3u);
  ASSERT_EQ(csv.header.size(), 1 + 2 * kOutputs);
  EXPECT_EQ(csv.header[0], "sample");
  const std::vector<float> scores = csv.Numbers("score_", kOutputs);
  const std::vector<float> predicted = csv.Numbers("predicted_", kOutputs);
  for (size_t i = 0; i < scores.size(); ++i) {
    EXPECT_GT(scores[i], 0.f) << i;  // sigmoid outputs
    EXPECT_LT(scores[i], 1.f) << i;
    EXPECT_EQ(predicted[i], scores[i] > 0.5f ? 1.f : 0.f) << i;
  }

  // The model file run directly (compiled in memory) gives the same file byte for byte.
  const Outcome direct = Taxel("run " + Q(model) + " " + Q(Path("x.npy")) + " " + Q(Path("joints.npy")) + " -p " +
                               Q(Path("direct.csv")));
  ASSERT_EQ(direct.exit_code, 0) << direct.output;
  EXPECT_NE(direct.output.find("predictions written to " + Path("direct.csv")), std::string::npos) << direct.output;
  EXPECT_EQ(Read(Path("direct.csv")), Read(Path("p.csv")));

  // Other weights, other scores.
  const std::string other = InitWeights(4, "other.safetensors");
  const Outcome o = Taxel("run " + Q(model) + " " + Q(Path("x.npy")) + " " + Q(Path("joints.npy")) + " --weights " +
                          Q(other) + " -p " + Q(Path("other.csv")));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(ParseCsv(Path("other.csv")).Numbers("score_", kOutputs), scores);
}

// 2. The golden HGCN through compile -v, inspect and run: scores within 1e-5 of the reference.
TEST_F(StaticCliTest, GoldenHgcnCompileInspectRunMatchesTheReference) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden("weights.safetensors.gz"));
  const std::string plan = Path("golden.plan");
  const Outcome c = Taxel("compile " + Q(Model()) + " --weights " + Q(Golden("weights.safetensors.gz")) + " -o " +
                          Q(plan) + " -v");
  ASSERT_EQ(c.exit_code, 0) << c.output;
  // Hypergraph A: 22 disjoint hyperedges over 384 taxels (4 of 24, 18 of 16): H has 384 nonzeros,
  // G = sum of blocks 4*24^2 + 18*16^2 = 6912; the factored form (H and H^T) wins on cost.
  for (const char* layer : {"hconv1", "hconv2", "hconv3", "hconv4", "hconv5"}) {
    EXPECT_NE(c.output.find(std::string("choose_propagation: ") + layer + ": factored (cost)"), std::string::npos)
        << layer << "\n" << c.output;
  }
  EXPECT_NE(c.output.find("G nonzeros 6912, factors 768"), std::string::npos) << c.output;
  EXPECT_NE(c.output.find("wrote " + plan + " (10 steps)"), std::string::npos) << c.output;

  const Outcome i = Taxel("inspect " + Q(plan) + " --json");
  ASSERT_EQ(i.exit_code, 0) << i.output;
  const nlohmann::json j = nlohmann::json::parse(i.output);
  EXPECT_EQ(j["version"], 5);
  EXPECT_EQ(j["model"], "hgcn_A_tacpos");
  ASSERT_EQ(j["steps"].size(), 10u) << j.dump(1);
  for (size_t s = 0; s < 5; ++s) {
    EXPECT_EQ(j["steps"][s]["op"], "static_graph_conv") << s;
    EXPECT_NE(j["steps"][s]["detail"].get<std::string>().find("factored (768 nz)"), std::string::npos) << s;
  }
  EXPECT_EQ(j["steps"][0]["name"], "hconv1");
  EXPECT_EQ(j["steps"][0]["in_width"], 384 * 6);
  EXPECT_EQ(j["steps"][0]["out_width"], 384 * 14);
  EXPECT_EQ(j["steps"][9]["name"], "fc4");
  EXPECT_EQ(j["steps"][9]["op"], "fully_connected");
  EXPECT_EQ(j["steps"][9]["out_width"], 5);
  EXPECT_NE(j["steps"][9]["detail"].get<std::string>().find("sigmoid"), std::string::npos);

  auto expected = ReadNpy(Golden("expected_output.npy"));
  ASSERT_TRUE(expected.ok()) << expected.status().message();
  ASSERT_EQ(expected->shape, (std::vector<int64_t>{4, 5}));
  const nlohmann::json report = RunToCsv(plan, Golden("input_x.npy"), Golden("input_joints.npy"), Path("preds.csv"));
  EXPECT_EQ(report["model"], "hgcn_A_tacpos");
  EXPECT_EQ(report["samples"], 4);
  EXPECT_EQ(report["threads"], 1);
  const Csv csv = ParseCsv(Path("preds.csv"));
  ASSERT_EQ(csv.rows.size(), 4u);
  const std::vector<float> scores = csv.Numbers("score_", kOutputs);
  const std::vector<float> predicted = csv.Numbers("predicted_", kOutputs);
  ASSERT_EQ(scores.size(), expected->data.size());
  for (size_t k = 0; k < scores.size(); ++k) {
    EXPECT_NEAR(scores[k], expected->data[k], 1e-5) << "sample " << k / 5 << ", output " << k % 5;
    EXPECT_EQ(predicted[k], expected->data[k] > 0.5f ? 1.f : 0.f) << "sample " << k / 5 << ", output " << k % 5;
  }
}

// --expect: the golden scores match within the default tolerance; one score moved by 1e-3 fails
// naming the sample and output; a wrong shape and a spiking plan are refused.
TEST_F(StaticCliTest, ExpectComparesScoresWithAReference) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden("weights.safetensors.gz"));
  const std::string plan = Path("golden.plan");
  ASSERT_EQ(Taxel("compile " + Q(Model()) + " --weights " + Q(Golden("weights.safetensors.gz")) + " -o " + Q(plan)).exit_code, 0);
  const std::string run = "run " + Q(plan) + " " + Q(Golden("input_x.npy")) + " " + Q(Golden("input_joints.npy"));
  Outcome o = Taxel(run + " --expect " + Q(Golden("expected_output.npy")));
  EXPECT_EQ(o.exit_code, 0) << o.output;
  EXPECT_NE(o.output.find("scores match"), std::string::npos) << o.output;

  auto expected = ReadNpy(Golden("expected_output.npy"));
  ASSERT_TRUE(expected.ok());
  FloatTensor moved = *expected;
  moved.data[2 * 5 + 3] += 1e-3f;
  ASSERT_TRUE(WriteNpy(Path("moved.npy"), moved).ok());
  o = Taxel(run + " --expect " + Q(Path("moved.npy")) + " --json");
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("scores differ from the reference at sample 2, output 3"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("\"max_abs_score_difference\""), std::string::npos) << "the report is still printed";
  // A NaN anywhere fails, even with every later score matching (and nothing is written first).
  FloatTensor nan = *expected;
  nan.data[0] = std::nanf("");
  ASSERT_TRUE(WriteNpy(Path("nan.npy"), nan).ok());
  o = Taxel(run + " --expect " + Q(Path("nan.npy")));
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("scores differ from the reference at sample 0, output 0"), std::string::npos) << o.output;
  FloatTensor wrong{{4, 4}, std::vector<float>(16, 0.5f)};
  ASSERT_TRUE(WriteNpy(Path("wrong.npy"), wrong).ok());
  o = Taxel(run + " --expect " + Q(Path("wrong.npy")) + " -p " + Q(Path("never.csv")));
  EXPECT_EQ(o.exit_code, 1);
  EXPECT_FALSE(fs::exists(Path("never.csv"))) << "a bad reference is refused before anything is written";
  EXPECT_NE(o.output.find("expected reference scores of shape [4, 5] (samples, outputs), found [4, 4]"),
            std::string::npos)
      << o.output;
}

// 2. Labels from the reference's own decisions: 100% exact match and per output; one label flipped
// (sample 1, output 4): 3 of 4 samples exactly right (75%), output 4 right on 3 of 4 (75%).
TEST_F(StaticCliTest, GoldenLabelsGiveExactMatchAndPerOutputAccuracy) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden("weights.safetensors.gz"));
  const std::string plan = Path("golden.plan");
  const Outcome c = Taxel("compile " + Q(Model()) + " --weights " + Q(Golden("weights.safetensors.gz")) + " -o " +
                          Q(plan));
  ASSERT_EQ(c.exit_code, 0) << c.output;
  auto expected = ReadNpy(Golden("expected_output.npy"));
  ASSERT_TRUE(expected.ok()) << expected.status().message();
  FloatTensor labels{expected->shape, {}};
  for (float v : expected->data) {
    ASSERT_GT(std::fabs(v - 0.5f), 1e-4f) << "a reference score too close to 0.5 to label by";
    labels.data.push_back(v > 0.5f ? 1.f : 0.f);
  }
  ASSERT_TRUE(WriteNpy(Path("labels.npy"), labels).ok());

  nlohmann::json r = RunToCsv(plan, Golden("input_x.npy"), Golden("input_joints.npy"), Path("p.csv"),
                              "--labels " + Q(Path("labels.npy")));
  EXPECT_EQ(r["exact_match_accuracy_percent"].get<double>(), 100.0) << r.dump(1);
  ASSERT_EQ(r["per_output_accuracy_percent"].size(), kOutputs) << r.dump(1);
  for (size_t o = 0; o < kOutputs; ++o) EXPECT_EQ(r["per_output_accuracy_percent"][o].get<double>(), 100.0) << o;
  // The CSV carries the labels after the predictions.
  const Csv csv = ParseCsv(Path("p.csv"));
  ASSERT_EQ(csv.header.size(), 1 + 3 * kOutputs);
  EXPECT_EQ(csv.header.back(), "label_4");
  EXPECT_EQ(csv.Numbers("label_", kOutputs), labels.data);

  const size_t flip = 1 * kOutputs + 4;
  labels.data[flip] = 1.f - labels.data[flip];
  ASSERT_TRUE(WriteNpy(Path("flipped.npy"), labels).ok());
  r = RunToCsv(plan, Golden("input_x.npy"), Golden("input_joints.npy"), Path("p.csv"),
               "--labels " + Q(Path("flipped.npy")));
  EXPECT_EQ(r["exact_match_accuracy_percent"].get<double>(), 75.0) << r.dump(1);
  ASSERT_EQ(r["per_output_accuracy_percent"].size(), kOutputs) << r.dump(1);
  for (size_t o = 0; o < kOutputs; ++o) {
    EXPECT_EQ(r["per_output_accuracy_percent"][o].get<double>(), o == 4 ? 75.0 : 100.0) << o;
  }
  // The same in the text summary.
  const Outcome text = Taxel("run " + Q(plan) + " " + Q(Golden("input_x.npy")) + " " + Q(Golden("input_joints.npy")) +
                             " --labels " + Q(Path("flipped.npy")));
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("0: 100.00% 1: 100.00% 2: 100.00% 3: 100.00% 4: 75.00%"), std::string::npos)
      << text.output;
  EXPECT_NE(text.output.find("exact-match accuracy (every output right): 75.00% (3/4)"), std::string::npos)
      << text.output;
}

// 3. Every propagation form, both Theta orders and no epilogue fusion give the reference's scores.
TEST_F(StaticCliTest, EveryPropagationFormAndThetaOrderGivesTheSameScores) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden("weights.safetensors.gz"));
  auto expected = ReadNpy(Golden("expected_output.npy"));
  ASSERT_TRUE(expected.ok()) << expected.status().message();
  // Nonzeros inspect reports per form: H and H^T (768), G (6912), dense 384 x 384.
  const std::map<std::string, std::string> nonzeros = {
      {"factored", "factored (768 nz)"}, {"sparse", "sparse (6912 nz)"}, {"dense", "dense (147456 nz)"}};
  std::vector<float> first;
  int runs = 0;
  for (const std::string form : {"auto", "factored", "sparse", "dense"}) {
    for (const std::string theta : {"auto", "first", "after"}) {
      for (const bool fuse : {true, false}) {
        if (!fuse && (form != "auto" || theta != "auto")) continue;  // one unfused compile
        SCOPED_TRACE("--propagation " + form + " --theta " + theta + (fuse ? "" : " --no-fuse-epilogue"));
        const std::string name = form + "_" + theta + (fuse ? "" : "_unfused");
        const std::string plan = Path(name + ".plan");
        const Outcome c = Taxel("compile " + Q(Model()) + " --weights " + Q(Golden("weights.safetensors.gz")) +
                                " -o " + Q(plan) + " -v --propagation " + form + " --theta " + theta +
                                (fuse ? "" : " --no-fuse-epilogue"));
        ASSERT_EQ(c.exit_code, 0) << c.output;
        const std::string shown = form == "auto" ? "factored (cost)" : form + " (forced)";
        EXPECT_NE(c.output.find("choose_propagation: hconv3: " + shown), std::string::npos) << c.output;
        if (theta != "auto") {
          EXPECT_NE(c.output.find(std::string("Theta ") + theta), std::string::npos) << c.output;
        }
        EXPECT_EQ(c.output.find("fuse_epilogue:") == std::string::npos, !fuse) << c.output;

        const Outcome i = Taxel("inspect " + Q(plan) + " --json");
        ASSERT_EQ(i.exit_code, 0) << i.output;
        const nlohmann::json steps = nlohmann::json::parse(i.output)["steps"];
        EXPECT_EQ(steps.size() > 10, !fuse) << steps.dump(1);
        const std::string detail = steps[0]["detail"];
        EXPECT_NE(detail.find(nonzeros.at(form == "auto" ? "factored" : form)), std::string::npos) << detail;
        if (theta != "auto") {
          EXPECT_NE(detail.find("Theta " + theta), std::string::npos) << detail;
        }

        RunToCsv(plan, Golden("input_x.npy"), Golden("input_joints.npy"), Path(name + ".csv"));
        const std::vector<float> scores = ParseCsv(Path(name + ".csv")).Numbers("score_", kOutputs);
        ASSERT_EQ(scores.size(), expected->data.size());
        if (first.empty()) first = scores;
        for (size_t k = 0; k < scores.size(); ++k) {
          EXPECT_NEAR(scores[k], expected->data[k], 1e-5) << k;
          EXPECT_NEAR(scores[k], first[k], 1e-5) << k;
        }
        ++runs;
      }
    }
  }
  EXPECT_EQ(runs, 13);
}

// 4. Bad input: exit 1, the file and what was expected/found named, no predictions file written.
TEST_F(StaticCliTest, BadInputsAreRefusedWithoutWritingPredictions) {
  const std::string plan = Compile(InitWeights(1, "w.safetensors"), "hgcn.plan");
  const std::string x = Path("x.npy"), joints = Path("joints.npy"), preds = Path("preds.csv");
  WriteInputs(2, x, joints);
  auto refused = [&](const std::string& args, const std::vector<std::string>& wanted) {
    SCOPED_TRACE(args);
    const Outcome o = Taxel(args + " -p " + Q(preds));
    EXPECT_EQ(o.exit_code, 1) << o.output;
    EXPECT_NE(o.output.find("taxel: error: "), std::string::npos) << o.output;
    for (const std::string& w : wanted) EXPECT_NE(o.output.find(w), std::string::npos) << "missing: " << w << "\n" << o.output;
    EXPECT_FALSE(fs::exists(preds)) << o.output;
    fs::remove(preds);
  };
  // Sanity: the same plan and inputs do run.
  ASSERT_EQ(Taxel("run " + Q(plan) + " " + Q(x) + " " + Q(joints)).exit_code, 0);

  // Inputs swapped: joints where the features go.
  refused("run " + Q(plan) + " " + Q(joints) + " " + Q(x),
          {joints + ": input 'x': expected shape [batch, 384, 6] (batch, taxels, channels), found [2, 16]"});
  // Features twice: the second file is named, as joints.
  refused("run " + Q(plan) + " " + Q(x) + " " + Q(x),
          {x + ": input 'joints': expected shape [batch, 16] (batch, features), found [2, 384, 6]"});
  // Wrong number of inputs.
  refused("run " + Q(plan) + " " + Q(x), {"expected 2 .npy files ('x', 'joints', in that order) or one frames folder, found 1"});
  refused("run " + Q(plan) + " " + Q(x) + " " + Q(joints) + " " + Q(joints),
          {"expected 2 .npy files ('x', 'joints', in that order) or one frames folder, found 3"});

  // Labels of the wrong shape: 4 outputs instead of 5, or 3 samples instead of 2.
  ASSERT_TRUE(WriteNpy(Path("labels4.npy"), FloatTensor{{2, 4}, std::vector<float>(8, 1.f)}).ok());
  refused("run " + Q(plan) + " " + Q(x) + " " + Q(joints) + " --labels " + Q(Path("labels4.npy")),
          {Path("labels4.npy") + ": expected labels of shape [2, 5] (samples, outputs), found [2, 4]"});
  ASSERT_TRUE(WriteNpy(Path("labels3.npy"), FloatTensor{{3, 5}, std::vector<float>(15, 0.f)}).ok());
  refused("run " + Q(plan) + " " + Q(x) + " " + Q(joints) + " --labels " + Q(Path("labels3.npy")),
          {Path("labels3.npy") + ": expected labels of shape [2, 5] (samples, outputs), found [3, 5]"});
  // A non-binary label, at sample 1, output 3.
  FloatTensor soft{{2, 5}, std::vector<float>(10, 0.f)};
  soft.data[1 * 5 + 3] = 0.5f;
  ASSERT_TRUE(WriteNpy(Path("soft.npy"), soft).ok());
  refused("run " + Q(plan) + " " + Q(x) + " " + Q(joints) + " --labels " + Q(Path("soft.npy")),
          {Path("soft.npy") + ": expected 0 or 1, found 0.5", "at sample 1, output 3"});

  // A NaN in the features, at sample 1, taxel 2, channel 3.
  auto features = ReadNpy(x);
  ASSERT_TRUE(features.ok()) << features.status().message();
  features->data[1 * kTaxels * kChannels + 2 * kChannels + 3] = std::numeric_limits<float>::quiet_NaN();
  ASSERT_TRUE(WriteNpy(Path("nan.npy"), *features).ok());
  refused("run " + Q(plan) + " " + Q(Path("nan.npy")) + " " + Q(joints),
          {Path("nan.npy") + ": input 'x': expected finite values, found nan at sample 1, taxel 2, channel 3"});

  // A spiking plan (TactileSGNet with its committed weights) given two inputs, or --labels.
  const std::string spiking = Path("sgnet.plan");
  const Outcome s = Taxel("compile " + Q(testing::ModelPath("tactile_sgnet_objects.pbtxt")) + " -o " + Q(spiking));
  ASSERT_EQ(s.exit_code, 0) << s.output;
  ASSERT_TRUE(WriteNpy(Path("spikes.npy"), FloatTensor{{39, 2, 250}, std::vector<float>(39 * 2 * 250, 0.f)}).ok());
  ASSERT_EQ(Taxel("run " + Q(spiking) + " " + Q(Path("spikes.npy"))).exit_code, 0);
  refused("run " + Q(spiking) + " " + Q(x) + " " + Q(joints),
          {spiking + ": a spiking model takes one input", "found 2 inputs"});
  refused("run " + Q(spiking) + " " + Q(Path("spikes.npy")) + " --labels " + Q(Path("soft.npy")),
          {spiking + ": a spiking model takes one input", "--labels"});
}

// When the second input's batch differs from the first's, the error names the second input's
// file (the executor's message names both inputs; the file is the one it starts with).
TEST_F(StaticCliTest, BatchMismatchNamesTheMismatchedFile) {
  const std::string plan = Compile(InitWeights(1, "w.safetensors"), "hgcn.plan");
  const std::string x = Path("x.npy"), joints = Path("joints.npy");
  WriteInputs(2, x, joints);
  ASSERT_TRUE(WriteNpy(Path("joints3.npy"), FloatTensor{{3, 16}, std::vector<float>(48, 0.f)}).ok());
  const Outcome o = Taxel("run " + Q(plan) + " " + Q(x) + " " + Q(Path("joints3.npy")) + " -p " + Q(Path("p.csv")));
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find(Path("joints3.npy") + ": input 'joints': expected a batch of 2 (as input 'x'), found 3"),
            std::string::npos)
      << o.output;
  EXPECT_FALSE(fs::exists(Path("p.csv")));
}

// Sizes are bounded before anything is drawn: a layer declaring 2^20 x 2^20 weights (4 TiB) is
// refused with a clear error and no file, not an out-of-memory abort.
TEST_F(StaticCliTest, InitRefusesAbsurdSizesBeforeDrawing) {
  const std::string model = Path("absurd.pbtxt");
  ASSERT_TRUE(WriteFileAtomically(model,
                                  "ir_version: 2 name: \"absurd\" execution: STATIC weights_file: \"w.safetensors\"\n"
                                  "sensor { name: \"s\" num_taxels: 1 }\n"
                                  "inputs { name: \"v\" features: 1048576 kind: REAL_VALUES }\n"
                                  "layers { name: \"fc\" input: \"v\" linear { in_features: 1048576 out_features: 1048576"
                                  " weight { external { key: \"fc.weight\" } } } }\n")
                  .ok());
  const Outcome o = Taxel("init " + Q(model) + " --seed 0");
  EXPECT_EQ(o.exit_code, 1) << o.output;
  EXPECT_NE(o.output.find("expected at most 2147483648 weights to draw, found layers declaring 1099512676352"),
            std::string::npos)
      << o.output;
  EXPECT_FALSE(std::filesystem::exists(Path("w.safetensors")));
}

}  // namespace
}  // namespace taxel
