// Confusion matrices drawn: counts written in their cells, shade by the share of the row
// (worked by hand), empty cells white and unlabelled, the file placed beside the predictions.
#include <gtest/gtest.h>

#include <string>

#include "tools/confusion_svg.h"

namespace taxel {
namespace {

TEST(ConfusionSvg, CellsCarryCountsShadedByTheirShareOfTheRow) {
  tools::ConfusionPanel panel{"wallet", {"absent", "present"}, {{3, 1}, {0, 4}}};
  const std::string svg = tools::ConfusionSvg({panel, panel});
  EXPECT_NE(svg.find(">wallet<"), std::string::npos);
  for (const char* count : {">3<", ">1<", ">4<"}) EXPECT_NE(svg.find(count), std::string::npos) << count;
  EXPECT_EQ(svg.find(">0<"), std::string::npos) << "an empty cell has no number";
  // 3 of 4: 255 - 200 x 0.75 = 105 = 0x69; 1 of 4: 205 = 0xcd; 4 of 4: 55 = 0x37.
  EXPECT_NE(svg.find("fill='#6969ff'"), std::string::npos);
  EXPECT_NE(svg.find("fill='#cdcdff'"), std::string::npos);
  EXPECT_NE(svg.find("fill='#3737ff'"), std::string::npos);
  size_t cells = 0;
  for (size_t at = svg.find("<rect x="); at != std::string::npos; at = svg.find("<rect x=", at + 1)) ++cells;
  EXPECT_EQ(cells, 8u) << "two panels of 2 x 2";
  EXPECT_EQ(tools::ConfusionSvgPath("runs/a/pred.csv"), "runs/a/pred.confusion.svg");
  EXPECT_EQ(tools::ConfusionSvgPath("pred"), "pred.confusion.svg");
}

}  // namespace
}  // namespace taxel
