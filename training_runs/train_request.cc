#include "training_runs/train_request.h"

#include <sys/resource.h>

#include <cstdio>
#include <filesystem>
#include <optional>

#include "data/frame_binding.h"
#include "data/training_data.h"
#include "data/validation_split.h"
#include "ir/model_import.h"
#include "ir/validate.h"
#include "training_runs/run_folder.h"
#include "training_runs/spiking_run.h"
#include "training_runs/static_run.h"
#include "train/init.h"

namespace taxel::runs {
namespace {

std::string DefaultOutDir(const TrainRequest& args) {
  return "runs/" + std::filesystem::path(args.model).stem().string() + "-seed" + std::to_string(args.common.seed);
}

// What a static run trains on: the frames folder, its validation part and the three splits bound
// to the model's inputs and outputs.
struct StaticInputs {
  data::FrameDataset data;
  data::FrameSplit validation;
  std::string validation_how;
  data::BoundFrames train_frames, test_frames;
  std::optional<data::BoundFrames> validation_frames;
};

Expected<StaticInputs> PrepareStatic(const TrainRequest& args, const ir::Model& model) {
  if (args.common.UsesSpikingOnlyOptions()) {
    return Status::Error(args.model + ": --lr-schedule, --weight-decay, --surrogate-half-width, "
                         "--learn-lif and --augment-* are for spiking models; this model is static");
  }
  auto analysis = ir::ValidateModel(model);
  if (!analysis.ok()) return analysis.status();
  if (args.loss == "bce" && !std::holds_alternative<ir::Sigmoid>(model.layers[analysis->output].kind)) {
    // The trainer refuses it too; said here so that a sweep refuses it before submitting.
    return Status::Error(args.model + ": binary cross-entropy needs a sigmoid output layer; end the model with "
                         "sigmoid or train with --loss mse");
  }
  const uint32_t outputs = static_cast<uint32_t>(analysis->shapes[analysis->output].elements());
  StaticInputs in;
  auto data = data::LoadFrameDataset(args.data);
  if (!data.ok()) return data.status();
  in.data = std::move(data).value();
  if (!args.common.validation.empty()) {
    auto choice = data::ChooseValidationTrials(in.data.train, args.common.validation, args.common.validation_seed);
    if (!choice.ok()) return choice.status();
    in.validation = data::SplitOffTrials(in.data.train, choice->held_out);
    in.validation_how = choice->how;
  }
  const std::vector<data::InputBinding> bindings = data::BindingsOf(model.inputs);
  auto train_frames = data::BindFrames(in.data.train, bindings, outputs);
  if (!train_frames.ok()) return train_frames.status();
  in.train_frames = std::move(train_frames).value();
  auto test_frames = data::BindFrames(in.data.test, bindings, outputs);
  if (!test_frames.ok()) return test_frames.status();
  in.test_frames = std::move(test_frames).value();
  if (in.validation.num_frames > 0) {
    auto bound = data::BindFrames(in.validation, bindings, outputs);
    if (!bound.ok()) return bound.status();
    in.validation_frames = std::move(bound).value();
  }
  return in;
}

// Static models train on a frames folder (taxel simulate's layout): multi-label BCE or MSE,
// shuffled mini-batches (32 unless --batch-size says otherwise).
Expected<nlohmann::json> TrainStatic(const TrainRequest& args, ir::Model model) {
  auto prepared = PrepareStatic(args, model);
  if (!prepared.ok()) return prepared.status();
  const StaticInputs& in = *prepared;

  StaticTrainingRun run;
  run.model = std::move(model);
  const train::TrainOptions common = TrainOptionsFrom(args.common);
  run.options.epochs = common.epochs;
  run.options.batch_size = args.batch_size_given ? common.batch_size : 32;
  run.options.learning_rate = common.learning_rate;
  run.options.lr_step_epochs = common.lr_step_epochs;
  run.options.lr_step_factor = common.lr_step_factor;
  run.options.seed = common.seed;
  run.options.shuffle = true;
  run.options.threads = args.common.threads;
  run.options.loss = args.loss == "mse" ? train::StaticLoss::kMeanSquaredError : train::StaticLoss::kBinaryCrossEntropy;
  run.property_names = in.data.property_names;
  run.out_dir = args.out.empty() ? DefaultOutDir(args) : args.out;
  TrainSettings identity = args.common;
  identity.batch_size = run.options.batch_size;
  run.config = RunConfigJson(args.model, args.data, identity) + "loss " + args.loss + "\n" + args.identity_suffix;
  run.restart = args.restart;
  run.verbose = args.verbose;
  run.on_epoch = args.on_epoch;
  run.label = run.model.name;
  if (in.validation_frames) run.validation_file_text = data::ValidationFileText(in.validation, in.validation_how);
  if (args.verbose && in.data.simulated.value_or(false)) std::printf("%s: simulated grasp data (see its dataset.json)\n", args.data.c_str());
  auto summary = RunStaticTraining(run, in.train_frames, in.test_frames, in.validation_frames ? &*in.validation_frames : nullptr);
  if (!summary.ok()) return summary.status();
  const train::StaticEpochMetrics& last = summary->final_epoch;
  // What the comparison tables read: the final epoch (a fixed epoch count, not chosen on the
  // test split), the test-chosen best beside it, the time per epoch and the peak memory.
  auto metrics_json = [&](const train::MultiLabelMetrics& m) {
    nlohmann::json properties;
    for (size_t j = 0; j < m.property_accuracy.size() && j < run.property_names.size(); ++j) {
      properties[run.property_names[j]] = m.property_accuracy[j];
    }
    return nlohmann::json{{"loss", m.loss}, {"exact_match", m.exact_match}, {"detection_rate", m.detection_rate},
                          {"mean_accuracy", m.mean_accuracy}, {"property_accuracy", properties}};
  };
  struct rusage usage {};
  getrusage(RUSAGE_SELF, &usage);
  const nlohmann::json base_report = {
      {"model", run.model.name}, {"data", AbsolutePath(args.data)}, {"simulated", in.data.simulated.value_or(false)},
      {"epochs", summary->epochs}, {"batch_size", run.options.batch_size}, {"threads", run.options.threads},
      {"train_frames", in.train_frames.count}, {"test_frames", in.test_frames.count},
      {"final_epoch", {{"epoch", last.epoch}, {"test", metrics_json(last.test)}, {"train", metrics_json(last.train)}}},
      {"best_test_epoch", {{"epoch", summary->best_epoch.epoch}, {"test", metrics_json(summary->best_epoch.test)}}},
      {"mean_train_seconds_per_epoch", summary->mean_train_seconds},
      {"peak_rss_mb", static_cast<double>(usage.ru_maxrss) / 1024.0}};
  nlohmann::json report = base_report;
  report.update(args.summary_extra);
  if (summary->has_validation()) {
    const train::StaticEpochMetrics& chosen = summary->selected_epoch;
    report["validation_frames"] = in.validation_frames->count;
    report["validation_trials"] = in.validation.files.size();
    report["validation_chosen_epoch"] = {{"epoch", chosen.epoch},
                                         {"validation", metrics_json(chosen.validation)},
                                         {"test", metrics_json(chosen.test)}};
  }
  TAXEL_RETURN_IF_ERROR(WriteSummary(run.out_dir, report));
  if (!args.verbose) return report;
  std::printf("final epoch %u: test exact-match %.2f%%, detection rate %.2f%%, mean per-property accuracy %.2f%%\n",
              last.epoch, 100 * last.test.exact_match, 100 * last.test.detection_rate, 100 * last.test.mean_accuracy);
  if (summary->has_validation()) {
    const train::StaticEpochMetrics& chosen = summary->selected_epoch;
    std::printf("epoch chosen on the validation part (%zu trials, %zu frames): %u, validation exact-match %.2f%%, "
                "test exact-match %.2f%%, detection rate %.2f%%\n",
                in.validation.files.size(), in.validation_frames->count, chosen.epoch, 100 * chosen.validation.exact_match,
                100 * chosen.test.exact_match, 100 * chosen.test.detection_rate);
  }
  std::printf("best test epoch (chosen on the test split) %u: exact-match %.2f%%; %.2f s per training epoch\n",
              summary->best_epoch.epoch, 100 * summary->best_epoch.test.exact_match, summary->mean_train_seconds);
  std::printf("wrote %s/{best,final%s}.pbtxt (+ .safetensors), metrics.csv, curves.svg, summary.json%s\n",
              run.out_dir.c_str(), summary->has_validation() ? ",selected" : "",
              summary->has_validation() ? ", validation.txt" : "");
  return report;
}

Expected<nlohmann::json> TrainSpiking(const TrainRequest& args, ir::Model model) {
  if (args.loss != "bce") {
    return Status::Error(args.model + ": --loss is for static models; spiking models train with MSE on rates");
  }
  auto data = data::LoadTrainingData(args.data);
  if (!data.ok()) return data.status();
  if (!args.common.validation.empty()) {
    TAXEL_RETURN_IF_ERROR(data::HoldOutValidation(*data, args.common.validation, args.common.validation_seed));
  }
  TrainingRun run;
  run.model = std::move(model);
  run.options = TrainOptionsFrom(args.common);
  run.out_dir = args.out.empty() ? DefaultOutDir(args) : args.out;
  run.config = RunConfigJson(args.model, args.data, args.common) + args.identity_suffix;
  run.restart = args.restart;
  run.verbose = args.verbose;
  run.on_epoch = args.on_epoch;
  run.label = run.model.name;
  auto summary = RunTraining(run, *data);
  if (!summary.ok()) return summary.status();
  nlohmann::json full = RunSummaryJson(*summary);
  full.update({{"model", run.model.name}, {"data", AbsolutePath(args.data)}, {"batch_size", run.options.batch_size},
               {"threads", run.options.network.threads}, {"train_samples", data->train.size()},
               {"test_samples", data->test.size()}});
  if (summary->has_validation()) full["validation_samples"] = data->validation.size();
  full.update(args.summary_extra);
  TAXEL_RETURN_IF_ERROR(WriteSummary(run.out_dir, full));
  if (!args.verbose) return full;
  if (summary->has_validation()) {
    std::printf("epoch chosen on the validation part (%zu samples): %u, validation %.2f%%, test %.2f%%\n",
                data->validation.size(), summary->selected_epoch, 100 * summary->selected_validation_accuracy,
                100 * summary->selected_test_accuracy);
  }
  std::printf("best test accuracy (chosen on the test split) %.2f%% at epoch %u of %u; final %.2f%%; %.2f s per training epoch\n",
              100 * summary->best_accuracy, summary->best_epoch, summary->epochs, 100 * summary->final_accuracy,
              summary->mean_train_seconds);
  std::printf("wrote %s/{best,final%s}.pbtxt (+ .safetensors), metrics.csv, curves.svg, summary.json%s\n",
              run.out_dir.c_str(), summary->has_validation() ? ",selected" : "",
              summary->has_validation() ? ", validation.txt" : "");
  return full;
}

}  // namespace

Status CheckTrainSettings(const TrainSettings& c) {
  auto out_of_range = [](const std::string& what, const std::string& expected, const std::string& found) {
    return Status::Error(what + ": expected " + expected + ", found " + found);
  };
  if (c.epochs < 1 || c.epochs > 100000) return out_of_range("epochs", "1..100000", std::to_string(c.epochs));
  if (c.batch_size < 1 || c.batch_size > 4096) return out_of_range("batch size", "1..4096", std::to_string(c.batch_size));
  if (c.threads < 1 || c.threads > 256) return out_of_range("threads", "1..256", std::to_string(c.threads));
  if (c.lr_schedule != "step" && c.lr_schedule != "cosine") {
    return out_of_range("learning-rate schedule", "step or cosine", "'" + c.lr_schedule + "'");
  }
  if (c.augment_mirror != "none" && c.augment_mirror != "x" && c.augment_mirror != "y") {
    return out_of_range("mirror axis", "none, x or y", "'" + c.augment_mirror + "'");
  }
  if (!(c.surrogate_half_width > 0.f && c.surrogate_half_width <= 100.f)) {
    return out_of_range("surrogate half width", "(0, 100]", std::to_string(c.surrogate_half_width));
  }
  // The learning rate, its factor, the weight decay and the augmentation's probabilities and
  // reach are the trainers' own checks (Trainer::Create).
  return Status::Ok();
}

Expected<nlohmann::json> TrainModel(const TrainRequest& request) {
  // The checks the CLI's options make, for callers that do not come through it.
  TAXEL_RETURN_IF_ERROR(CheckTrainSettings(request.common));
  if (request.loss != "bce" && request.loss != "mse") {
    return Status::Error("loss: expected bce or mse, found '" + request.loss + "'");
  }
  auto model = LoadModelForTraining(request.model, request.common);
  if (!model.ok()) return model.status();
  if (model->is_static()) return TrainStatic(request, std::move(model).value());
  return TrainSpiking(request, std::move(model).value());
}

Status CheckStaticTrainRequest(const TrainRequest& request) {
  TAXEL_RETURN_IF_ERROR(CheckTrainSettings(request.common));
  if (request.loss != "bce" && request.loss != "mse") {
    return Status::Error("loss: expected bce or mse, found '" + request.loss + "'");
  }
  auto model = LoadModelForTraining(request.model, request.common);
  if (!model.ok()) return model.status();
  if (!model->is_static()) return Status::Error(request.model + ": expected a static model, found a spiking one");
  return PrepareStatic(request, *model).status();
}

Expected<ir::Model> LoadModelForTraining(const std::string& path, const TrainSettings& args) {
  ir::ImportOptions options;
  options.architecture_only = !args.init_from_model;
  auto model = ir::ImportModelFile(path, options);
  if (!model.ok()) return model.status();
  if (!args.init_from_model) {
    TAXEL_RETURN_IF_ERROR(train::CheckInitializable(*model, path));
    train::InitializeParameters(*model, args.seed);
  }
  return model;
}

train::TrainOptions TrainOptionsFrom(const TrainSettings& args) {
  train::TrainOptions options;
  options.epochs = args.epochs;
  options.batch_size = args.batch_size;
  options.learning_rate = args.learning_rate;
  options.lr_step_epochs = args.lr_step_epochs;
  options.lr_step_factor = args.lr_step_factor;
  options.seed = args.seed;
  options.shuffle = args.shuffle;
  options.network.threads = args.threads;
  options.schedule = args.lr_schedule == "cosine" ? train::LearningRateSchedule::kCosine : train::LearningRateSchedule::kStep;
  options.weight_decay = args.weight_decay;
  options.network.spike.surrogate_half_width = args.surrogate_half_width;
  options.augmentation.max_shift = args.augment_shift;
  options.augmentation.jitter = args.augment_jitter;
  options.augmentation.taxel_dropout = args.augment_taxel_dropout;
  options.augmentation.polarity_flip = args.augment_polarity_flip;
  options.augmentation.mirror_axis = args.augment_mirror == "none" ? 0 : args.augment_mirror[0];
  options.network.learn_lif_parameters = args.learn_lif;
  return options;
}

namespace {

// The options added after the reference's (all spiking-only) that differ from their defaults:
// what a run's identity adds, and what static models refuse.
nlohmann::json NonDefaultLaterOptions(const TrainSettings& args) {
  const TrainSettings defaults;
  nlohmann::json set = nlohmann::json::object();
  if (!args.validation.empty()) {
    set["validation"] = args.validation;
    set["validation_seed"] = args.validation_seed;
  }
  if (args.lr_schedule != defaults.lr_schedule) set["lr_schedule"] = args.lr_schedule;
  if (args.weight_decay != defaults.weight_decay) set["weight_decay"] = args.weight_decay;
  if (args.surrogate_half_width != defaults.surrogate_half_width) {
    set["surrogate_half_width"] = args.surrogate_half_width;
  }
  if (args.augment_shift != 0) set["augment_shift"] = args.augment_shift;
  if (args.augment_jitter != 0) set["augment_jitter"] = args.augment_jitter;
  if (args.augment_taxel_dropout != 0) set["augment_taxel_dropout"] = args.augment_taxel_dropout;
  if (args.augment_polarity_flip != 0) set["augment_polarity_flip"] = args.augment_polarity_flip;
  if (args.augment_mirror != defaults.augment_mirror) set["augment_mirror"] = args.augment_mirror;
  if (args.learn_lif) set["learn_lif"] = true;
  return set;
}

}  // namespace

bool TrainSettings::UsesSpikingOnlyOptions() const {
  nlohmann::json set = NonDefaultLaterOptions(*this);
  set.erase("validation"), set.erase("validation_seed");  // both families hold out a validation part
  return !set.empty();
}

std::string RunConfigJson(const std::string& model, const std::string& data, const TrainSettings& args) {
  // Epochs are left out: a finished run can be extended with more.
  nlohmann::json config = {{"model", AbsolutePath(model)},
                           {"data", AbsolutePath(data)},
                           {"seed", args.seed},
                           {"batch_size", args.batch_size},
                           {"learning_rate", args.learning_rate},
                           {"lr_step_epochs", args.lr_step_epochs},
                           {"lr_step_factor", args.lr_step_factor},
                           {"shuffle", args.shuffle},
                           {"init_from_model", args.init_from_model}};
  // Options added later appear only when set, so that the folders of earlier runs still resume.
  config.update(NonDefaultLaterOptions(args));
  if (config.contains("lr_schedule")) config["epochs"] = args.epochs;  // a cosine schedule depends on it: no extending
  return JsonText(config) + "\n";
}

}  // namespace taxel::runs
