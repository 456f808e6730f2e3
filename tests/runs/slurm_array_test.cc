// The job array's shape: task indices as Slurm's ranges, and the cluster's MaxArraySize read from
// `scontrol show config` and enforced before a submission (hand-written cases).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "training_runs/slurm_sweep.h"

namespace taxel {
namespace {

TEST(SlurmArray, RangesAndTheClustersArrayLimit) {
  EXPECT_EQ(runs::ArrayRanges({0, 1, 2, 3, 5, 7, 8, 9}), "0-3,5,7-9");
  EXPECT_EQ(runs::ArrayRanges({4}), "4");

  const std::string config = "Configuration data as of 2026-12-18T18:00:00\nMaxArraySize            = 1001\n"
                             "MaxJobCount             = 10000\n";
  EXPECT_EQ(runs::MaxArraySizeFrom(config), 1001u);
  EXPECT_EQ(runs::MaxArraySizeFrom("MaxArraySize = 5\n"), 5u);
  EXPECT_EQ(runs::MaxArraySizeFrom("MaxJobCount = 5\n"), 0u) << "not said: no limit known";
  EXPECT_EQ(runs::MaxArraySizeFrom("MaxArraySize = many\n"), 0u);
  EXPECT_EQ(runs::MaxArraySizeFrom("XMaxArraySize = 5\n"), 0u) << "only the line of that name";

  EXPECT_TRUE(runs::CheckArrayFits({0, 1, 1000}, 1001).ok());
  EXPECT_TRUE(runs::CheckArrayFits({5000}, 0).ok()) << "an unknown limit is left to sbatch";
  const Status refused = runs::CheckArrayFits({3, 1001}, 1001);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.message().find("Slurm's MaxArraySize is 1001 (task indices 0..1000), and this sweep's array "
                                   "needs index 1001: split the sweep"),
            std::string::npos)
      << refused.message();
}

}  // namespace
}  // namespace taxel
