#include "training_runs/static_run.h"

#include <cstdio>
#include <filesystem>

#include "training_runs/curves_svg.h"
#include "training_runs/progress.h"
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

// The curves plot exact-match accuracy as "accuracy".
std::vector<train::EpochMetrics> ForCurves(const std::vector<train::StaticEpochMetrics>& history) {
  std::vector<train::EpochMetrics> out;
  for (const train::StaticEpochMetrics& m : history) {
    out.push_back({m.epoch, m.learning_rate, m.train.loss, m.train.exact_match, m.test.loss, m.test.exact_match,
                   m.train_seconds});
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
  csv += ",train_seconds\n";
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
    std::snprintf(cell, sizeof cell, ",%.3f\n", m.train_seconds);
    csv += cell;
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
  return {{"epoch", m.epoch}, {"learning_rate", m.learning_rate}, {"train", metrics(m.train)},
          {"test", metrics(m.test)}, {"train_seconds", m.train_seconds}};
}

Expected<StaticRunSummary> RunStaticTraining(const StaticTrainingRun& run, const data::BoundFrames& train_frames,
                                             const data::BoundFrames& test_frames) {
  auto created = train::StaticTrainer::Create(run.model, run.options);
  if (!created.ok()) return created.status();
  train::StaticTrainer& trainer = **created;
  const train::LabeledFrames train_set = View(train_frames), test_set = View(test_frames);
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledFrames(train_set, trainer.network(), "training frames"));
  TAXEL_RETURN_IF_ERROR(train::CheckLabeledFrames(test_set, trainer.network(), "test frames"));
  auto resumed = OpenRunFolder(run.out_dir, run.config, run.restart,
                               [&](const std::string& state) { return trainer.LoadState(state); });
  if (!resumed.ok()) return resumed.status();
  StaticRunSummary summary;
  summary.resumed_after = *resumed ? trainer.epochs_done() : 0;
  if (run.verbose && summary.resumed_after > 0) {
    std::printf("%s: resuming after epoch %u of %u\n", run.label.c_str(), summary.resumed_after, run.options.epochs);
  }
  const fs::path dir(run.out_dir);
  auto best_of = [](const std::vector<train::StaticEpochMetrics>& history) {
    train::StaticEpochMetrics best;
    for (const train::StaticEpochMetrics& m : history) {
      if (best.epoch == 0 || m.test.exact_match > best.test.exact_match) best = m;
    }
    return best;
  };
  while (trainer.epochs_done() < run.options.epochs) {
    const uint32_t epoch = trainer.epochs_done() + 1;
    EpochProgress progress(run.label, epoch, run.options.epochs, train_set.count, run.verbose);
    const train::StaticEpochMetrics m = trainer.RunEpoch(train_set, test_set, progress.callback());
    progress.Finish();
    const train::StaticEpochMetrics best = best_of(trainer.history());
    // Checkpoints first and the state last: a run stopped in between redoes this epoch, which
    // is deterministic, and rewrites the same files.
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((dir / "metrics.csv").string(),
                                              StaticMetricsCsv(trainer.history(), run.property_names)));
    TAXEL_RETURN_IF_ERROR(
        WriteFileAtomically((dir / "curves.svg").string(), CurvesSvg(ForCurves(trainer.history()), run.label)));
    char what[128];
    std::snprintf(what, sizeof what, "epoch %u, test exact-match %.2f%%, detection rate %.2f%%", m.epoch,
                  100 * m.test.exact_match, 100 * m.test.detection_rate);
    TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), run.out_dir, "final", what));
    if (best.epoch == epoch) TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), run.out_dir, "best", what));
    TAXEL_RETURN_IF_ERROR(trainer.SaveState((dir / "state.safetensors").string()));
    if (run.verbose) {
      std::printf("%s epoch %3u  lr %.0e  train loss %.4f exact %6.2f%%  test loss %.4f exact %6.2f%% detection "
                  "%6.2f%% mean %6.2f%%  %.2fs\n",
                  run.label.c_str(), epoch, m.learning_rate, m.train.loss, 100 * m.train.exact_match, m.test.loss,
                  100 * m.test.exact_match, 100 * m.test.detection_rate, 100 * m.test.mean_accuracy, m.train_seconds);
      std::fflush(stdout);
    }
    if (run.on_epoch) TAXEL_RETURN_IF_ERROR(run.on_epoch(StaticEpochJson(m, run.property_names)));
  }
  summary.epochs = trainer.epochs_done();
  summary.final_epoch = trainer.history().back();
  summary.best_epoch = best_of(trainer.history());
  double seconds = 0;
  for (const train::StaticEpochMetrics& m : trainer.history()) seconds += m.train_seconds;
  summary.mean_train_seconds = seconds / static_cast<double>(trainer.history().size());
  return summary;
}

}  // namespace taxel::runs
