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
}  // namespace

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

}  // namespace
}  // namespace taxel
