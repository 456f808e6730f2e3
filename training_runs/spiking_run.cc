#include "training_runs/spiking_run.h"

#include <cstdio>
#include <filesystem>

#include "training_runs/curves_svg.h"
#include "training_runs/epoch_loop.h"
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

namespace {

// The spiking trainer as the epoch loop drives it: accuracy on the test split, the validation
// part's choice, MSE on rates.
class SpikingEpochs final : public EpochTrainer {
 public:
  SpikingEpochs(train::Trainer& trainer, const TrainingRun& run, const train::LabeledSamples& train_set,
                const train::LabeledSamples& test_set, const train::LabeledSamples& validation_set)
      : trainer_(trainer), run_(run), train_set_(train_set), test_set_(test_set), validation_set_(validation_set) {}
  uint32_t epochs_done() const override { return trainer_.epochs_done(); }
  Status LoadState(const std::string& path) override { return trainer_.LoadState(path); }
  Status SaveState(const std::string& path) override { return trainer_.SaveState(path); }
  Expected<ir::Model> TrainedModel() const override { return trainer_.TrainedModel(); }

  EpochRecord RunEpoch(const std::function<void(size_t, size_t)>& progress) override {
    const bool has_validation = validation_set_.count > 0;
    const uint32_t epoch = trainer_.epochs_done() + 1;
    const train::EpochMetrics metrics =
        trainer_.RunEpoch(train_set_, test_set_, progress, has_validation ? &validation_set_ : nullptr);
    const RunSummary so_far = SummarizeHistory(trainer_.history());
    EpochRecord record;
    record.metrics_csv = MetricsCsv(trainer_.history());
    record.curves_svg = CurvesSvg(trainer_.history(), run_.label, {"MSE on spike rates", "accuracy", so_far.selected_epoch});
    char what[160];
    if (has_validation) {
      std::snprintf(what, sizeof what, "epoch %u, validation accuracy %.2f%%, test accuracy %.2f%%", metrics.epoch,
                    100.0 * metrics.validation_accuracy, 100.0 * metrics.test_accuracy);
    } else {
      std::snprintf(what, sizeof what, "epoch %u, test accuracy %.2f%%", metrics.epoch, 100.0 * metrics.test_accuracy);
    }
    record.checkpoint_note = what;
    record.checkpoints = {"final"};
    if (so_far.best_epoch == epoch) record.checkpoints.push_back("best");
    if (so_far.selected_epoch == epoch) record.checkpoints.push_back("selected");  // 0 without a validation part
    char validation_text[96] = "";
    if (has_validation) {
      std::snprintf(validation_text, sizeof validation_text, "  validation acc %6.2f%% (chosen @%u)",
                    100 * metrics.validation_accuracy, so_far.selected_epoch);
    }
    char line[512];
    std::snprintf(line, sizeof line,
                  "%s epoch %3u  lr %.0e  train loss %.4f acc %6.2f%%  test loss %.4f acc %6.2f%%  (best %.2f%% @%u)%s  %.2fs",
                  run_.label.c_str(), epoch, metrics.learning_rate, metrics.train_loss, 100 * metrics.train_accuracy,
                  metrics.test_loss, 100 * metrics.test_accuracy, 100 * so_far.best_accuracy, so_far.best_epoch,
                  validation_text, metrics.train_seconds);
    record.progress_line = line;
    record.row = {{"epoch", metrics.epoch},           {"learning_rate", metrics.learning_rate},
                  {"train_loss", metrics.train_loss}, {"train_accuracy", metrics.train_accuracy},
                  {"test_loss", metrics.test_loss},   {"test_accuracy", metrics.test_accuracy},
                  {"train_seconds", metrics.train_seconds}};
    if (has_validation) {
      record.row["validation_loss"] = metrics.validation_loss;
      record.row["validation_accuracy"] = metrics.validation_accuracy;
    }
    return record;
  }

 private:
  train::Trainer& trainer_;
  const TrainingRun& run_;
  const train::LabeledSamples train_set_, test_set_, validation_set_;
};

}  // namespace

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
  SpikingEpochs epochs(trainer, run, train_set, test_set, validation_set);
  EpochLoopOptions loop{run.out_dir, run.config, run.restart, run.verbose, run.label, run.options.epochs,
                        train_set.count, run.on_epoch, nullptr};
  if (has_validation) {
    loop.on_open = [&] {
      return WriteFileAtomically((fs::path(run.out_dir) / "validation.txt").string(),
                                 ValidationFileText(data.validation, data.validation_source));
    };
  }
  auto resumed_after = RunEpochLoop(epochs, loop);
  if (!resumed_after.ok()) return resumed_after.status();
  RunSummary summary = SummarizeHistory(trainer.history());
  summary.resumed_after = *resumed_after;
  return summary;
}

}  // namespace taxel::runs
