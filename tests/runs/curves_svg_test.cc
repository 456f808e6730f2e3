// The training curves: ticks at round values (worked by hand), the loss named as trained, the
// validation-chosen epoch marked, every epoch's point drawn.
#include <gtest/gtest.h>

#include <algorithm>
#include <regex>
#include <string>
#include <vector>

#include "training_runs/curves_svg.h"

namespace taxel {
namespace {

TEST(CurvesSvg, TicksFallOnRoundValues) {
  EXPECT_EQ(runs::RoundTicks(1.787, 4), (std::vector<double>{0, 0.5, 1, 1.5, 2}));
  EXPECT_EQ(runs::RoundTicks(100, 5), (std::vector<double>{0, 20, 40, 60, 80, 100}));
  EXPECT_EQ(runs::RoundTicks(1001, 6), (std::vector<double>{0, 200, 400, 600, 800, 1000, 1200}));
  EXPECT_EQ(runs::RoundTicks(0.0931, 4), (std::vector<double>{0, 0.05, 0.1}));
  EXPECT_EQ(runs::RoundTicks(7, 6), (std::vector<double>{0, 2, 4, 6, 8}));
  EXPECT_EQ(runs::RoundTicks(0, 4), (std::vector<double>{0, 0.5, 1})) << "an empty range draws 0..1";
  EXPECT_EQ(runs::RoundTicks(1e-323, 4), (std::vector<double>{0, 1e-323})) << "no step divides it: the ends";
  EXPECT_EQ(runs::RoundTicks(1e300, 4), (std::vector<double>{0, 5e299, 1e300}));
}

TEST(CurvesSvg, NamesTheLossAndMarksTheChosenEpoch) {
  std::vector<train::EpochMetrics> history;
  for (uint32_t e = 1; e <= 12; ++e) {
    train::EpochMetrics m;
    m.epoch = e, m.train_loss = 1.787 / e, m.test_loss = 1.34 / e, m.train_accuracy = 0.05 * e,
    m.test_accuracy = 0.04 * e, m.has_validation = true, m.validation_loss = 0.8933 / e,
    m.validation_accuracy = 0.03 * e;
    history.push_back(m);
  }
  const std::string svg = runs::CurvesSvg(history, "hgcn", {"BCE", "exact match", 7});
  EXPECT_NE(svg.find("hgcn: loss (BCE)"), std::string::npos);
  EXPECT_NE(svg.find("hgcn: exact match (%)"), std::string::npos);
  EXPECT_NE(svg.find("chosen: epoch 7"), std::string::npos);
  EXPECT_NE(svg.find(">validation<"), std::string::npos);
  // Tick labels are the round values, not the data's extremes.
  for (const char* tick : {">0.5<", ">1.5<", ">2<", ">60<", ">100<", ">10<", ">epoch<"}) {
    EXPECT_NE(svg.find(tick), std::string::npos) << tick;
  }
  EXPECT_EQ(svg.find(">1.787<"), std::string::npos);
  // One point per epoch on each of the 6 lines.
  const std::regex polyline("points='([^']*)'");
  int lines = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), polyline); it != std::sregex_iterator(); ++it, ++lines) {
    const std::string points = (*it)[1];
    EXPECT_EQ(std::count(points.begin(), points.end(), ','), 12);
  }
  EXPECT_EQ(lines, 6);
  EXPECT_EQ(runs::CurvesSvg(history, "t").find("chosen"), std::string::npos) << "no mark without a chosen epoch";
  EXPECT_NE(runs::CurvesSvg(history, "t").find("loss (MSE on spike rates)"), std::string::npos);
}

}  // namespace
}  // namespace taxel
