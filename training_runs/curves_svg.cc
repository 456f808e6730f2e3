#include "training_runs/curves_svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include "support/svg_text.h"

namespace taxel::runs {
namespace {

constexpr double kPanelWidth = 420, kPanelHeight = 280, kMargin = 50;

using svg::Escape;
using svg::Number;

struct Series {
  const char* name;
  const char* color;
  std::function<double(const train::EpochMetrics&)> value;
};

struct Axis {
  std::vector<double> ticks;  // from 0; the last is the axis end
  double scale = 1;           // a value is drawn as value * scale (accuracy as %)
};

std::string Panel(const std::vector<train::EpochMetrics>& history, double x0, const std::string& title,
                  const std::vector<Series>& series, const Axis& y_axis, uint32_t chosen_epoch) {
  std::string svg;
  const double left = x0 + kMargin, top = kMargin, width = kPanelWidth - kMargin - 10,
               height = kPanelHeight - 2 * kMargin + 20;
  const double epochs = std::max<double>(1, history.empty() ? 1 : history.back().epoch);
  const std::vector<double> x_ticks = RoundTicks(std::max(epochs, 5.0), 6);  // whole epochs
  const double x_end = x_ticks.back(), y_end = y_axis.ticks.back();
  const auto x_at = [&](double epoch) { return left + width * (epoch / x_end); };
  const auto y_at = [&](double value) { return top + height * (1 - std::min(1.0, value / y_end)); };
  svg += "<text x='" + Number(left) + "' y='30' font-size='14'>" + Escape(title) + "</text>\n";
  svg += "<rect x='" + Number(left) + "' y='" + Number(top) + "' width='" + Number(width) + "' height='" +
         Number(height) + "' fill='none' stroke='#888'/>\n";
  for (double tick : y_axis.ticks) {
    svg += "<text x='" + Number(left - 5) + "' y='" + Number(y_at(tick) + 4) +
           "' font-size='10' text-anchor='end'>" + Number(tick) + "</text>\n";
  }
  for (double tick : x_ticks) {
    svg += "<text x='" + Number(x_at(tick)) + "' y='" + Number(top + height + 14) +
           "' font-size='10' text-anchor='middle'>" + Number(tick) + "</text>\n";
  }
  svg += "<text x='" + Number(left + width / 2) + "' y='" + Number(top + height + 28) +
         "' font-size='10' text-anchor='middle'>epoch</text>\n";
  if (chosen_epoch > 0) {
    svg += "<line x1='" + Number(x_at(chosen_epoch)) + "' x2='" + Number(x_at(chosen_epoch)) + "' y1='" + Number(top) +
           "' y2='" + Number(top + height) + "' stroke='#2ca02c' stroke-dasharray='4 3'/>\n";
    svg += "<text x='" + Number(x_at(chosen_epoch) + 3) + "' y='" + Number(top + height - 4) +
           "' font-size='10' fill='#2ca02c'>chosen: epoch " + Number(chosen_epoch) + "</text>\n";
  }
  for (size_t s = 0; s < series.size(); ++s) {
    std::string points;
    for (const train::EpochMetrics& m : history) {
      points += Number(x_at(m.epoch)) + "," + Number(y_at(series[s].value(m) * y_axis.scale)) + " ";
    }
    svg += "<polyline fill='none' stroke-width='1.5' stroke='" + std::string(series[s].color) + "' points='" +
           points + "'/>\n";
    svg += "<text x='" + Number(left + 8) + "' y='" + Number(top + 15 + 14 * s) + "' font-size='11' fill='" +
           series[s].color + "'>" + series[s].name + "</text>\n";
  }
  return svg;
}

}  // namespace

std::vector<double> RoundTicks(double top, int count) {
  if (!(top > 0) || !std::isfinite(top)) top = 1;
  const double raw = top / std::max(1, count);
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * power;
  for (double factor : {1.0, 2.0, 5.0}) {
    if (factor * power >= raw) {
      step = factor * power;
      break;
    }
  }
  if (!(step > 0) || !std::isfinite(step)) return {0, top};  // a range too small or too large to divide
  std::vector<double> ticks;
  for (int i = 0; ticks.empty() || ticks.back() < top * (1 - 1e-12); ++i) ticks.push_back(i * step);
  return ticks;
}

std::string CurvesSvg(const std::vector<train::EpochMetrics>& history, const std::string& title,
                      const CurvesLabels& labels) {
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
  svg += Panel(history, 0, title + ": loss (" + labels.loss + ")", loss, Axis{RoundTicks(loss_max, 4), 1},
               labels.chosen_epoch);
  svg += Panel(history, kPanelWidth, title + ": " + labels.accuracy + " (%)", accuracy,
               Axis{RoundTicks(100, 5), 100}, labels.chosen_epoch);
  svg += "</svg>\n";
  return svg;
}

}  // namespace taxel::runs
