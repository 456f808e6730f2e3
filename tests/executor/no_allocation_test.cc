// The streaming API promises a robot's control loop no heap allocation per step: this binary
// replaces the global operator new with a counting one and asserts the count stays put while
// bins are pushed, for every conv strategy and with pooling fused or not.
#include <gtest/gtest.h>

// The replacement pair below is malloc/free by design.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdlib>
#include <new>

#include "tests/evtouch_data.h"
#include "tests/golden_case.h"

namespace {
std::atomic<size_t> g_allocations{0};
std::atomic<size_t> g_mallocs{0};
}  // namespace

// Eigen's GEMM takes its blocking buffers from malloc, not operator new: count malloc too (glibc).
extern "C" void* __libc_malloc(size_t size);
extern "C" void* malloc(size_t size) {
  ++g_mallocs;
  return __libc_malloc(size);
}

void* operator new(size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

namespace taxel {
namespace {

struct Case {
  const testing::GoldenCase* golden;
  std::optional<ir::ConvOrder> order;
  bool fuse;
};

void PrintTo(const Case& c, std::ostream* os) {
  *os << c.golden->name << (c.order ? std::string(" ") + ir::ConvOrderName(*c.order) : "") << (c.fuse ? "" : " unfused");
}

class NoAllocationPerStep : public ::testing::TestWithParam<Case> {};

TEST_P(NoAllocationPerStep, PushAndScoresNeverAllocate) {
  const Case& c = GetParam();
  TAXEL_SKIP_UNLESS_EXISTS(testing::GoldenDir(c.golden->name) + "/input.npy");
  auto input = ReadNpy(testing::GoldenDir(c.golden->name) + "/input.npy");
  ASSERT_TRUE(input.ok());
  compiler::CompileOptions options;
  options.force_conv_order = c.order;
  options.fuse_pool_into_conv = c.fuse;
  options.fold_batch_norm = c.fuse;
  auto compiled = testing::CompileGolden(*c.golden, options);
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  auto exec = executor::Executor::Create(std::move(compiled->plan));
  ASSERT_TRUE(exec.ok());
  const uint32_t width = exec->plan().inputs[0].width(), t_bins = exec->plan().inputs[0].time_bins;
  std::vector<float> bins(size_t{width} * t_bins);
  for (uint32_t i = 0; i < width; ++i) {
    for (uint32_t t = 0; t < t_bins; ++t) bins[size_t{t} * width + i] = input->data[size_t{i} * t_bins + t];
  }
  executor::Stream stream = exec->NewStream();
  const size_t before = g_allocations.load();
  float checksum = 0;
  for (int round = 0; round < 2; ++round) {
    stream.Reset();
    for (uint32_t t = 0; t < t_bins; ++t) {
      ASSERT_TRUE(stream.Push(bins.data() + size_t{t} * width, width).ok());
      checksum += stream.scores()[0];
      checksum += static_cast<float>(stream.predicted_class());
    }
  }
  EXPECT_EQ(g_allocations.load(), before) << "heap allocations during " << 2 * t_bins << " pushes";
  EXPECT_GE(checksum, 0.f);
  // The counter itself works: building a new stream allocates.
  { executor::Stream other = exec->NewStream(); }
  EXPECT_GT(g_allocations.load(), before);
}

INSTANTIATE_TEST_SUITE_P(
    Plans, NoAllocationPerStep,
    ::testing::Values(Case{&testing::kSgnetObjects, std::nullopt, true},
                      Case{&testing::kSgnetObjects, ir::ConvOrder::kEventColumns, true},
                      Case{&testing::kSgnetObjects, ir::ConvOrder::kHopsOnOutputs, true},
                      Case{&testing::kSgcnObjects, std::nullopt, true},
                      Case{&testing::kSgcnObjects, std::nullopt, false}));

// The static single-frame call: a session made once, then Run never allocates, for every
// operator form and with the epilogue fused or not.
struct StaticCase {
  std::optional<ir::PropagationForm> form;
  bool fuse;
  uint32_t capacity;
};
void PrintTo(const StaticCase& c, std::ostream* os) {
  *os << (c.form ? ir::PropagationFormName(*c.form) : "auto") << (c.fuse ? "" : " unfused") << " capacity " << c.capacity;
}

class NoAllocationPerFrame : public ::testing::TestWithParam<StaticCase> {};

TEST_P(NoAllocationPerFrame, RunNeverAllocates) {
  const StaticCase& c = GetParam();
  const std::string dir = testing::GoldenDir("hgcn_22patches");
  TAXEL_SKIP_UNLESS_EXISTS(dir + "/input_x.npy");
  auto x = ReadNpy(dir + "/input_x.npy");
  auto joints = ReadNpy(dir + "/input_joints.npy");
  ASSERT_TRUE(x.ok() && joints.ok());
  compiler::CompileOptions options;
  options.force_propagation = c.form;
  options.fuse_epilogue = c.fuse;
  auto compiled = compiler::CompileModelFile(testing::ModelPath("hgcn_A_tacpos.pbtxt"), options,
                                             dir + "/weights.safetensors.gz");
  ASSERT_TRUE(compiled.ok()) << compiled.status().message();
  auto exec = executor::Executor::Create(std::move(compiled->plan));
  ASSERT_TRUE(exec.ok());
  auto session = exec->NewStaticSession(c.capacity);
  ASSERT_TRUE(session.ok());
  const uint32_t batch = std::min<uint32_t>(c.capacity, 4);
  std::vector<float> scores(size_t{batch} * exec->plan().num_outputs());
  const float* inputs[2] = {x->data.data(), joints->data.data()};
  const size_t before = g_allocations.load(), mallocs_before = g_mallocs.load();
  for (int frame = 0; frame < 10; ++frame) ASSERT_TRUE(session->Run(inputs, 2, batch, scores.data()).ok());
  EXPECT_EQ(g_allocations.load(), before) << "operator new during 10 frames";
  EXPECT_EQ(g_mallocs.load(), mallocs_before) << "malloc during 10 frames";
  EXPECT_GT(scores[0], 0.f);
  // The counters themselves work: a new session allocates.
  { auto other = exec->NewStaticSession(c.capacity); }
  EXPECT_GT(g_mallocs.load(), mallocs_before);
}

INSTANTIATE_TEST_SUITE_P(Plans, NoAllocationPerFrame,
                         ::testing::Values(StaticCase{std::nullopt, true, 1}, StaticCase{std::nullopt, false, 1},
                                           StaticCase{ir::PropagationForm::kFactored, true, 16},
                                           StaticCase{ir::PropagationForm::kSparse, true, 1},
                                           StaticCase{ir::PropagationForm::kSparse, true, 16},
                                           StaticCase{ir::PropagationForm::kDense, true, 1},
                                           StaticCase{ir::PropagationForm::kDense, false, 16}));

}  // namespace
}  // namespace taxel
