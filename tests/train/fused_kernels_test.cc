// The training step's fast paths against the plain computation they replace, bit for bit: the LIF
// backward that takes a linear layer's input gradient block by block and the register kernels of
// the conv and linear layers (train::WithoutFastPaths turns them off), on small networks of
// awkward widths (not multiples of 32), both resets, pooling, tdBN, batches and 2 threads, and on
// the shipped architectures at full size; and the kernels both paths share (the input-gradient
// dots, the one-pass LIF forward) against plain loops.
#include <cstring>
#include <random>

#include "ir/model_import.h"
#include "tests/test_paths.h"
#include "tests/train/train_test_util.h"
#include "train/init.h"
#include "train/linear_input_gradient.h"
#include "train/vector_math.h"

namespace taxel {
namespace {

using testing::SmallNetwork;

struct StepResult {
  std::vector<float> output;
  std::vector<std::vector<float>> grads;
};

// The rates and every parameter's gradient after a training-mode forward and backward; the
// network runs twice so that state kept between calls (lists, scratch) is exercised too.
StepResult ForwardBackward(const ir::Model& model, const train::NetworkOptions& options,
                           const std::vector<float>& samples, const std::vector<int32_t>& labels) {
  auto net = testing::MustBuild(model, options);
  testing::LossAndGradients(*net, samples, labels);
  testing::LossAndGradients(*net, samples, labels);
  StepResult run;
  run.output = net->output_of("rate")->values;
  for (train::Parameter* p : net->parameters()) run.grads.push_back(p->grad);
  return run;
}

uint32_t Bits(float x) {
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return bits;
}

void ExpectSameBits(const StepResult& fast, const StepResult& plain) {
  ASSERT_EQ(fast.output, plain.output);
  ASSERT_EQ(fast.grads.size(), plain.grads.size());
  size_t nonzero = 0;
  for (size_t k = 0; k < fast.grads.size(); ++k) {
    ASSERT_EQ(fast.grads[k].size(), plain.grads[k].size());
    for (size_t i = 0; i < fast.grads[k].size(); ++i) {
      // Bits, not values: a -0 for a +0 would be a different computation too.
      ASSERT_EQ(Bits(fast.grads[k][i]), Bits(plain.grads[k][i]))
          << "parameter " << k << " [" << i << "]";
      nonzero += fast.grads[k][i] != 0.f;
    }
  }
  EXPECT_GT(nonzero, 0u);
}

struct SmallCase {
  const char* name;
  SmallNetwork net;
  uint32_t batch;
};

void PrintTo(const SmallCase& c, std::ostream* os) { *os << c.name; }

SmallNetwork Awkward(bool pool, bool bn, ir::LifReset reset, bool binary) {
  SmallNetwork n;
  n.taxels = 13;
  n.conv_out = 5;  // 65 conv neurons: two full blocks of 32 and one of 1
  n.time_bins = 37;
  n.pool = pool;
  n.pool_window = 3;
  n.pool_stride = 2;
  n.batch_norm = bn;
  n.reset = reset;
  n.binary = binary;
  return n;
}

// K = 3 over 2 channels to 64 outputs: the shape the conv's register kernels take.
SmallNetwork ConvKernelShape() {
  SmallNetwork n = Awkward(true, false, ir::LifReset::kToZero, true);
  n.conv_out = 64;
  return n;
}

class FastPaths : public ::testing::TestWithParam<SmallCase> {};

TEST_P(FastPaths, GiveTheBitsOfThePlainComputation) {
  const SmallCase& c = GetParam();
  const ir::Model model = c.net.Build();
  const testing::RandomBatch batch = testing::MakeRandomBatch(model, c.net.binary, c.batch, c.net.classes, 3);
  const std::vector<float>& samples = batch.samples;
  const std::vector<int32_t>& labels = batch.labels;
  train::NetworkOptions two_threads;
  two_threads.threads = 2;
  const StepResult plain = ForwardBackward(model, train::WithoutFastPaths({}), samples, labels);
  ExpectSameBits(ForwardBackward(model, {}, samples, labels), plain);
  ExpectSameBits(ForwardBackward(model, two_threads, samples, labels), plain);
}

INSTANTIATE_TEST_SUITE_P(
    Cases, FastPaths,
    ::testing::Values(SmallCase{"binary", Awkward(false, false, ir::LifReset::kToZero, true), 1},
                      SmallCase{"binary_batch3", Awkward(false, false, ir::LifReset::kToZero, true), 3},
                      SmallCase{"subtract_reset", Awkward(false, false, ir::LifReset::kSubtract, true), 2},
                      SmallCase{"pool_tdbn", Awkward(true, true, ir::LifReset::kToZero, true), 2},
                      SmallCase{"real_valued_input", Awkward(false, false, ir::LifReset::kToZero, false), 2},
                      SmallCase{"conv_register_kernel_shape", ConvKernelShape(), 2}),
    [](const ::testing::TestParamInfo<SmallCase>& info) { return std::string(info.param.name); });

// Dot as train/ builds it: with fused multiply-adds (the test files may be built without).
__attribute__((optimize("fp-contract=fast"))) float ContractedDot(const float* a, const float* b, uint32_t n) {
  return train::Dot(a, b, n);
}

// The input-gradient kernel (weights in registers, unrolled, four dots at a time) against one
// plain Dot per entry, bit for bit, at the widths it specializes and others; entries not needed
// are left alone.
TEST(LinearInputGradientKernel, MatchesOneDotPerEntry) {
  std::mt19937 rng(4);
  for (uint32_t outputs : {5u, 20u, 32u, 36u, 128u, 130u, 256u}) {
    const uint32_t inputs = 70, rows = 3;
    const std::vector<float> weight = testing::RandomValues(size_t{inputs} * outputs, rng, -1.f, 1.f);
    const std::vector<float> grad = testing::RandomValues(size_t{rows} * outputs, rng, -1.f, 1.f);
    const train::LinearInputGradient kernel{weight.data(), grad.data(), inputs, outputs};
    for (size_t r = 0; r < rows; ++r) {
      for (uint32_t block = 0; block < (inputs + 31) / 32; ++block) {
        const uint32_t needed = static_cast<uint32_t>(rng()) & kernel.BlockMask(block);
        float out[32];
        for (float& x : out) x = 7.f;
        kernel.Block(r, block, needed, out);
        for (uint32_t i = 0; i < 32; ++i) {
          const uint32_t input = block * 32 + i;
          const float want = (needed >> i) & 1u ? ContractedDot(grad.data() + r * outputs,
                                                                weight.data() + size_t{input} * outputs, outputs)
                                                : 7.f;
          ASSERT_EQ(Bits(out[i]), Bits(want)) << "outputs " << outputs << " row " << r << " input " << input;
        }
      }
    }
  }
}

// The reference's update, without fused multiply-adds (as train/ builds the LIF layer).
__attribute__((optimize("fp-contract=off"))) float PlainLifUpdate(ir::LifReset reset, float v, float s, float current,
                                                                    float decay, float threshold) {
  return reset == ir::LifReset::kToZero ? ((v * decay) * (1.f - s)) + current : (v - threshold * s) * decay + current;
}

// The one-pass LIF forward (membranes, spikes, bits and lists at once) against the update written
// out plainly: the same spikes and spike lists from the currents the layer received.
TEST(LifForward, SpikesAndListsMatchThePlainUpdate) {
  SmallNetwork small = Awkward(false, false, ir::LifReset::kToZero, true);
  const ir::Model model = small.Build();
  for (ir::LifReset reset : {ir::LifReset::kToZero, ir::LifReset::kSubtract}) {
    small.reset = reset;
    auto net = testing::MustBuild(small.Build());
    std::mt19937 rng(8);
    const uint32_t batch = 2;
    const std::vector<float> samples = testing::RandomBinary(testing::SampleSize(model) * batch, rng, 0.3);
    net->Forward(samples.data(), batch, train::Mode::kTrain);
    const train::Activation& current = *net->input_of("spike1");
    const train::Activation& spikes = *net->output_of("spike1");
    ASSERT_TRUE(spikes.binary);
    const float decay = 0.2f, threshold = 0.5f;  // the builder's LIF
    size_t fired = 0;
    for (uint32_t b = 0; b < batch; ++b) {
      std::vector<float> v(current.width, 0.f), s(current.width, 0.f);
      for (uint32_t t = 0; t < current.steps; ++t) {
        const size_t r = size_t{b} * current.steps + t;
        std::vector<uint32_t> listed;
        for (uint32_t i = 0; i < current.width; ++i) {
          v[i] = PlainLifUpdate(reset, v[i], s[i], current.row(r)[i], decay, threshold);
          s[i] = v[i] > threshold ? 1.f : 0.f;
          ASSERT_EQ(spikes.row(r)[i], s[i]) << "row " << r << " neuron " << i;
          if (s[i] != 0.f) listed.push_back(i);
        }
        fired += listed.size();
        const std::vector<uint32_t> got(spikes.active.begin() + spikes.active_begin[r],
                                        spikes.active.begin() + spikes.active_begin[r + 1]);
        ASSERT_EQ(got, listed) << "row " << r;
      }
    }
    EXPECT_GT(fired, 0u);
  }
}

// The shipped architectures at full width (2496 conv neurons, 250 steps) from seeded weights, on
// random events as sparse as EvTouch's.
void CheckShippedArchitecture(const std::string& model_file) {
  ir::ImportOptions import;
  import.architecture_only = true;
  ir::Model model = testing::Must(ir::ImportModelFile(testing::ModelPath(model_file), import), "import");
  train::InitializeParameters(model, 0);
  std::mt19937 rng(9);
  const std::vector<float> samples = testing::RandomBinary(testing::SampleSize(model), rng, 0.05);
  const std::vector<int32_t> labels = {4};
  train::NetworkOptions two_threads;
  two_threads.threads = 2;
  const StepResult plain = ForwardBackward(model, train::WithoutFastPaths({}), samples, labels);
  ExpectSameBits(ForwardBackward(model, {}, samples, labels), plain);
  ExpectSameBits(ForwardBackward(model, two_threads, samples, labels), plain);
}

TEST(FastPathsAtFullSize, TactileSgnet) { CheckShippedArchitecture("tactile_sgnet_objects.pbtxt"); }
TEST(FastPathsAtFullSize, Sgcn) { CheckShippedArchitecture("sgcn_objects.pbtxt"); }

}  // namespace
}  // namespace taxel
