#include "training_runs/spiking_run.h"

#include <cstdio>
#include <filesystem>

#include "training_runs/curves_svg.h"
#include "training_runs/progress.h"
#include "training_runs/run_folder.h"
#include "data/validation_split.h"
#include "ir/model_export.h"

namespace taxel::runs {
namespace {

namespace fs = std::filesystem;

std::string MetricsCsv(const std::vector<train::EpochMetrics>& history) {
  std::string csv =
      "epoch,learning_rate,train_loss,train_accuracy,test_loss,test_accuracy,train_seconds,validation_loss,"
      "validation_accuracy\n";
  char line[256];
  for (const train::EpochMetrics& m : history) {
    std::snprintf(line, sizeof line, "%u,%.6g,%.6f,%.6f,%.6f,%.6f,%.3f,", m.epoch, m.learning_rate, m.train_loss,
                  m.train_accuracy, m.test_loss, m.test_accuracy, m.train_seconds);
    csv += line;
    if (m.has_validation) {
      std::snprintf(line, sizeof line, "%.6f,%.6f", m.validation_loss, m.validation_accuracy);
      csv += line;
    } else {
      csv += ",";  // no validation part: both columns empty
    }
    csv += "\n";
  }
  return csv;
}

}  // namespace

RunSummary SummarizeHistory(const std::vector<train::EpochMetrics>& history) {
  RunSummary summary;
  summary.epochs = static_cast<uint32_t>(history.size());
  double seconds = 0;
  // Compared as the state file stores them (float), so that a resumed run chooses as an
  // uninterrupted one does.
  auto f = [](double v) { return static_cast<float>(v); };
  const train::EpochMetrics* selected = nullptr;
  for (const train::EpochMetrics& m : history) {
    if (summary.best_epoch == 0 || f(m.test_accuracy) > f(summary.best_accuracy)) {
      summary.best_epoch = m.epoch;
      summary.best_accuracy = m.test_accuracy;
    }
    if (m.has_validation &&
        (selected == nullptr || f(m.validation_accuracy) > f(selected->validation_accuracy) ||
         (f(m.validation_accuracy) == f(selected->validation_accuracy) &&
          f(m.validation_loss) < f(selected->validation_loss)))) {
      selected = &m;
    }
    seconds += m.train_seconds;
  }
  if (selected != nullptr) {
    summary.selected_epoch = selected->epoch;
    summary.selected_validation_accuracy = selected->validation_accuracy;
    summary.selected_test_accuracy = selected->test_accuracy;
  }
  if (!history.empty()) {
    summary.final_accuracy = history.back().test_accuracy;
    summary.mean_train_seconds = seconds / static_cast<double>(history.size());
  }
  return summary;
}


nlohmann::json RunSummaryJson(const RunSummary& summary) {
  nlohmann::json json = {{"epochs", summary.epochs},
                         {"final_epoch", {{"epoch", summary.epochs}, {"test_accuracy", summary.final_accuracy}}},
                         {"best_test_epoch", {{"epoch", summary.best_epoch}, {"test_accuracy", summary.best_accuracy}}},
                         {"mean_train_seconds_per_epoch", summary.mean_train_seconds}};
  if (summary.has_validation()) {
    json["validation_chosen_epoch"] = {{"epoch", summary.selected_epoch},
                                       {"validation_accuracy", summary.selected_validation_accuracy},
                                       {"test_accuracy", summary.selected_test_accuracy}};
  }
  return json;
}

Expected<RunSummary> RunTraining(const TrainingRun& run, const data::TrainingData& data) {
  auto created = train::Trainer::Create(run.model, run.options);
  if (!created.ok()) return created.status();
  train::Trainer& trainer = **created;
  const train::LabeledSamples train_set = SamplesView(data.train), test_set = SamplesView(data.test);
  const train::LabeledSamples validation_set = SamplesView(data.validation);
  const bool has_validation = validation_set.count > 0;
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledSamples(train_set, trainer.network(), "training data '" + data.dir + "/train'"));
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledSamples(test_set, trainer.network(), "test data '" + data.dir + "/test'"));
  if (has_validation) {
    TAXEL_RETURN_IF_ERROR(train::CheckLabeledSamples(validation_set, trainer.network(),
                                                     "validation part of '" + data.dir + "/train'"));
  }

  auto resumed = OpenRunFolder(run.out_dir, run.config, run.restart,
                               [&](const std::string& state) { return trainer.LoadState(state); });
  if (!resumed.ok()) return resumed.status();
  if (has_validation) {
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((fs::path(run.out_dir) / "validation.txt").string(),
                                              ValidationFileText(data.validation, data.validation_source)));
  }
  const uint32_t resumed_after = *resumed ? trainer.epochs_done() : 0;
  const std::string state_path = (fs::path(run.out_dir) / "state.safetensors").string();
  if (run.verbose && resumed_after > 0) {
    std::printf("%s: resuming after epoch %u of %u\n", run.label.c_str(), resumed_after, run.options.epochs);
  }

  while (trainer.epochs_done() < run.options.epochs) {
    const uint32_t epoch = trainer.epochs_done() + 1;
    EpochProgress progress(run.label, epoch, run.options.epochs, train_set.count, run.verbose);
    const train::EpochMetrics metrics =
        trainer.RunEpoch(train_set, test_set, progress.callback(), has_validation ? &validation_set : nullptr);
    progress.Finish();
    const RunSummary so_far = SummarizeHistory(trainer.history());
    // Checkpoints first and the state last: a run stopped in between redoes this epoch, which
    // is deterministic, and rewrites the same files.
    const fs::path dir(run.out_dir);
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((dir / "metrics.csv").string(), MetricsCsv(trainer.history())));
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((dir / "curves.svg").string(), CurvesSvg(trainer.history(), run.label)));
    char what[160];
    if (has_validation) {
      std::snprintf(what, sizeof what, "epoch %u, validation accuracy %.2f%%, test accuracy %.2f%%", metrics.epoch,
                    100.0 * metrics.validation_accuracy, 100.0 * metrics.test_accuracy);
    } else {
      std::snprintf(what, sizeof what, "epoch %u, test accuracy %.2f%%", metrics.epoch, 100.0 * metrics.test_accuracy);
    }
    TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), run.out_dir, "final", what));
    if (so_far.best_epoch == epoch) TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), run.out_dir, "best", what));
    if (so_far.selected_epoch == epoch) {  // 0 without a validation part
      TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), run.out_dir, "selected", what));
    }
    TAXEL_RETURN_IF_ERROR(trainer.SaveState(state_path));
    if (run.verbose) {
      char validation_text[96] = "";
      if (has_validation) {
        std::snprintf(validation_text, sizeof validation_text, "  validation acc %6.2f%% (chosen @%u)",
                      100 * metrics.validation_accuracy, so_far.selected_epoch);
      }
      std::printf("%s epoch %3u  lr %.0e  train loss %.4f acc %6.2f%%  test loss %.4f acc %6.2f%%  (best %.2f%% @%u)%s  %.2fs\n",
                  run.label.c_str(), epoch, metrics.learning_rate, metrics.train_loss, 100 * metrics.train_accuracy,
                  metrics.test_loss, 100 * metrics.test_accuracy, 100 * so_far.best_accuracy, so_far.best_epoch,
                  validation_text, metrics.train_seconds);
      std::fflush(stdout);
    }
    if (run.on_epoch) {
      nlohmann::json row = {{"epoch", metrics.epoch},           {"learning_rate", metrics.learning_rate},
                            {"train_loss", metrics.train_loss}, {"train_accuracy", metrics.train_accuracy},
                            {"test_loss", metrics.test_loss},   {"test_accuracy", metrics.test_accuracy},
                            {"train_seconds", metrics.train_seconds}};
      if (has_validation) {
        row["validation_loss"] = metrics.validation_loss;
        row["validation_accuracy"] = metrics.validation_accuracy;
      }
      TAXEL_RETURN_IF_ERROR(run.on_epoch(row));
    }
  }
  RunSummary summary = SummarizeHistory(trainer.history());
  summary.resumed_after = resumed_after;
  return summary;
}

}  // namespace taxel::runs
