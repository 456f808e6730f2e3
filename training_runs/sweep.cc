#include "training_runs/sweep.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include "data/training_data.h"
#include "ir/graph_edit.h"
#include "ir/validate.h"
#include "training_runs/run_folder.h"
#include "training_runs/spiking_run.h"
#include "train/init.h"

namespace taxel::runs {
namespace {

struct Variant {
  uint32_t window = 0, stride = 0;
  bool tdbn = false;
  uint64_t seed = 0;
  std::string name() const {
    return "w" + std::to_string(window) + "s" + std::to_string(stride) + (tdbn ? "-tdbn" : "-nobn") + "-seed" +
           std::to_string(seed);
  }
  std::string config() const {
    return std::to_string(window) + "-" + std::to_string(stride) + (tdbn ? " tdBN" : " no BN");
  }
};

Expected<std::pair<uint32_t, uint32_t>> ParseConfig(const std::string& text) {
  unsigned window = 0, stride = 0;
  char dash = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%u%c%u%c", &window, &dash, &stride, &extra) != 3 || dash != '-' || window == 0 ||
      stride == 0 || window > 1000 || stride > 1000) {
    return Status::Error("--configs: expected window-stride pairs such as 5-2, found '" + text + "'");
  }
  return std::make_pair(uint32_t{window}, uint32_t{stride});
}

// The model with its temporal max-pool set to the variant and its tdBN kept, removed or added
// (after the first TAGConv, with fresh statistics).
Expected<ir::Model> MakeVariant(const ir::Model& base, const Variant& v) {
  ir::Model model = base;
  ir::TemporalMaxPool* pool = nullptr;
  for (ir::Layer& layer : model.layers) {
    if (auto* p = std::get_if<ir::TemporalMaxPool>(&layer.kind)) pool = p;
  }
  if (pool == nullptr) {
    return Status::Error(base.source_path + ": a sweep varies the temporal_max_pool layer, and this model has none");
  }
  pool->window = v.window;
  pool->stride = v.stride;
  auto bn_at = std::find_if(model.layers.begin(), model.layers.end(), [](const ir::Layer& layer) {
    return std::holds_alternative<ir::BatchNorm>(layer.kind);
  });
  if (!v.tdbn && bn_at != model.layers.end()) {
    const std::string removed = bn_at->name, feeds = bn_at->inputs[0];
    model.layers.erase(bn_at);
    ir::ReplaceAllUses(model, removed, feeds);
  } else if (v.tdbn && bn_at == model.layers.end()) {
    auto conv_at = std::find_if(model.layers.begin(), model.layers.end(), [](const ir::Layer& layer) {
      return std::holds_alternative<ir::TagConv>(layer.kind);
    });
    if (conv_at == model.layers.end()) return Status::Error(base.source_path + ": no TAGConv to put a tdBN after");
    ir::BatchNorm bn;
    bn.channels = std::get<ir::TagConv>(conv_at->kind).out_channels;
    bn.eps = 1e-5f, bn.alpha = 1.f, bn.v_th = 0.5f;
    // Named bn1 as in the shipped tdBN models (so their state keys match), unless that is taken.
    std::string bn_name = "bn1";
    while (ir::FindLayer(model, bn_name) != nullptr) bn_name += "_";
    const std::string conv_name = conv_at->name;
    ir::ReplaceAllUses(model, conv_name, bn_name);
    model.layers.insert(conv_at + 1, ir::Layer{bn_name, {conv_name}, bn});
  }
  train::InitializeParameters(model, v.seed);
  auto valid = ir::ValidateModel(model);
  if (!valid.ok()) return valid.status().WithContext("sweep configuration " + v.config());
  return model;
}

struct Outcome {
  Variant variant;
  RunSummary summary;
  Status status;
  size_t validation_samples = 0;
};

std::string SummaryTables(const std::vector<Outcome>& outcomes, const SweepRequest& args) {
  std::ostringstream csv, md;
  const bool validation = !outcomes.empty() && outcomes.front().summary.has_validation();
  csv << "window,stride,tdbn,seed,best_accuracy,best_epoch,final_accuracy,epochs,train_seconds_per_epoch,"
         "selected_epoch,selected_validation_accuracy,selected_test_accuracy\n";
  md << "| window-stride | tdBN | best test accuracy, mean +- std (%) | per seed | mean best epoch |"
     << (validation ? " test accuracy at the validation-chosen epoch, mean +- std (%) | per seed | mean chosen epoch |" : "")
     << " s/epoch |\n"
     << "|---|---|---|---|---|" << (validation ? "---|---|---|" : "") << "---|\n";
  // Mean and sample standard deviation (0 for one value) as "m +- s".
  auto mean_std = [](const std::vector<double>& values) {
    const double n = static_cast<double>(values.size());
    double sum = 0, squares = 0;
    for (double v : values) sum += v, squares += v * v;
    const double mean = sum / n;
    const double std_dev = n > 1 ? std::sqrt(std::max(0.0, (squares - n * mean * mean) / (n - 1))) : 0.0;
    char text[64];
    std::snprintf(text, sizeof text, "%.2f +- %.2f", mean, std_dev);
    return std::string(text);
  };
  auto listed = [](const std::vector<double>& values) {
    std::string text;
    for (double v : values) {
      char item[32];
      std::snprintf(item, sizeof item, "%s%.2f", text.empty() ? "" : ", ", v);
      text += item;
    }
    return text;
  };
  for (size_t first = 0; first < outcomes.size();) {
    size_t last = first;
    double epochs = 0, seconds = 0, chosen_epochs = 0;
    std::vector<double> best, chosen;
    while (last < outcomes.size() && outcomes[last].variant.window == outcomes[first].variant.window &&
           outcomes[last].variant.stride == outcomes[first].variant.stride &&
           outcomes[last].variant.tdbn == outcomes[first].variant.tdbn) {
      const Outcome& o = outcomes[last];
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
    std::snprintf(head, sizeof head, "| %u-%u | %s | ", outcomes[first].variant.window, outcomes[first].variant.stride,
                  outcomes[first].variant.tdbn ? "yes" : "no");
    std::snprintf(tail, sizeof tail, " %.1f |", epochs / n);
    md << head << mean_std(best) << " | " << listed(best) << " |" << tail;
    if (validation) {
      std::snprintf(tail, sizeof tail, " %.1f |", chosen_epochs / n);
      md << " " << mean_std(chosen) << " | " << listed(chosen) << " |" << tail;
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
  md << "\n";
  return csv.str() + "\n" + md.str();
}

}  // namespace

Expected<std::string> RunSweep(const SweepRequest& args, const std::function<void(const std::string&)>& report) {
  auto data = data::LoadTrainingData(args.data);
  if (!data.ok()) return data.status();
  if (!args.common.validation.empty()) {
    TAXEL_RETURN_IF_ERROR(data::HoldOutValidation(*data, args.common.validation, args.common.validation_seed));
  }
  TrainSettings fresh = args.common;
  fresh.init_from_model = false;
  auto base = LoadModelForTraining(args.model, fresh);
  if (!base.ok()) return base.status();
  std::vector<Variant> variants;
  for (const std::string& text : args.configs) {
    auto config = ParseConfig(text);
    if (!config.ok()) return config.status();
    for (const std::string& bn : args.tdbn) {
      for (uint32_t seed = 0; seed < args.seeds; ++seed) {
        variants.push_back(Variant{config->first, config->second, bn == "on", args.common.seed + seed});
      }
    }
  }
  std::vector<ir::Model> models;
  for (const Variant& v : variants) {
    auto model = MakeVariant(*base, v);
    if (!model.ok()) return model.status();
    models.push_back(std::move(model).value());
  }
  std::vector<Outcome> outcomes(variants.size());
  std::atomic<size_t> next{0};
  std::mutex reporting;
  size_t finished = 0;
  auto worker = [&] {
    for (size_t i = next++; i < variants.size(); i = next++) {
      TrainingRun run;
      run.model = models[i];
      run.options = TrainOptionsFrom(args.common);
      run.options.seed = variants[i].seed;
      run.out_dir = (std::filesystem::path(args.out) / variants[i].name()).string();
      TrainSettings common = args.common;
      common.seed = variants[i].seed;
      run.config = RunConfigJson(args.model, args.data, common) + "variant " + variants[i].name() + "\n";
      run.label = variants[i].name();
      auto summary = RunTraining(run, *data);
      outcomes[i].variant = variants[i];
      outcomes[i].validation_samples = data->validation.size();
      if (summary.ok()) outcomes[i].summary = *summary;
      outcomes[i].status = summary.status();
      if (summary.ok()) {
        nlohmann::json json = RunSummaryJson(*summary);
        json["variant"] = variants[i].name();
        json["validation_samples"] = data->validation.size();
        outcomes[i].status = WriteSummary(run.out_dir, json);
      }
      std::lock_guard<std::mutex> lock(reporting);
      ++finished;
      char line[512];
      if (summary.ok()) {
        char chosen[96] = "";
        if (summary->has_validation()) {
          std::snprintf(chosen, sizeof chosen, ", test %.2f%% at validation-chosen epoch %u",
                        100 * summary->selected_test_accuracy, summary->selected_epoch);
        }
        std::snprintf(line, sizeof line, "[%zu/%zu] %s: best %.2f%% at epoch %u%s, final %.2f%%, %.2f s/epoch",
                      finished, variants.size(),
                    run.label.c_str(), 100 * summary->best_accuracy, summary->best_epoch, chosen,
                    100 * summary->final_accuracy, summary->mean_train_seconds);
      } else {
        std::snprintf(line, sizeof line, "[%zu/%zu] %s: failed: %s", finished, variants.size(), run.label.c_str(),
                      summary.status().message().c_str());
      }
      if (report) report(line);
    }
  };
  std::vector<std::thread> threads;
  for (uint32_t j = 0; j < std::max(1u, args.jobs); ++j) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  for (const Outcome& o : outcomes) {
    if (!o.status.ok()) return o.status.WithContext(o.variant.name());
  }
  const std::string tables = SummaryTables(outcomes, args);
  const std::string path = (std::filesystem::path(args.out) / "summary.md").string();
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically(path, tables));
  return tables;
}

}  // namespace taxel::runs
