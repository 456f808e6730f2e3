// The training network's forward pass against the PyTorch golden cases: the same spike counts
// in every layer and the same first-step membranes, from the shipped model files with the golden
// weights. Optionally, gradients against a PyTorch autograd dump (bench/pytorch_training_reference.py
// --dump-gradients DIR, then TAXEL_TORCH_GRADIENTS=DIR).
#include <cmath>
#include <cstdlib>

#include "ir/model_import.h"
#include "tests/golden_case.h"
#include "tests/train/train_test_util.h"

namespace taxel {
namespace {

using testing::GoldenCase;
using testing::MustGet;

ir::Model GoldenModel(const GoldenCase& c) {
  ir::ImportOptions options;
  options.weights_file_override = testing::GoldenDir(c.name) + "/weights.safetensors";
  return testing::Must(ir::ImportModelFile(testing::ModelPath(c.model_file), options), "import");
}

// Spike counts per [sample][neuron] of a LIF layer's output rows.
std::vector<float> SpikeCounts(const train::Activation& spikes) {
  std::vector<float> counts(size_t{spikes.batch} * spikes.width, 0.f);
  for (uint32_t b = 0; b < spikes.batch; ++b) {
    for (uint32_t t = 0; t < spikes.steps; ++t) {
      const float* row = spikes.row(size_t{b} * spikes.steps + t);
      for (uint32_t i = 0; i < spikes.width; ++i) counts[size_t{b} * spikes.width + i] += row[i];
    }
  }
  return counts;
}

std::vector<float> FirstStep(const train::Activation& values) {
  std::vector<float> first;
  for (uint32_t b = 0; b < values.batch; ++b) {
    const float* row = values.row(size_t{b} * values.steps);
    first.insert(first.end(), row, row + values.width);
  }
  return first;
}

void CheckForwardAgainstGolden(const GoldenCase& c, train::Mode mode) {
  const std::string dir = testing::GoldenDir(c.name);
  auto expected = SafetensorsFile::Open(dir + "/expected.safetensors");
  ASSERT_TRUE(expected.ok()) << expected.status().message();
  auto input = ReadNpy(dir + "/input.npy");
  ASSERT_TRUE(input.ok()) << input.status().message();
  auto net = testing::MustBuild(GoldenModel(c));
  const train::Activation& rates = net->Forward(input->data.data(), static_cast<uint32_t>(input->shape[0]), mode);

  const std::pair<const char*, const char*> layers[] = {
      {"c1", "spike1"}, {"h1", "spike2"}, {"h2", "spike3"}, {"h3", "spike4"}};
  for (auto [prefix, lif] : layers) {
    const FloatTensor want_counts = MustGet(*expected, std::string(prefix) + "_spike_count");
    const std::vector<float> counts = SpikeCounts(*net->output_of(lif));
    ASSERT_EQ(counts.size(), want_counts.data.size()) << prefix;
    size_t differing = 0;
    for (size_t i = 0; i < counts.size(); ++i) differing += counts[i] != want_counts.data[i];
    EXPECT_EQ(differing, 0u) << prefix << ": neurons whose spike count differs from the reference";
    // Membranes start at 0, so the first membrane is the first input current.
    const FloatTensor want_mem = MustGet(*expected, std::string(prefix) + "_mem_t0");
    const std::vector<float> mem = FirstStep(*net->input_of(lif));
    ASSERT_EQ(mem.size(), want_mem.data.size()) << prefix;
    double worst = 0;
    for (size_t i = 0; i < mem.size(); ++i) worst = std::max(worst, double{std::fabs(mem[i] - want_mem.data[i])});
    EXPECT_LE(worst, 1e-5) << prefix << "_mem_t0";
  }
  const FloatTensor output = MustGet(*expected, "output");
  ASSERT_EQ(rates.values.size(), output.data.size());
  for (size_t i = 0; i < output.data.size(); ++i) EXPECT_EQ(rates.values[i], output.data[i]) << "output " << i;
}

TEST(GoldenTraining, TactileSgnetTrainingForwardMatchesReference) {
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(testing::kSgnetObjects.name));
  // No batch norm: the training forward is the reference's forward.
  CheckForwardAgainstGolden(testing::kSgnetObjects, train::Mode::kTrain);
}

TEST(GoldenTraining, SgcnEvaluationForwardMatchesReference) {
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(testing::kSgcnObjects.name));
  // The golden tdBN ran on running statistics, which is the network's evaluation mode.
  CheckForwardAgainstGolden(testing::kSgcnObjects, train::Mode::kEval);
  auto expected = SafetensorsFile::Open(testing::GoldenDir(testing::kSgcnObjects.name) + "/expected.safetensors");
  ASSERT_TRUE(expected.ok());
}

// Batch statistics in training mode, against tdBN computed here from its definition.
TEST(GoldenTraining, SgcnTrainingModeNormalizesWithBatchStatistics) {
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(testing::kSgcnObjects.name));
  const ir::Model model = GoldenModel(testing::kSgcnObjects);
  const auto& bn = std::get<ir::BatchNorm>(model.layers[2].kind);
  auto input = ReadNpy(testing::GoldenDir(testing::kSgcnObjects.name) + "/input.npy");
  ASSERT_TRUE(input.ok());
  auto net = testing::MustBuild(model);
  net->Forward(input->data.data(), 2, train::Mode::kTrain);
  const train::Activation& x = *net->input_of("bn1");
  const train::Activation& y = *net->output_of("bn1");
  const uint32_t c_count = bn.channels;
  const std::vector<train::Parameter*> stats = net->buffers();  // running mean, running variance
  ASSERT_EQ(stats.size(), 2u);
  for (uint32_t c = 0; c < c_count; c += 7) {
    double sum = 0, sq = 0;
    size_t n = 0;
    for (size_t i = c; i < x.values.size(); i += c_count, ++n) sum += x.values[i];
    const double mean = sum / n;
    for (size_t i = c; i < x.values.size(); i += c_count) sq += (x.values[i] - mean) * (x.values[i] - mean);
    const double var = sq / n;
    // Running statistics as torch.nn.BatchNorm keeps them: momentum 0.1, unbiased variance.
    EXPECT_NEAR(stats[0]->value[c], 0.9 * bn.running_mean.values[c] + 0.1 * mean, 1e-6) << "channel " << c;
    EXPECT_NEAR(stats[1]->value[c], 0.9 * bn.running_var.values[c] + 0.1 * var * n / (n - 1), 1e-5) << "channel " << c;
    for (size_t i = c; i < x.values.size(); i += c_count * 97) {
      const double want = bn.alpha * bn.v_th * bn.gamma.values[c] * (x.values[i] - mean) / std::sqrt(var + bn.eps) +
                          bn.beta.values[c];
      EXPECT_NEAR(y.values[i], want, 1e-5) << "channel " << c << " element " << i;
    }
  }
}

// Opt-in: gradients of one sample against PyTorch autograd with the same surrogate.
void CompareWithTorchGradients(const GoldenCase& c, const std::string& dump, const std::string& bn_tensor_prefix) {
  ir::Model model = GoldenModel(c);
  auto input = ReadNpy(testing::GoldenDir(c.name) + "/input.npy");
  ASSERT_TRUE(input.ok());
  auto net = testing::MustBuild(model);
  const std::vector<float> sample(input->data.begin(), input->data.begin() + testing::SampleSize(model));
  const std::vector<int32_t> labels = {c.name == testing::kSgnetObjects.name ? 20 : 20};
  const double loss = testing::LossAndGradients(*net, sample, labels);
  auto torch_loss = ReadNpy(dump + "/loss.npy");
  ASSERT_TRUE(torch_loss.ok()) << torch_loss.status().message();
  EXPECT_NEAR(loss, torch_loss->data[0], 1e-6);
  const ir::Model grads = testing::GradientsAsModel(*net, model);
  auto compare = [&](const std::string& key, const std::vector<float>& mine) {
    auto want = ReadNpy(dump + "/" + key + ".npy");
    ASSERT_TRUE(want.ok()) << want.status().message();
    ASSERT_EQ(want->data.size(), mine.size()) << key;
    double scale = 0, worst = 0;
    for (size_t i = 0; i < mine.size(); ++i) {
      scale = std::max(scale, double{std::fabs(want->data[i])});
      worst = std::max(worst, double{std::fabs(mine[i] - want->data[i])});
    }
    EXPECT_LE(worst, 1e-4 * scale + 1e-5) << key << " (largest |grad| " << scale << ")";
  };
  const auto& conv = std::get<ir::TagConv>(grads.layers[bn_tensor_prefix.empty() ? 0 : 1].kind);
  for (int k = 0; k < 4; ++k) compare("conv1.lins." + std::to_string(k) + ".weight", conv.hop_weights[k].values);
  compare("conv1.bias", conv.bias.values);
  for (const ir::Layer& layer : grads.layers) {
    if (const auto* linear = std::get_if<ir::Linear>(&layer.kind)) {
      compare(layer.name + ".weight", linear->weight.values);
      compare(layer.name + ".bias", linear->bias.values);
    }
    if (const auto* bn = std::get_if<ir::BatchNorm>(&layer.kind)) {
      compare(layer.name + ".weight", bn->gamma.values);
      compare(layer.name + ".bias", bn->beta.values);
    }
  }
}

TEST(GoldenTraining, GradientsMatchTorchAutogradDump) {
  const char* dump = std::getenv("TAXEL_TORCH_GRADIENTS");
  if (dump == nullptr || *dump == 0) {
    GTEST_SKIP() << "set TAXEL_TORCH_GRADIENTS to the folder written by "
                    "bench/pytorch_training_reference.py --dump-gradients";
  }
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(testing::kSgnetObjects.name));
  CompareWithTorchGradients(testing::kSgnetObjects, dump, "");
  CompareWithTorchGradients(testing::kSgcnObjects, std::string(dump) + "/sgcn", "bn1");
}

}  // namespace
}  // namespace taxel
