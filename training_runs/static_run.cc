#include "training_runs/static_run.h"

#include <cstdio>
#include <filesystem>

#include "training_runs/curves_svg.h"
#include "training_runs/epoch_loop.h"
#include "training_runs/run_folder.h"

namespace taxel::runs {
namespace {

namespace fs = std::filesystem;

train::LabeledFrames View(const data::BoundFrames& frames) {
  train::LabeledFrames view;
  for (const std::vector<float>& input : frames.inputs) view.inputs.push_back(input.data());
  view.targets = frames.targets.data();
  view.count = frames.count;
  return view;
}

// The curves plot exact-match accuracy in the accuracy panel.
std::vector<train::EpochMetrics> ForCurves(const std::vector<train::StaticEpochMetrics>& history) {
  std::vector<train::EpochMetrics> out;
  for (const train::StaticEpochMetrics& m : history) {
    train::EpochMetrics curve{m.epoch, m.learning_rate, m.train.loss, m.train.exact_match, m.test.loss,
                              m.test.exact_match, m.train_seconds};
    curve.has_validation = m.has_validation;
    curve.validation_loss = m.validation.loss;
    curve.validation_accuracy = m.validation.exact_match;
    out.push_back(curve);
  }
  return out;
}

}  // namespace

std::string StaticMetricsCsv(const std::vector<train::StaticEpochMetrics>& history,
                             const std::vector<std::string>& property_names) {
  std::string csv =
      "epoch,learning_rate,train_loss,train_exact_match,train_detection_rate,train_mean_accuracy,test_loss,"
      "test_exact_match,test_detection_rate,test_mean_accuracy";
  for (const std::string& name : property_names) csv += ",test_accuracy_" + name;
  csv += ",train_seconds";
  // Runs with a validation part add its columns (runs without one keep the file as it was).
  const bool validation = !history.empty() && history.front().has_validation;
  if (validation) csv += ",validation_loss,validation_exact_match,validation_detection_rate,validation_mean_accuracy";
  csv += "\n";
  char cell[64];
  for (const train::StaticEpochMetrics& m : history) {
    std::snprintf(cell, sizeof cell, "%u,%.6g", m.epoch, m.learning_rate);
    csv += cell;
    for (double v : {m.train.loss, m.train.exact_match, m.train.detection_rate, m.train.mean_accuracy, m.test.loss,
                     m.test.exact_match, m.test.detection_rate, m.test.mean_accuracy}) {
      std::snprintf(cell, sizeof cell, ",%.6f", v);
      csv += cell;
    }
    for (double v : m.test.property_accuracy) {
      std::snprintf(cell, sizeof cell, ",%.6f", v);
      csv += cell;
    }
    std::snprintf(cell, sizeof cell, ",%.3f", m.train_seconds);
    csv += cell;
    if (validation) {
      for (double v : {m.validation.loss, m.validation.exact_match, m.validation.detection_rate,
                       m.validation.mean_accuracy}) {
        std::snprintf(cell, sizeof cell, ",%.6f", v);
        csv += cell;
      }
    }
    csv += "\n";
  }
  return csv;
}

nlohmann::json StaticEpochJson(const train::StaticEpochMetrics& m, const std::vector<std::string>& property_names) {
  auto metrics = [&](const train::MultiLabelMetrics& split) {
    nlohmann::json properties = nlohmann::json::object();
    for (size_t j = 0; j < split.property_accuracy.size(); ++j) {
      properties[j < property_names.size() ? property_names[j] : "output" + std::to_string(j)] = split.property_accuracy[j];
    }
    return nlohmann::json{{"loss", split.loss}, {"exact_match", split.exact_match},
                          {"detection_rate", split.detection_rate}, {"mean_accuracy", split.mean_accuracy},
                          {"property_accuracy", properties}};
  };
  nlohmann::json json = {{"epoch", m.epoch}, {"learning_rate", m.learning_rate}, {"train", metrics(m.train)},
                         {"test", metrics(m.test)}, {"train_seconds", m.train_seconds}};
  if (m.has_validation) json["validation"] = metrics(m.validation);
  return json;
}

namespace {

train::StaticEpochMetrics BestOf(const std::vector<train::StaticEpochMetrics>& history) {
  train::StaticEpochMetrics best;
  for (const train::StaticEpochMetrics& m : history) {
    if (best.epoch == 0 || m.test.exact_match > best.test.exact_match) best = m;
  }
  return best;
}

// Compared as the state file stores them (float), so that a resumed run chooses as an
// uninterrupted one does; epoch 0 when the run has no validation part.
train::StaticEpochMetrics SelectedOf(const std::vector<train::StaticEpochMetrics>& history) {
  auto f = [](double v) { return static_cast<float>(v); };
  train::StaticEpochMetrics selected;
  for (const train::StaticEpochMetrics& m : history) {
    if (!m.has_validation) continue;
    if (selected.epoch == 0 || f(m.validation.exact_match) > f(selected.validation.exact_match) ||
        (f(m.validation.exact_match) == f(selected.validation.exact_match) &&
         f(m.validation.loss) < f(selected.validation.loss))) {
      selected = m;
    }
  }
  return selected;
}

// The static trainer as the epoch loop drives it: multi-label metrics, the best epoch by test
// exact-match accuracy.
class StaticEpochs final : public EpochTrainer {
 public:
  StaticEpochs(train::StaticTrainer& trainer, const StaticTrainingRun& run, const train::LabeledFrames& train_set,
               const train::LabeledFrames& test_set, const train::LabeledFrames* validation_set)
      : trainer_(trainer), run_(run), train_set_(train_set), test_set_(test_set), validation_set_(validation_set) {}
  uint32_t epochs_done() const override { return trainer_.epochs_done(); }
  Status LoadState(const std::string& path) override { return trainer_.LoadState(path); }
  Status SaveState(const std::string& path) override { return trainer_.SaveState(path); }
  Expected<ir::Model> TrainedModel() const override { return trainer_.TrainedModel(); }

  EpochRecord RunEpoch(const std::function<void(size_t, size_t)>& progress) override {
    const uint32_t epoch = trainer_.epochs_done() + 1;
    const train::StaticEpochMetrics m = trainer_.RunEpoch(train_set_, test_set_, progress, validation_set_);
    EpochRecord record;
    record.metrics_csv = StaticMetricsCsv(trainer_.history(), run_.property_names);
    const std::string loss = run_.options.loss == train::StaticLoss::kBinaryCrossEntropy ? "BCE" : "MSE";
    record.curves_svg =
        CurvesSvg(ForCurves(trainer_.history()), run_.label, {loss, "exact match", SelectedOf(trainer_.history()).epoch});
    char what[128];
    std::snprintf(what, sizeof what, "epoch %u, test exact-match %.2f%%, detection rate %.2f%%", m.epoch,
                  100 * m.test.exact_match, 100 * m.test.detection_rate);
    record.checkpoint_note = what;
    record.checkpoints = {"final"};
    if (BestOf(trainer_.history()).epoch == epoch) record.checkpoints.push_back("best");
    const uint32_t selected = SelectedOf(trainer_.history()).epoch;
    if (selected == epoch) record.checkpoints.push_back("selected");  // 0 without a validation part
    char validation_text[96] = "";
    if (m.has_validation) {
      std::snprintf(validation_text, sizeof validation_text, "  validation exact %6.2f%% (chosen @%u)",
                    100 * m.validation.exact_match, selected);
    }
    char line[512];
    std::snprintf(line, sizeof line,
                  "%s epoch %3u  lr %.0e  train loss %.4f exact %6.2f%%  test loss %.4f exact %6.2f%% detection "
                  "%6.2f%% mean %6.2f%%%s  %.2fs",
                  run_.label.c_str(), epoch, m.learning_rate, m.train.loss, 100 * m.train.exact_match, m.test.loss,
                  100 * m.test.exact_match, 100 * m.test.detection_rate, 100 * m.test.mean_accuracy, validation_text,
                  m.train_seconds);
    record.progress_line = line;
    record.row = StaticEpochJson(m, run_.property_names);
    return record;
  }

 private:
  train::StaticTrainer& trainer_;
  const StaticTrainingRun& run_;
  const train::LabeledFrames train_set_, test_set_;
  const train::LabeledFrames* validation_set_;
};

}  // namespace

Expected<StaticRunSummary> RunStaticTraining(StaticTrainingRun& run, const data::BoundFrames& train_frames,
                                             const data::BoundFrames& test_frames,
                                             const data::BoundFrames* validation_frames) {
  ir::Model model = std::move(run.model);
  run.model = ir::Model{};
  run.model.name = model.name;
  auto created = train::StaticTrainer::Create(std::move(model), run.options);
  if (!created.ok()) return created.status();
  train::StaticTrainer& trainer = **created;
  const train::LabeledFrames train_set = View(train_frames), test_set = View(test_frames);
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledFrames(train_set, trainer.network(), "training frames"));
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledFrames(test_set, trainer.network(), "test frames"));
  train::LabeledFrames validation_set;
  if (validation_frames != nullptr) {
    validation_set = View(*validation_frames);
    TAXEL_RETURN_IF_ERROR(train::CheckLabeledFrames(validation_set, trainer.network(), "validation frames"));
  }
  StaticEpochs epochs(trainer, run, train_set, test_set, validation_frames != nullptr ? &validation_set : nullptr);
  EpochLoopOptions loop{run.out_dir, run.config, run.restart, run.verbose, run.label, run.options.epochs,
                        train_set.count, run.on_epoch, nullptr};
  if (validation_frames != nullptr) {
    loop.on_open = [&] {
      return WriteFileAtomically((fs::path(run.out_dir) / "validation.txt").string(), run.validation_file_text);
    };
  }
  auto resumed_after = RunEpochLoop(epochs, loop);
  if (!resumed_after.ok()) return resumed_after.status();
  StaticRunSummary summary;
  summary.resumed_after = *resumed_after;
  summary.epochs = trainer.epochs_done();
  summary.final_epoch = trainer.history().back();
  summary.best_epoch = BestOf(trainer.history());
  summary.selected_epoch = SelectedOf(trainer.history());
  double seconds = 0;
  for (const train::StaticEpochMetrics& m : trainer.history()) seconds += m.train_seconds;
  summary.mean_train_seconds = seconds / static_cast<double>(trainer.history().size());
  return summary;
}

}  // namespace taxel::runs
