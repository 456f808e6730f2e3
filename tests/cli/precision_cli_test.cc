// `taxel compile --precision` and `--calibrate` end to end on the golden TactileSGNet case: the
// f32 plan's calibration accuracy against PyTorch's predictions, the stored precisions in
// `inspect`, and clear errors with nothing written.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "support/tensor_io.h"
#include "tests/cli/run_taxel.h"
#include "tests/test_paths.h"

namespace taxel {
namespace {

namespace fs = std::filesystem;
using testing::Outcome;
using testing::Taxel;

class PrecisionCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("taxel_precision_" + std::to_string(::getpid()) + "_" +
                                              ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Golden() const { return testing::GoldenDir("sgnet_objects_mst_k3"); }
  std::string Compile(const std::string& extra) const {
    return "compile " + testing::ModelPath("tactile_sgnet_objects.pbtxt") + " --weights " + Golden() +
           "/weights.safetensors " + extra;
  }
  // The golden inputs as an EvTouch sample folder, each labelled with PyTorch's prediction.
  std::string GoldenSampleFolder() const {
    const std::string folder = Path("samples");
    fs::create_directories(folder);
    auto input = ReadNpy(Golden() + "/input.npy");
    auto expected = ReadNpy(Golden() + "/expected_output.npy");
    EXPECT_TRUE(input.ok() && expected.ok());
    const size_t per_sample = input->data.size() / 4;
    for (size_t b = 0; b < 4; ++b) {
      const float* row = expected->data.data() + b * 36;
      const size_t label = std::max_element(row, row + 36) - row;
      FloatTensor sample;
      sample.shape = {input->shape[1], input->shape[2], input->shape[3]};
      sample.data.assign(input->data.begin() + b * per_sample, input->data.begin() + (b + 1) * per_sample);
      EXPECT_TRUE(WriteNpy(folder + "/sample_" + std::to_string(b) + "_label_" + std::to_string(label) + ".npy", sample).ok());
    }
    return folder;
  }
  fs::path dir_;
};

TEST_F(PrecisionCliTest, CalibrationReportsBothPlansAndInspectShowsPrecisions) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden() + "/weights.safetensors");
  const std::string plan = Path("int8.plan");
  const Outcome o = Taxel(Compile("--precision int8,fc3=bf16 --calibrate " + GoldenSampleFolder() + " -o " + plan));
  ASSERT_EQ(o.exit_code, 0) << o.output;
  // The f32 plan agrees with PyTorch on every golden sample.
  EXPECT_NE(o.output.find("(4 samples): accuracy f32 100.00%, int8,fc3=bf16 "), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("predictions agree on "), std::string::npos) << o.output;
  const Outcome inspect = Taxel("inspect " + plan);
  ASSERT_EQ(inspect.exit_code, 0) << inspect.output;
  // fc1 (2496 x 128) is above the size from which int8 applies; fc2 is not; fc3 is named.
  EXPECT_NE(inspect.output.find("fc1                  linear           int8 weights"), std::string::npos)
      << inspect.output;
  EXPECT_NE(inspect.output.find("fc2                  linear           f32 weights"), std::string::npos);
  EXPECT_NE(inspect.output.find("fc3                  linear           bf16 weights"), std::string::npos);
  // fc1's stored bytes: 2496 x 128 int8 plus 128 biases and 128 scales in f32.
  EXPECT_NE(inspect.output.find(std::to_string(2496 * 128 + 2 * 128 * 4)), std::string::npos);
}

TEST_F(PrecisionCliTest, BadPrecisionRequestsWriteNothing) {
  TAXEL_SKIP_UNLESS_EXISTS(Golden() + "/weights.safetensors");
  const std::string plan = Path("bad.plan");
  // Samples of another sensor's shape: 10 taxels, not the model's 39.
  const std::string other = Path("other_sensor");
  fs::create_directories(other);
  ASSERT_TRUE(WriteNpy(other + "/sample_0_label_1.npy", FloatTensor{{10, 2, 250}, std::vector<float>(5000, 0.f)}).ok());
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--precision int8 --calibrate " + other, "expected shape [batch, 39, 2, 250]"},
      {"--precision int4", "--precision: expected a precision f32, bf16 or int8, found 'int4'"},
      {"--precision f32,conv1=int8", "--precision conv1: only linear and fully connected layers take int8 weights"},
      {"--precision int8,fc9=bf16", "found no step named 'fc9'"},
      {"--precision int8 --calibrate " + Path("absent"), "calibration data " + Path("absent") + ": expected a folder"},
      {"--precision int8 --calibrate " + Golden(), "calibration data " + Golden()},  // no sample_*.npy there
  };
  for (const auto& [args, message] : cases) {
    const Outcome o = Taxel(Compile(args + " -o " + plan));
    EXPECT_EQ(o.exit_code, 1) << args << "\n" << o.output;
    EXPECT_NE(o.output.find(message), std::string::npos) << args << "\n" << o.output;
    EXPECT_FALSE(fs::exists(plan)) << args;
  }
}

}  // namespace
}  // namespace taxel
