#include "training_runs/sweep.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "data/training_data.h"
#include "ir/graph_edit.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "training_runs/run_folder.h"
#include "training_runs/spiking_run.h"
#include "training_runs/sweep_tables.h"
#include "train/init.h"

namespace taxel::runs {
namespace {

using Variant = SweepVariant;
using Outcome = SweepOutcome;

// "model" is (0, 0): the model's own compression and normalization.
Expected<std::pair<uint32_t, uint32_t>> ParseConfig(const std::string& text) {
  if (text == "model") return std::make_pair(0u, 0u);
  unsigned window = 0, stride = 0;
  char dash = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%u%c%u%c", &window, &dash, &stride, &extra) != 3 || dash != '-' || window == 0 ||
      stride == 0 || window > 1000 || stride > 1000) {
    return Status::Error("--configs: expected window-stride pairs such as 5-2, found '" + text + "' (or: model, the model as it is)");
  }
  return std::make_pair(uint32_t{window}, uint32_t{stride});
}

// Whether the sweep trains a static model (frames, multi-label outputs): those sweep over seeds
// only, the model as it is.
Expected<bool> IsStaticSweep(const SweepRequest& args) {
  ir::ImportOptions options;
  options.architecture_only = true;
  auto model = ir::ImportModelFile(args.model, options);
  if (!model.ok()) return model.status();
  if (!model->is_static()) return false;
  for (const std::string& config : args.configs) {
    if (config != "model") {
      return Status::Error(args.model + ": a static model is swept over seeds only, as it is: expected --configs "
                           "model, found '" + config + "'");
    }
  }
  return true;
}

// The model with its temporal max-pool set to the variant and its tdBN kept, removed or added
// (after the first TAGConv, with fresh statistics).
Expected<ir::Model> MakeVariant(const ir::Model& base, const Variant& v) {
  ir::Model model = base;
  if (v.as_is()) {
    train::InitializeParameters(model, v.seed);
    return model;
  }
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

// Every run of the sweep, in task order: configurations, then tdBN on/off, then seeds.
Expected<std::vector<Variant>> VariantsOf(const SweepRequest& args) {
  const uint64_t most = uint64_t{args.configs.size()} * std::max<size_t>(1, args.tdbn.size()) * args.seeds;
  if (args.seeds == 0 || args.configs.empty() || most > kMaxSweepRuns) {
    return Status::Error("sweep: expected 1.." + std::to_string(kMaxSweepRuns) + " runs (configurations x tdBN x seeds), found " +
                         std::to_string(args.configs.size()) + " x " + std::to_string(args.tdbn.size()) + " x " +
                         std::to_string(args.seeds));
  }
  for (const std::string& bn : args.tdbn) {
    if (bn != "on" && bn != "off") return Status::Error("tdbn: expected on or off, found '" + bn + "'");
  }
  std::vector<Variant> variants;
  std::set<std::string> names;  // "5-2,05-2" or "on,on" name one run once
  const auto add = [&](const Variant& v) {
    if (names.insert(v.name()).second) variants.push_back(v);
  };
  for (const std::string& text : args.configs) {
    auto config = ParseConfig(text);
    if (!config.ok()) return config.status();
    if (config->first == 0) {  // the model as it is: its own normalization, whatever --tdbn says
      for (uint32_t seed = 0; seed < args.seeds; ++seed) add(Variant{0, 0, false, args.common.seed + seed});
      continue;
    }
    for (const std::string& bn : args.tdbn) {
      for (uint32_t seed = 0; seed < args.seeds; ++seed) {
        add(Variant{config->first, config->second, bn == "on", args.common.seed + seed});
      }
    }
  }
  return variants;
}

std::string RunDir(const SweepRequest& args, const Variant& v) {
  return (std::filesystem::path(args.out) / v.name()).string();
}

// What a run's run.json holds: as `taxel train` writes it (a static run adds its loss), then the variant.
std::string RunConfig(const SweepRequest& args, const Variant& v, bool is_static) {
  TrainSettings common = args.common;
  common.seed = v.seed;
  return RunConfigJson(args.model, args.data, common) + (is_static ? "loss bce\n" : "") + "variant " + v.name() + "\n";
}

// The data set and the base architecture, loaded once for every run trained here.
// A static sweep's runs read their frames themselves (as `taxel train` does).
struct SweepInputs {
  bool is_static = false;
  data::TrainingData data;
  ir::Model base;
};
Expected<SweepInputs> LoadSweepInputs(const SweepRequest& args) {
  auto is_static = IsStaticSweep(args);
  if (!is_static.ok()) return is_static.status();
  if (*is_static) {
    SweepInputs inputs;
    inputs.is_static = true;
    return inputs;
  }
  auto data = data::LoadTrainingData(args.data);
  if (!data.ok()) return data.status();
  if (!args.common.validation.empty()) {
    TAXEL_RETURN_IF_ERROR(data::HoldOutValidation(*data, args.common.validation, args.common.validation_seed));
  }
  TrainSettings fresh = args.common;
  fresh.init_from_model = false;
  auto base = LoadModelForTraining(args.model, fresh);
  if (!base.ok()) return base.status();
  return SweepInputs{false, std::move(data).value(), std::move(base).value()};
}

// The variant's model; a static run builds its own (TrainStaticRun).
Expected<ir::Model> ModelFor(const SweepInputs& inputs, const Variant& v) {
  if (inputs.is_static) return ir::Model{};
  return MakeVariant(inputs.base, v);
}

// Trains (or resumes, or finds finished) one run and writes its summary.json.
// An exclusive lock on <run>/lock while it trains: two tasks (two submissions, or a local sweep
// beside a queued one) never write one run folder at once. The kernel drops it with the process.
class RunLock {
 public:
  static Expected<std::unique_ptr<RunLock>> Take(const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) return Status::Error(dir + ": cannot create the run folder: " + ec.message());
    const std::string path = (std::filesystem::path(dir) / "lock").string();
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) return Status::Error(path + ": cannot open: " + std::strerror(errno));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd);
      return Status::Error(dir + ": another process is training this run (" + path + " is locked)");
    }
    return std::unique_ptr<RunLock>(new RunLock(fd));
  }
  ~RunLock() { ::close(fd_); }

 private:
  explicit RunLock(int fd) : fd_(fd) {}
  int fd_;
};

// A static run, as `taxel train --seed S` trains it (fresh weights from the seed, batch and
// data as the sweep gives them); its summary.json gains the variant (one write: a summary is
// what marks a run finished).
Expected<RunSummary> TrainStaticRun(const SweepRequest& args, const Variant& v) {
  TrainRequest request;
  request.model = args.model;
  request.data = args.data;
  request.out = RunDir(args, v);
  request.common = args.common;
  request.common.seed = v.seed;
  request.batch_size_given = true;
  request.verbose = false;
  request.identity_suffix = "variant " + v.name() + "\n";
  request.summary_extra = {{"variant", v.name()}};
  auto report = TrainModel(request);
  if (!report.ok()) return report.status();
  const nlohmann::json& json = *report;
  RunSummary summary;  // what the progress line shows: exact match as the accuracy
  summary.epochs = json["epochs"].get<uint32_t>();
  summary.best_epoch = json["best_test_epoch"]["epoch"].get<uint32_t>();
  summary.best_accuracy = json["best_test_epoch"]["test"]["exact_match"].get<double>();
  summary.final_accuracy = json["final_epoch"]["test"]["exact_match"].get<double>();
  summary.mean_train_seconds = json["mean_train_seconds_per_epoch"].get<double>();
  if (json.contains("validation_chosen_epoch")) {
    summary.selected_epoch = json["validation_chosen_epoch"]["epoch"].get<uint32_t>();
    summary.selected_validation_accuracy = json["validation_chosen_epoch"]["validation"]["exact_match"].get<double>();
    summary.selected_test_accuracy = json["validation_chosen_epoch"]["test"]["exact_match"].get<double>();
  }
  return summary;
}

Expected<RunSummary> TrainOne(const SweepRequest& args, const SweepInputs& inputs, const Variant& v,
                              const ir::Model& model) {
  auto lock = RunLock::Take(RunDir(args, v));
  if (!lock.ok()) return lock.status();
  if (inputs.is_static) return TrainStaticRun(args, v);
  TrainingRun run;
  run.model = model;
  run.options = TrainOptionsFrom(args.common);
  run.options.seed = v.seed;
  run.out_dir = RunDir(args, v);
  run.config = RunConfig(args, v, false);
  run.label = v.name();
  auto summary = RunTraining(run, inputs.data);
  if (!summary.ok()) return summary.status();
  nlohmann::json json = RunSummaryJson(*summary);
  json["variant"] = v.name();
  json["validation_samples"] = inputs.data.validation.size();
  TAXEL_RETURN_IF_ERROR(WriteSummary(run.out_dir, json));
  return summary;
}

std::string ReportLine(size_t finished, size_t total, const std::string& name, const Expected<RunSummary>& summary) {
  char line[512];
  if (summary.ok()) {
    char chosen[96] = "";
    if (summary->has_validation()) {
      std::snprintf(chosen, sizeof chosen, ", test %.2f%% at validation-chosen epoch %u",
                    100 * summary->selected_test_accuracy, summary->selected_epoch);
    }
    std::snprintf(line, sizeof line, "[%zu/%zu] %s: best %.2f%% at epoch %u%s, final %.2f%%, %.2f s/epoch", finished,
                  total, name.c_str(), 100 * summary->best_accuracy, summary->best_epoch, chosen,
                  100 * summary->final_accuracy, summary->mean_train_seconds);
  } else {
    std::snprintf(line, sizeof line, "[%zu/%zu] %s: failed: %s", finished, total, name.c_str(),
                  summary.status().message().c_str());
  }
  return line;
}

// A finished run's summary.json back as the outcome the tables are made of; none when absent.
Expected<std::optional<Outcome>> ReadOutcome(const SweepRequest& args, const Variant& v, bool is_static) {
  const std::string path = (std::filesystem::path(RunDir(args, v)) / "summary.json").string();
  if (!std::filesystem::exists(path)) return std::optional<Outcome>();
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  const nlohmann::json json = nlohmann::json::parse(*text, nullptr, false);
  const auto number = [&](const char* object, const char* field) -> double {
    if (!json.is_object() || !json.contains(object) || !json[object].is_object()) return -1;
    const nlohmann::json& value = json[object].value(field, nlohmann::json());
    return value.is_number() ? value.get<double>() : -1;
  };
  const auto field = [&](const char* name) { return json.is_object() && json.contains(name) ? json[name] : nlohmann::json(); };
  const bool has_final = is_static ? field("final_epoch").is_object() && field("final_epoch").contains("test")
                                   : number("final_epoch", "test_accuracy") >= 0;
  if (!field("variant").is_string() || field("variant").get<std::string>() != v.name() ||
      number("best_test_epoch", "epoch") < 0 || !has_final || !field("epochs").is_number_unsigned()) {
    return Status::Error(path + ": expected the summary of sweep run " + v.name() + ", found something else");
  }
  // A run trained for fewer epochs than this sweep asks is not finished for it.
  if (field("epochs").get<uint64_t>() != args.common.epochs) return std::optional<Outcome>();
  Outcome o;
  o.variant = v;
  o.summary_json = json;
  o.summary.epochs = json["epochs"].get<uint32_t>();
  o.summary.best_epoch = static_cast<uint32_t>(number("best_test_epoch", "epoch"));
  o.summary.best_accuracy = number("best_test_epoch", "test_accuracy");
  o.summary.final_accuracy = number("final_epoch", "test_accuracy");
  o.summary.mean_train_seconds =
      field("mean_train_seconds_per_epoch").is_number() ? field("mean_train_seconds_per_epoch").get<double>() : 0.0;
  if (number("validation_chosen_epoch", "epoch") >= 0) {
    o.summary.selected_epoch = static_cast<uint32_t>(number("validation_chosen_epoch", "epoch"));
    o.summary.selected_validation_accuracy = number("validation_chosen_epoch", "validation_accuracy");
    o.summary.selected_test_accuracy = number("validation_chosen_epoch", "test_accuracy");
  }
  o.validation_samples =
      field("validation_samples").is_number_unsigned() ? field("validation_samples").get<size_t>() : size_t{0};
  return std::optional<Outcome>(o);
}

}  // namespace

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(TrainSettings, epochs, seed, batch_size, learning_rate, lr_step_epochs,
                                                lr_step_factor, shuffle, init_from_model, threads, validation,
                                                validation_seed, lr_schedule, weight_decay, surrogate_half_width,
                                                augment_shift, augment_jitter, augment_taxel_dropout,
                                                augment_polarity_flip, augment_mirror, learn_lif)

nlohmann::json SweepJson(const SweepRequest& args) {
  return {{"model", AbsolutePath(args.model)}, {"data", AbsolutePath(args.data)}, {"configs", args.configs},
          {"tdbn", args.tdbn},  {"seeds", args.seeds},  {"common", args.common}};
}

Expected<SweepRequest> SweepFromJson(const nlohmann::json& json, const std::string& out, const std::string& where) {
  SweepRequest args;
  try {
    args.model = json.at("model").get<std::string>();
    args.data = json.at("data").get<std::string>();
    args.configs = json.at("configs").get<std::vector<std::string>>();
    args.tdbn = json.at("tdbn").get<std::vector<std::string>>();
    args.seeds = json.at("seeds").get<uint32_t>();
    args.common = json.at("common").get<TrainSettings>();
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(where + ": expected a taxel sweep description, found: " + e.what());
  }
  args.out = out;
  TAXEL_RETURN_IF_ERROR(CheckTrainSettings(args.common).WithContext(where));
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status().WithContext(where);
  return args;
}

Expected<SweepRequest> ReadSweepFile(const std::string& out, const std::string& name) {
  const std::string path = (std::filesystem::path(out) / name).string();
  if (!std::filesystem::exists(path)) {
    return Status::Error(out + ": no " + name + " (expected the folder of a sweep run or submitted with taxel sweep)");
  }
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  const nlohmann::json json = nlohmann::json::parse(*text, nullptr, false);
  if (json.is_discarded()) return Status::Error(path + ": expected JSON, found text that does not parse");
  return SweepFromJson(json, out, path);
}

Status CheckSweepFolder(const SweepRequest& args) {
  auto is_static = IsStaticSweep(args);
  if (!is_static.ok()) return is_static.status();
  const std::string path = (std::filesystem::path(args.out) / "sweep.json").string();
  if (std::filesystem::exists(path)) {
    auto text = ReadFileToString(path);
    if (!text.ok()) return text.status();
    // Configurations and seeds may be added to a sweep's folder, and epochs and threads change
    // nothing a run's folder records; what its tables mean may not change.
    const nlohmann::json parsed = nlohmann::json::parse(*text, nullptr, false);
    auto previous = SweepFromJson(parsed, args.out, path);
    if (!previous.ok()) return previous.status();
    nlohmann::json saved = SweepJson(*previous), wanted = SweepJson(args);
    for (nlohmann::json* json : {&saved, &wanted}) {
      json->erase("configs"), json->erase("tdbn"), json->erase("seeds");
      (*json)["common"].erase("epochs"), (*json)["common"].erase("threads");
    }
    if (saved != wanted) {
      return Status::Error(path + ": describes a sweep of another model, data set or training options than this "
                           "command's; use another --out folder");
    }
  }
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  for (const Variant& v : *variants) {
    const std::filesystem::path dir(RunDir(args, v));
    if (!std::filesystem::exists(dir / "run.json")) continue;
    auto saved = ReadFileToString((dir / "run.json").string());
    if (!saved.ok()) return saved.status();
    if (*saved != RunConfig(args, v, *is_static)) {
      return Status::Error((dir / "run.json").string() + ": a run of a different sweep (its settings differ from "
                           "this command's); use another --out folder");
    }
  }
  return Status::Ok();
}

Status CheckSweepInputs(const SweepRequest& args) {
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  auto inputs = LoadSweepInputs(args);
  if (!inputs.ok()) return inputs.status();
  if (inputs->is_static) {  // every run trains the same model on the same data: one check for all
    TrainRequest request;
    request.model = args.model, request.data = args.data, request.common = args.common;
    request.batch_size_given = true;
    return CheckStaticTrainRequest(request);
  }
  for (const Variant& v : *variants) {
    auto model = ModelFor(*inputs, v);
    if (!model.ok()) return model.status();
  }
  return Status::Ok();
}

Status WriteSweepFile(const SweepRequest& args) {
  std::error_code ec;
  std::filesystem::create_directories(args.out, ec);
  if (ec) return Status::Error(args.out + ": cannot create the sweep folder: " + ec.message());
  // The folder's sweep is every configuration and seed any command gave it, so that status and
  // collect see all of its runs; the latest command's epochs and threads.
  SweepRequest merged = args;
  if (auto previous = ReadSweepFile(args.out); previous.ok()) {
    merged.configs = previous->configs;
    for (const std::string& c : args.configs) {
      if (std::find(merged.configs.begin(), merged.configs.end(), c) == merged.configs.end()) merged.configs.push_back(c);
    }
    merged.tdbn = previous->tdbn;
    for (const std::string& t : args.tdbn) {
      if (std::find(merged.tdbn.begin(), merged.tdbn.end(), t) == merged.tdbn.end()) merged.tdbn.push_back(t);
    }
    merged.seeds = std::max(previous->seeds, args.seeds);
    auto runs = VariantsOf(merged);
    if (!runs.ok()) return runs.status().WithContext(args.out);
  }
  return WriteFileAtomically((std::filesystem::path(args.out) / "sweep.json").string(), JsonText(SweepJson(merged)) + "\n");
}

Expected<std::vector<SweepRunState>> SweepRunStates(const SweepRequest& args) {
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  std::vector<SweepRunState> states;
  for (const Variant& v : *variants) {
    SweepRunState state;
    state.name = v.name();
    state.epochs = args.common.epochs;
    const std::filesystem::path dir(RunDir(args, v));
    if (auto metrics = ReadFileToString((dir / "metrics.csv").string()); metrics.ok()) {
      const size_t lines = static_cast<size_t>(std::count(metrics->begin(), metrics->end(), '\n'));
      state.epochs_done = lines > 0 ? static_cast<uint32_t>(lines - 1) : 0;
      state.kind = SweepRunState::kStarted;
    }
    if (auto failure = ReadFileToString((dir / "failed.txt").string()); failure.ok()) {
      state.kind = SweepRunState::kFailed;
      state.failure = *failure;
    }
    if (std::filesystem::exists(dir / "summary.json") && state.epochs_done >= state.epochs) {
      state.kind = SweepRunState::kDone;
    }
    states.push_back(std::move(state));
  }
  return states;
}

Expected<RunSummary> TrainSweepRun(const SweepRequest& args, size_t index) {
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  if (index >= variants->size()) {
    return Status::Error("sweep task index: expected 0.." + std::to_string(variants->size() - 1) + ", found " +
                         std::to_string(index));
  }
  const Variant& v = (*variants)[index];
  const std::filesystem::path failed = std::filesystem::path(RunDir(args, v)) / "failed.txt";
  auto trained = [&]() -> Expected<RunSummary> {
    auto inputs = LoadSweepInputs(args);
    if (!inputs.ok()) return inputs.status();
    auto model = ModelFor(*inputs, v);
    if (!model.ok()) return model.status();
    return TrainOne(args, *inputs, v, *model);
  }();
  std::error_code ec;
  if (!trained.ok()) {
    std::filesystem::create_directories(failed.parent_path(), ec);
    (void)WriteFileAtomically(failed.string(), trained.status().message() + "\n");  // best effort: status shows it
    return trained.status().WithContext(v.name());
  }
  std::filesystem::remove(failed, ec);
  return trained;
}

Expected<std::string> CollectSweep(const SweepRequest& args) {
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  auto is_static = IsStaticSweep(args);
  if (!is_static.ok()) {
    // Collect reads the run folders; a folder copied off the cluster may have left the model
    // behind: its family is then told by the runs' summaries (a static one scores frames).
    for (const Variant& v : *variants) {
      auto text = ReadFileToString((std::filesystem::path(RunDir(args, v)) / "summary.json").string());
      if (!text.ok()) continue;
      const nlohmann::json json = nlohmann::json::parse(*text, nullptr, false);
      if (json.is_object() && json.contains("final_epoch") && json["final_epoch"].is_object()) {
        is_static = json["final_epoch"].contains("test");
        break;
      }
    }
    if (!is_static.ok()) return is_static.status();
  }
  std::vector<Outcome> outcomes;
  std::vector<std::string> missing;
  for (const Variant& v : *variants) {
    auto outcome = ReadOutcome(args, v, *is_static);
    if (!outcome.ok()) return outcome.status();
    if (*outcome) {
      outcomes.push_back(**outcome);
    } else {
      missing.push_back(v.name());
    }
  }
  if (outcomes.empty()) return Status::Error(args.out + ": no run of the sweep has finished yet");
  std::string tables = *is_static ? StaticSweepTables(outcomes, args) : SpikingSweepTables(outcomes, args);
  if (!missing.empty()) {
    tables += "\n" + std::to_string(outcomes.size()) + " of " + std::to_string(variants->size()) +
              " runs finished; not yet: " + missing.front() + (missing.size() > 1 ? " and others" : "") + "\n";
  }
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically((std::filesystem::path(args.out) / "summary.md").string(), tables));
  if (!*is_static) {
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((std::filesystem::path(args.out) / "summary.svg").string(),
                                              SpikingSweepPlot(outcomes, args)));
  }
  return tables;
}

Expected<SweepRequest> WithDefaultBatchSize(const SweepRequest& args) {
  SweepRequest settled = args;
  if (!args.batch_size_given) {
    auto is_static = IsStaticSweep(args);
    if (!is_static.ok()) return is_static.status();
    settled.common.batch_size = *is_static ? 32 : 1;
    settled.batch_size_given = true;
  }
  return settled;
}

Expected<std::string> RunSweep(const SweepRequest& given, const std::function<void(const std::string&)>& report) {
  auto settled = WithDefaultBatchSize(given);
  if (!settled.ok()) return settled.status();
  const SweepRequest& args = *settled;
  TAXEL_RETURN_IF_ERROR(CheckTrainSettings(args.common));
  if (args.jobs < 1 || args.jobs > 256) {
    return Status::Error("jobs: expected 1..256, found " + std::to_string(args.jobs));
  }
  auto variants = VariantsOf(args);
  if (!variants.ok()) return variants.status();
  TAXEL_RETURN_IF_ERROR(CheckSweepFolder(args));
  auto inputs = LoadSweepInputs(args);
  if (!inputs.ok()) return inputs.status();
  std::vector<ir::Model> models;
  for (const Variant& v : *variants) {
    auto model = ModelFor(*inputs, v);
    if (!model.ok()) return model.status();
    models.push_back(std::move(model).value());
  }
  TAXEL_RETURN_IF_ERROR(WriteSweepFile(args));
  std::vector<Status> statuses(variants->size());
  std::atomic<size_t> next{0};
  std::mutex reporting;
  size_t finished = 0;
  auto worker = [&] {
    for (size_t i = next++; i < variants->size(); i = next++) {
      const Variant& v = (*variants)[i];
      auto summary = TrainOne(args, *inputs, v, models[i]);
      statuses[i] = summary.status();
      std::lock_guard<std::mutex> lock(reporting);
      ++finished;
      if (report) report(ReportLine(finished, variants->size(), v.name(), summary));
    }
  };
  std::vector<std::thread> threads;
  for (uint32_t j = 0; j < std::max(1u, args.jobs); ++j) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  for (size_t i = 0; i < statuses.size(); ++i) {
    if (!statuses[i].ok()) return statuses[i].WithContext((*variants)[i].name());
  }
  return CollectSweep(args);
}

}  // namespace taxel::runs
