// Confusion matrices as a self-contained SVG, one panel each (rows: true class, columns:
// predicted; each cell shaded by its share of the row and labelled with its count), for
// `taxel run`: one panel for a spiking model's classes, one 2 x 2 panel per property of a static
// (multi-label) model.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace taxel::tools {

struct ConfusionPanel {
  std::string title;
  std::vector<std::string> classes;          // row and column names
  std::vector<std::vector<uint32_t>> counts;  // [true][predicted], classes x classes
};

std::string ConfusionSvg(const std::vector<ConfusionPanel>& panels);

// Where `taxel run -p PREDICTIONS` puts the picture: beside it, as <stem>.confusion.svg.
std::string ConfusionSvgPath(const std::string& predictions_path);

}  // namespace taxel::tools
