#include "training_runs/sweep_tables.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>

#include "support/svg_text.h"

namespace taxel::runs {

std::string SweepVariant::name() const {
  if (as_is()) return "model-seed" + std::to_string(seed);
  return "w" + std::to_string(window) + "s" + std::to_string(stride) + (tdbn ? "-tdbn" : "-nobn") + "-seed" +
         std::to_string(seed);
}

std::string SweepVariant::config() const {
  if (as_is()) return "as in the model";
  return std::to_string(window) + "-" + std::to_string(stride) + (tdbn ? " tdBN" : " no BN");
}

namespace {

double Mean(const std::vector<double>& values) {
  double sum = 0;
  for (double v : values) sum += v;
  return values.empty() ? 0 : sum / static_cast<double>(values.size());
}

double StdDev(const std::vector<double>& values) {
  if (values.size() < 2) return 0;
  const double mean = Mean(values);
  double squares = 0;
  for (double v : values) squares += (v - mean) * (v - mean);
  return std::sqrt(squares / static_cast<double>(values.size() - 1));
}

// Mean and sample standard deviation (0 for one value) as "m +- s".
std::string MeanStd(const std::vector<double>& values) {
  char text[64];
  std::snprintf(text, sizeof text, "%.2f +- %.2f", Mean(values), StdDev(values));
  return text;
}

std::string Listed(const std::vector<double>& values) {
  std::string text;
  for (double v : values) {
    char item[32];
    std::snprintf(item, sizeof item, "%s%.2f", text.empty() ? "" : ", ", v);
    text += item;
  }
  return text;
}

// The SGCN paper's figure for a configuration on the data set the sweep trains on (its Table 5
// without tdBN; its Table 4's mean of five repeats with tdBN, window 5 and stride 3), or none. The set is told by the data folder's name.
std::optional<double> PaperFigure(const std::string& data, const SweepVariant& v) {
  if (v.as_is()) return std::nullopt;
  std::string name = data;
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool containers = name.find("containers") != std::string::npos;
  if (!containers && name.find("objects") == std::string::npos) return std::nullopt;
  if (v.tdbn) {
    if (v.window == 5 && v.stride == 3) return containers ? 74.46 : 93.10;
    return std::nullopt;
  }
  struct Row { uint32_t window, stride; double objects, containers; };
  static constexpr Row kTable5[] = {{2, 2, 89.58, 70.00}, {3, 3, 90.97, 70.00}, {4, 2, 91.67, 70.00},
                                    {4, 3, 91.67, 70.00}, {4, 4, 90.28, 73.33}, {5, 2, 91.67, 70.00},
                                    {5, 3, 91.67, 73.33}, {5, 5, 91.67, 70.00}};
  for (const Row& row : kTable5) {
    if (row.window == v.window && row.stride == v.stride) return containers ? row.containers : row.objects;
  }
  return std::nullopt;
}

bool SameConfiguration(const SweepVariant& a, const SweepVariant& b) {
  return a.window == b.window && a.stride == b.stride && a.tdbn == b.tdbn;
}

}  // namespace

std::string SpikingSweepPlot(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args) {
  struct Column {
    std::string label;
    std::vector<double> best, chosen;
    std::optional<double> paper;
  };
  std::vector<Column> columns;
  for (size_t first = 0, last = 0; first < outcomes.size(); first = last) {
    Column column;
    const SweepVariant& v = outcomes[first].variant;
    column.label = v.as_is() ? "model" : std::to_string(v.window) + "-" + std::to_string(v.stride) + (v.tdbn ? " BN" : "");
    column.paper = PaperFigure(args.data, v);
    for (last = first; last < outcomes.size() && SameConfiguration(outcomes[last].variant, v); ++last) {
      column.best.push_back(100 * outcomes[last].summary.best_accuracy);
      if (outcomes[last].summary.has_validation()) column.chosen.push_back(100 * outcomes[last].summary.selected_test_accuracy);
    }
    columns.push_back(std::move(column));
  }
  double low = 100;
  for (const Column& c : columns) {
    for (double v : c.best) low = std::min(low, v);
    for (double v : c.chosen) low = std::min(low, v);
    if (c.paper) low = std::min(low, *c.paper);
  }
  low = std::max(0.0, 10 * std::floor(low / 10 - 0.5));
  constexpr double kLeft = 55, kTop = 40, kHeight = 260, kColumn = 70;
  const double width = kColumn * std::max<size_t>(1, columns.size());
  const auto y_at = [&](double value) { return kTop + kHeight * (100 - value) / (100 - low); };
  using svg::Number;
  std::string out = "<svg xmlns='http://www.w3.org/2000/svg' width='" + Number(std::max(kLeft + width + 190, 560.0)) + "' height='" +
                    Number(kTop + kHeight + 50) + "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='white'/>\n";
  out += "<text x='" + Number(kLeft) + "' y='22' font-size='13'>" +
         svg::Escape(std::filesystem::path(args.data).filename().string()) + ": test accuracy (%) by configuration, " +
         Number(args.common.epochs) + " epochs</text>\n";
  out += "<rect x='" + Number(kLeft) + "' y='" + Number(kTop) + "' width='" + Number(width) + "' height='" +
         Number(kHeight) + "' fill='none' stroke='#888'/>\n";
  const double tick_step = 100 - low >= 60 ? 20 : 100 - low >= 20 ? 10 : 5;  // divides 100 - low (a multiple of 10)
  for (double tick = low; tick <= 100 + 1e-9; tick += tick_step) {
    out += "<text x='" + Number(kLeft - 5) + "' y='" + Number(y_at(tick) + 4) + "' font-size='10' text-anchor='end'>" +
           Number(tick) + "</text>\n<line x1='" + Number(kLeft) + "' x2='" + Number(kLeft + width) + "' y1='" +
           Number(y_at(tick)) + "' y2='" + Number(y_at(tick)) + "' stroke='#eee'/>\n";
  }
  for (size_t i = 0; i < columns.size(); ++i) {
    const Column& c = columns[i];
    const double x = kLeft + kColumn * (i + 0.5);
    out += "<text x='" + Number(x) + "' y='" + Number(kTop + kHeight + 15) + "' font-size='10' text-anchor='middle'>" +
           svg::Escape(c.label) + "</text>\n";
    // Each seed's test-chosen accuracy, then the mean +- std over seeds.
    const auto spread = [&](const std::vector<double>& values, double dx, const char* color) {
      for (double v : values) {
        out += "<circle cx='" + Number(x + dx - 8) + "' cy='" + Number(y_at(v)) + "' r='2' fill='" + color + "' opacity='0.6'/>\n";
      }
      const double mean = Mean(values), sd = StdDev(values);
      out += "<line x1='" + Number(x + dx) + "' x2='" + Number(x + dx) + "' y1='" + Number(y_at(mean + sd)) + "' y2='" +
             Number(y_at(mean - sd)) + "' stroke='" + color + "' stroke-width='2'/>\n";
      out += "<rect x='" + Number(x + dx - 3) + "' y='" + Number(y_at(mean) - 3) + "' width='6' height='6' fill='" + color + "'/>\n";
    };
    spread(c.best, c.chosen.empty() ? 0 : -10, "#1f77b4");
    if (!c.chosen.empty()) spread(c.chosen, 10, "#2ca02c");
    if (c.paper) {
      out += "<text x='" + Number(x) + "' y='" + Number(y_at(*c.paper) + 5) +
             "' font-size='16' text-anchor='middle' fill='#d62728'>&#215;</text>\n";
    }
  }
  const double legend = kLeft + width + 12;
  out += "<text x='" + Number(legend) + "' y='" + Number(kTop + 12) + "' font-size='11' fill='#1f77b4'>best test epoch (test-chosen)</text>\n";
  const bool validation = !outcomes.empty() && outcomes.front().summary.has_validation();
  if (validation) {
    out += "<text x='" + Number(legend) + "' y='" + Number(kTop + 28) + "' font-size='11' fill='#2ca02c'>validation-chosen epoch</text>\n";
  }
  out += "<text x='" + Number(legend) + "' y='" + Number(kTop + 44) + "' font-size='11' fill='#d62728'>&#215; the SGCN paper</text>\n";
  out += "<text x='" + Number(legend) + "' y='" + Number(kTop + 60) + "' font-size='10' fill='#555'>square: mean over seeds;</text>\n";
  out += "<text x='" + Number(legend) + "' y='" + Number(kTop + 74) + "' font-size='10' fill='#555'>bar: +- std; dots: seeds</text>\n";
  out += "</svg>\n";
  return out;
}

std::string SpikingSweepTables(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args) {
  std::ostringstream csv, md;
  const bool validation = !outcomes.empty() && outcomes.front().summary.has_validation();
  csv << "window,stride,tdbn,seed,best_accuracy,best_epoch,final_accuracy,epochs,train_seconds_per_epoch,"
         "selected_epoch,selected_validation_accuracy,selected_test_accuracy\n";
  bool paper = false;
  for (const SweepOutcome& o : outcomes) paper = paper || PaperFigure(args.data, o.variant).has_value();
  md << "| window-stride | tdBN | best test accuracy, mean +- std (%) | per seed | mean best epoch |"
     << (validation ? " test accuracy at the validation-chosen epoch, mean +- std (%) | per seed | mean chosen epoch |" : "")
     << (paper ? " paper (%) |" : "") << " s/epoch |\n"
     << "|---|---|---|---|---|" << (validation ? "---|---|---|" : "") << (paper ? "---|" : "") << "---|\n";
  for (size_t first = 0; first < outcomes.size();) {
    size_t last = first;
    double epochs = 0, seconds = 0, chosen_epochs = 0;
    std::vector<double> best, chosen;
    while (last < outcomes.size() && SameConfiguration(outcomes[last].variant, outcomes[first].variant)) {
      const SweepOutcome& o = outcomes[last];
      char row[256];
      std::snprintf(row, sizeof row, "%u,%u,%d,%llu,%.4f,%u,%.4f,%u,%.3f,", o.variant.window, o.variant.stride,
                    o.variant.tdbn ? 1 : 0, static_cast<unsigned long long>(o.variant.seed),
                    100 * o.summary.best_accuracy, o.summary.best_epoch, 100 * o.summary.final_accuracy,
                    o.summary.epochs, o.summary.mean_train_seconds);
      csv << row;
      if (o.summary.has_validation()) {
        std::snprintf(row, sizeof row, "%u,%.4f,%.4f", o.summary.selected_epoch,
                      100 * o.summary.selected_validation_accuracy, 100 * o.summary.selected_test_accuracy);
        csv << row;
      } else {
        csv << ",,";
      }
      csv << "\n";
      best.push_back(100 * o.summary.best_accuracy);
      chosen.push_back(100 * o.summary.selected_test_accuracy);
      epochs += o.summary.best_epoch, seconds += o.summary.mean_train_seconds;
      chosen_epochs += o.summary.selected_epoch;
      ++last;
    }
    const double n = static_cast<double>(last - first);
    char head[64], tail[64];
    if (outcomes[first].variant.as_is()) {
      std::snprintf(head, sizeof head, "| as in the model | - | ");
    } else {
      std::snprintf(head, sizeof head, "| %u-%u | %s | ", outcomes[first].variant.window,
                    outcomes[first].variant.stride, outcomes[first].variant.tdbn ? "yes" : "no");
    }
    std::snprintf(tail, sizeof tail, " %.1f |", epochs / n);
    md << head << MeanStd(best) << " | " << Listed(best) << " |" << tail;
    if (validation) {
      std::snprintf(tail, sizeof tail, " %.1f |", chosen_epochs / n);
      md << " " << MeanStd(chosen) << " | " << Listed(chosen) << " |" << tail;
    }
    if (paper) {
      const std::optional<double> figure = PaperFigure(args.data, outcomes[first].variant);
      if (figure) {
        std::snprintf(tail, sizeof tail, " %.2f |", *figure);
        md << tail;
      } else {
        md << " |";
      }
    }
    std::snprintf(tail, sizeof tail, " %.2f |\n", seconds / n);
    md << tail;
    first = last;
  }
  md << "\n" << args.common.epochs << " epochs, batch " << args.common.batch_size << ", data " << args.data;
  if (validation) {
    md << "; best test accuracy: the epoch chosen on the test split (as the papers report); the validation-chosen "
          "epoch: chosen on " << outcomes.front().validation_samples << " samples held out of the training split ("
       << args.common.validation << ")";
  }
  if (paper) {
    md << "; paper: the SGCN paper's Table 5 (no tdBN) and Table 4's mean of five repeats (tdBN, 5-3), each its best "
          "test accuracy";
  }
  md << "\n";
  return csv.str() + "\n" + md.str();
}


double HgcnPaperDetectionRate(const std::string& model_name) {
  struct Row { const char* model; double detection_rate; };
  // Table III (HGCN Tac+Pos by hypergraph) and Table IV (network by input; HGCN with hypergraph A).
  static constexpr Row kRows[] = {{"hgcn_A_tacpos", 96.61}, {"hgcn_B_tacpos", 96.28}, {"hgcn_C_tacpos", 95.99},
                                  {"hgcn_D_tacpos", 94.88}, {"hgcn_E_tacpos", 92.11}, {"hgcn_A_tac", 94.60},
                                  {"hgcn_A_pos", 92.5},     {"gcn_tac", 94.42},       {"gcn_pos", 91.86},
                                  {"gcn_tacpos", 95.37},    {"fnn_tac", 89.53},       {"fnn_pos", 92.84},
                                  {"fnn_tacpos", 86.98}};
  for (const Row& row : kRows) {
    if (model_name == row.model) return row.detection_rate;
  }
  return -1;
}

std::string StaticSweepTables(const std::vector<SweepOutcome>& outcomes, const SweepRequest& args) {
  // A field of a run's summary.json as a percentage (or as it is), -1 where it is absent.
  const auto number = [](const nlohmann::json& json, std::initializer_list<const char*> path) {
    const nlohmann::json* at = &json;
    for (const char* key : path) {
      if (!at->is_object() || !at->contains(key)) return -1.0;
      at = &(*at)[key];
    }
    return at->is_number() ? at->get<double>() : -1.0;
  };
  const bool validation = !outcomes.empty() && outcomes.front().summary_json.contains("validation_chosen_epoch");
  std::vector<double> final_exact, final_detection, final_mean, chosen_exact, chosen_detection, chosen_epoch,
      best_exact, seconds;
  std::ostringstream csv, md;
  csv << "seed,epochs,final_exact_match,final_detection_rate,final_mean_accuracy,selected_epoch,"
         "selected_exact_match,selected_detection_rate,best_epoch,best_exact_match,train_seconds_per_epoch\n";
  for (const SweepOutcome& o : outcomes) {
    const nlohmann::json& s = o.summary_json;
    final_exact.push_back(100 * number(s, {"final_epoch", "test", "exact_match"}));
    final_detection.push_back(100 * number(s, {"final_epoch", "test", "detection_rate"}));
    final_mean.push_back(100 * number(s, {"final_epoch", "test", "mean_accuracy"}));
    best_exact.push_back(100 * number(s, {"best_test_epoch", "test", "exact_match"}));
    seconds.push_back(number(s, {"mean_train_seconds_per_epoch"}));
    char row[320];
    std::snprintf(row, sizeof row, "%llu,%.0f,%.4f,%.4f,%.4f,", static_cast<unsigned long long>(o.variant.seed),
                  number(s, {"epochs"}), final_exact.back(), final_detection.back(), final_mean.back());
    csv << row;
    if (validation) {
      chosen_exact.push_back(100 * number(s, {"validation_chosen_epoch", "test", "exact_match"}));
      chosen_detection.push_back(100 * number(s, {"validation_chosen_epoch", "test", "detection_rate"}));
      chosen_epoch.push_back(number(s, {"validation_chosen_epoch", "epoch"}));
      std::snprintf(row, sizeof row, "%.0f,%.4f,%.4f,", chosen_epoch.back(), chosen_exact.back(),
                    chosen_detection.back());
      csv << row;
    } else {
      csv << ",,,";
    }
    std::snprintf(row, sizeof row, "%.0f,%.4f,%.3f\n", number(s, {"best_test_epoch", "epoch"}), best_exact.back(),
                  seconds.back());
    csv << row;
  }
  std::string model;
  if (!outcomes.empty() && outcomes.front().summary_json.contains("model") &&
      outcomes.front().summary_json["model"].is_string()) {
    model = outcomes.front().summary_json["model"].get<std::string>();
  }
  const double paper = HgcnPaperDetectionRate(model);
  md << "| model | epochs | seeds | exact match, final epoch (%) | detection rate, final epoch (%) | mean per-property "
        "accuracy, final epoch (%) |"
     << (validation ? " exact match at the validation-chosen epoch (%) | detection rate there (%) | mean chosen epoch |" : "")
     << " exact match at the best test epoch (%, test-chosen) |" << (paper >= 0 ? " HGCN paper detection rate (%) |" : "")
     << " s/epoch |\n|---|---|---|---|---|---|" << (validation ? "---|---|---|" : "") << "---|"
     << (paper >= 0 ? "---|" : "") << "---|\n";
  double mean_seconds = 0, mean_chosen = 0;
  for (double v : seconds) mean_seconds += v / static_cast<double>(seconds.size());
  for (double v : chosen_epoch) mean_chosen += v / static_cast<double>(chosen_epoch.size());
  char cell[64];
  md << "| " << model << " | " << args.common.epochs << " | " << outcomes.size() << " | " << MeanStd(final_exact)
     << " | " << MeanStd(final_detection) << " | " << MeanStd(final_mean) << " |";
  if (validation) {
    std::snprintf(cell, sizeof cell, " %.1f |", mean_chosen);
    md << " " << MeanStd(chosen_exact) << " | " << MeanStd(chosen_detection) << " |" << cell;
  }
  md << " " << MeanStd(best_exact) << " |";
  if (paper >= 0) {
    std::snprintf(cell, sizeof cell, " %.2f |", paper);
    md << cell;
  }
  std::snprintf(cell, sizeof cell, " %.2f |\n", mean_seconds);
  md << cell;
  md << "\nexact match per seed (final epoch): " << Listed(final_exact) << "; " << args.common.epochs
     << " epochs, batch " << args.common.batch_size << ", data " << args.data
     << "; the final epoch is a fixed epoch count (nothing chosen on the test split)";
  if (validation) {
    md << "; the validation-chosen epoch: chosen on whole training trials held out (" << args.common.validation << ")";
  }
  if (paper >= 0) md << "; the paper's figure comes from its own recorded hand data, not this data set";
  md << "\n";
  return csv.str() + "\n" + md.str();
}

}  // namespace taxel::runs
