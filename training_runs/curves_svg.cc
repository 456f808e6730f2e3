#include "training_runs/curves_svg.h"

#include <algorithm>
#include <cstdio>
#include <functional>

namespace taxel::runs {
namespace {

constexpr double kPanelWidth = 420, kPanelHeight = 280, kMargin = 50;

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

struct Series {
  const char* name;
  const char* color;
  std::function<double(const train::EpochMetrics&)> value;
};

std::string Panel(const std::vector<train::EpochMetrics>& history, double x0, const std::string& title,
                  const std::vector<Series>& series, double y_max) {
  std::string svg;
  const double left = x0 + kMargin, top = kMargin, width = kPanelWidth - kMargin - 10,
               height = kPanelHeight - 2 * kMargin + 20;
  const double epochs = std::max<double>(1, history.empty() ? 1 : history.back().epoch);
  svg += "<text x='" + Number(left) + "' y='30' font-size='14'>" + Escape(title) + "</text>\n";
  svg += "<rect x='" + Number(left) + "' y='" + Number(top) + "' width='" + Number(width) + "' height='" +
         Number(height) + "' fill='none' stroke='#888'/>\n";
  for (int tick = 0; tick <= 4; ++tick) {
    const double y = top + height * (1 - tick / 4.0);
    svg += "<text x='" + Number(left - 5) + "' y='" + Number(y + 4) + "' font-size='10' text-anchor='end'>" +
           Number(y_max * tick / 4.0) + "</text>\n";
  }
  svg += "<text x='" + Number(left + width) + "' y='" + Number(top + height + 15) +
         "' font-size='10' text-anchor='end'>epoch " + Number(epochs) + "</text>\n";
  for (size_t s = 0; s < series.size(); ++s) {
    std::string points;
    for (const train::EpochMetrics& m : history) {
      const double x = left + width * (m.epoch / epochs);
      const double y = top + height * (1 - std::min(1.0, series[s].value(m) / y_max));
      points += Number(x) + "," + Number(y) + " ";
    }
    svg += "<polyline fill='none' stroke-width='1.5' stroke='" + std::string(series[s].color) + "' points='" +
           points + "'/>\n";
    svg += "<text x='" + Number(left + 8) + "' y='" + Number(top + 15 + 14 * s) + "' font-size='11' fill='" +
           series[s].color + "'>" + series[s].name + "</text>\n";
  }
  return svg;
}

}  // namespace

std::string CurvesSvg(const std::vector<train::EpochMetrics>& history, const std::string& title) {
  const bool validation = !history.empty() && history.front().has_validation;
  double loss_max = 1e-6;
  for (const train::EpochMetrics& m : history) {
    loss_max = std::max({loss_max, m.train_loss, m.test_loss, validation ? m.validation_loss : 0.0});
  }
  std::string svg = "<svg xmlns='http://www.w3.org/2000/svg' width='" + Number(2 * kPanelWidth) + "' height='" +
                    Number(kPanelHeight) + "' font-family='sans-serif'>\n";
  svg += "<rect width='100%' height='100%' fill='white'/>\n";
  std::vector<Series> loss = {{"train", "#1f77b4", [](const train::EpochMetrics& m) { return m.train_loss; }},
                              {"test", "#d62728", [](const train::EpochMetrics& m) { return m.test_loss; }}};
  std::vector<Series> accuracy = {{"train", "#1f77b4", [](const train::EpochMetrics& m) { return m.train_accuracy; }},
                                  {"test", "#d62728", [](const train::EpochMetrics& m) { return m.test_accuracy; }}};
  if (validation) {
    loss.push_back({"validation", "#2ca02c", [](const train::EpochMetrics& m) { return m.validation_loss; }});
    accuracy.push_back({"validation", "#2ca02c", [](const train::EpochMetrics& m) { return m.validation_accuracy; }});
  }
  svg += Panel(history, 0, title + ": loss (MSE)", loss, loss_max * 1.05);
  svg += Panel(history, kPanelWidth, title + ": accuracy", accuracy, 1.0);
  svg += "</svg>\n";
  return svg;
}

}  // namespace taxel::runs
