#include "tools/confusion_svg.h"

#include <algorithm>
#include <filesystem>

#include "support/svg_text.h"

namespace taxel::tools {

using svg::Escape;
using svg::Number;

std::string ConfusionSvg(const std::vector<ConfusionPanel>& panels) {
  constexpr double kMargin = 60, kTitle = 30;
  double total_width = 10, height = 0;
  std::vector<double> cells;  // cell size per panel: large panels shrink
  for (const ConfusionPanel& p : panels) {
    const double n = std::max<double>(1, p.classes.size());
    const double cell = std::clamp(360.0 / n, 6.0, 48.0);
    cells.push_back(cell);
    total_width += kMargin + n * cell + 20;
    height = std::max(height, kTitle + kMargin + n * cell + 30);
  }
  std::string out = "<svg xmlns='http://www.w3.org/2000/svg' width='" + Number(total_width) + "' height='" +
                    Number(height) + "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='white'/>\n";
  double x0 = 10;
  for (size_t k = 0; k < panels.size(); ++k) {
    const ConfusionPanel& p = panels[k];
    const double cell = cells[k], left = x0 + kMargin, top = kTitle + kMargin;
    const size_t n = p.classes.size();
    out += "<text x='" + Number(x0) + "' y='20' font-size='13'>" + Escape(p.title) + "</text>\n";
    out += "<text x='" + Number(left + n * cell / 2) + "' y='" + Number(top - 28) +
           "' font-size='10' text-anchor='middle'>predicted</text>\n";
    out += "<text x='" + Number(x0 + 8) + "' y='" + Number(top + n * cell / 2) +
           "' font-size='10' transform='rotate(-90 " + Number(x0 + 8) + " " + Number(top + n * cell / 2) +
           ")' text-anchor='middle'>true</text>\n";
    const bool label_cells = cell >= 14;
    for (size_t r = 0; r < n; ++r) {
      uint64_t row_total = 0;
      for (uint32_t v : p.counts[r]) row_total += v;
      if (label_cells) {
        out += "<text x='" + Number(left - 4) + "' y='" + Number(top + (r + 0.5) * cell + 4) +
               "' font-size='10' text-anchor='end'>" + Escape(p.classes[r]) + "</text>\n";
        out += "<text x='" + Number(left + (r + 0.5) * cell) + "' y='" + Number(top - 6) +
               "' font-size='10' text-anchor='middle'>" + Escape(p.classes[r]) + "</text>\n";
      }
      for (size_t c = 0; c < n; ++c) {
        const double share = row_total ? static_cast<double>(p.counts[r][c]) / static_cast<double>(row_total) : 0.0;
        // White to dark blue by the share of the row; the diagonal is the correct part.
        const int shade = static_cast<int>(255 - 200 * share);
        char color[16];
        std::snprintf(color, sizeof color, "#%02x%02xff", shade, shade);
        out += "<rect x='" + Number(left + c * cell) + "' y='" + Number(top + r * cell) + "' width='" + Number(cell) +
               "' height='" + Number(cell) + "' fill='" + (share > 0 ? std::string(color) : "#ffffff") +
               "' stroke='#ccc'/>\n";
        if (label_cells && p.counts[r][c] > 0) {
          out += "<text x='" + Number(left + (c + 0.5) * cell) + "' y='" + Number(top + (r + 0.5) * cell + 4) +
                 "' font-size='10' text-anchor='middle' fill='" + (share > 0.6 ? "white" : "black") + "'>" +
                 std::to_string(p.counts[r][c]) + "</text>\n";
        }
      }
    }
    x0 += kMargin + n * cell + 20;
  }
  out += "</svg>\n";
  return out;
}

std::string ConfusionSvgPath(const std::string& predictions_path) {
  std::filesystem::path path(predictions_path);
  path.replace_extension("");
  return path.string() + ".confusion.svg";
}

}  // namespace taxel::tools
