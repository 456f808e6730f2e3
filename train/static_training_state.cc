// Static trainer checkpoints for resuming: parameters, Adam moments, the epoch and step counts
// and the per-epoch history, in one safetensors file.
#include <map>

#include "train/state_tensors.h"
#include "train/adam.h"
#include "train/static_network.h"
#include "train/static_trainer.h"

namespace taxel::train {
namespace {

// epoch, lr, seconds; then loss, exact, detection, mean accuracy and per-property accuracy for
// the training steps and then the test frames.
size_t HistoryColumns(uint32_t properties) { return 3 + 2 * (4 + size_t{properties}); }

void AppendMetrics(const MultiLabelMetrics& m, std::vector<float>& row) {
  for (double v : {m.loss, m.exact_match, m.detection_rate, m.mean_accuracy}) row.push_back(static_cast<float>(v));
  for (double v : m.property_accuracy) row.push_back(static_cast<float>(v));
}

MultiLabelMetrics MetricsFrom(const float* r, uint32_t properties) {
  MultiLabelMetrics m;
  m.loss = r[0], m.exact_match = r[1], m.detection_rate = r[2], m.mean_accuracy = r[3];
  m.property_accuracy.assign(r + 4, r + 4 + properties);
  return m;
}

}  // namespace

Status StaticTrainer::SaveState(const std::string& path) const {
  StateTensors tensors;
  AddOptimizerState(network_->parameters(), *optimizer_, epochs_done_, tensors);
  const uint32_t properties = network_->outputs();
  FloatTensor history{{static_cast<int64_t>(history_.size()), static_cast<int64_t>(HistoryColumns(properties))}, {}};
  for (const StaticEpochMetrics& m : history_) {
    for (double v : {static_cast<double>(m.epoch), m.learning_rate, m.train_seconds}) {
      history.data.push_back(static_cast<float>(v));
    }
    AppendMetrics(m.train, history.data);
    AppendMetrics(m.test, history.data);
  }
  if (!history_.empty()) tensors.Own("history", std::move(history));
  // A held-out validation part's metrics apart, so that states of runs without one stay as they were.
  if (!history_.empty() && history_.front().has_validation) {
    FloatTensor validation{{static_cast<int64_t>(history_.size()), static_cast<int64_t>(4 + properties)}, {}};
    for (const StaticEpochMetrics& m : history_) AppendMetrics(m.validation, validation.data);
    tensors.Own("validation_history", std::move(validation));
  }
  return tensors.Write(path);
}

Status StaticTrainer::LoadState(const std::string& path) {
  auto file = SafetensorsFile::Open(path);
  if (!file.ok()) return file.status();
  return LoadState(*file);
}

Status StaticTrainer::LoadState(const SafetensorsFile& file) {
  auto epochs = RestoreOptimizerState(file, network_->parameters(), *optimizer_);
  if (!epochs.ok()) return epochs.status();
  const uint32_t properties = network_->outputs();
  const size_t columns = HistoryColumns(properties);
  std::vector<StaticEpochMetrics> history;
  if (*epochs > 0) {
    std::vector<float> rows(size_t{*epochs} * columns);
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "history", rows));
    for (uint32_t e = 0; e < *epochs; ++e) {
      const float* r = rows.data() + e * columns;
      StaticEpochMetrics m;
      m.epoch = e + 1;
      m.learning_rate = r[1];
      m.train_seconds = r[2];
      m.train = MetricsFrom(r + 3, properties);
      m.test = MetricsFrom(r + 3 + 4 + properties, properties);
      history.push_back(std::move(m));
    }
    if (file.contains("validation_history")) {
      std::vector<float> validation(size_t{*epochs} * (4 + properties));
      TAXEL_RETURN_IF_ERROR(RestoreVector(file, "validation_history", validation));
      for (uint32_t e = 0; e < *epochs; ++e) {
        history[e].has_validation = true;
        history[e].validation = MetricsFrom(validation.data() + size_t{e} * (4 + properties), properties);
      }
    }
  }
  epochs_done_ = *epochs;
  history_ = std::move(history);
  return Status::Ok();
}

}  // namespace taxel::train
