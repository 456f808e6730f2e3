// Trainer checkpoints for resuming: one safetensors file holding the parameters, running
// statistics, optimizer moments, the epoch count and the per-epoch history.
#include <map>

#include "train/state_tensors.h"
#include "train/adam.h"
#include "train/network.h"
#include "train/trainer.h"

namespace taxel::train {
namespace {

constexpr int kHistoryColumns = 7;

}  // namespace

Status Trainer::SaveState(const std::string& path) const {
  StateTensors tensors;
  AddOptimizerState(network_->parameters(), *optimizer_, epochs_done_, tensors);
  for (Parameter* buffer : network_->buffers()) tensors.View("buffer/" + buffer->name, buffer->value);
  FloatTensor history{{static_cast<int64_t>(history_.size()), kHistoryColumns}, {}};
  for (const EpochMetrics& m : history_) {
    for (double v : {static_cast<double>(m.epoch), m.learning_rate, m.train_loss, m.train_accuracy, m.test_loss,
                     m.test_accuracy, m.train_seconds}) {
      history.data.push_back(static_cast<float>(v));
    }
  }
  if (!history_.empty()) tensors.Own("history", std::move(history));
  // Runs with a held-out validation part keep its two columns apart, so that states of runs
  // without one stay as they were.
  if (!history_.empty() && history_.front().has_validation) {
    FloatTensor validation{{static_cast<int64_t>(history_.size()), 2}, {}};
    for (const EpochMetrics& m : history_) {
      validation.data.push_back(static_cast<float>(m.validation_loss));
      validation.data.push_back(static_cast<float>(m.validation_accuracy));
    }
    tensors.Own("validation_history", std::move(validation));
  }
  return tensors.Write(path);
}

Status Trainer::LoadState(const std::string& path) {
  auto file = SafetensorsFile::Open(path);
  if (!file.ok()) return file.status();
  return LoadState(*file);
}

Status Trainer::LoadState(const SafetensorsFile& file) {
  auto epochs = RestoreOptimizerState(file, network_->parameters(), *optimizer_);
  if (!epochs.ok()) return epochs.status();
  for (Parameter* buffer : network_->buffers()) {
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "buffer/" + buffer->name, buffer->value));
  }
  epochs_done_ = *epochs;
  history_.clear();
  if (epochs_done_ > 0) {
    std::vector<float> rows(size_t{epochs_done_} * kHistoryColumns);
    TAXEL_RETURN_IF_ERROR(RestoreVector(file, "history", rows));
    for (uint32_t e = 0; e < epochs_done_; ++e) {
      const float* r = rows.data() + size_t{e} * kHistoryColumns;
      auto epoch = CountFromFloat(file, "history epoch " + std::to_string(e + 1), r[0], epochs_done_);
      if (!epoch.ok()) return epoch.status();
      history_.push_back(EpochMetrics{*epoch, r[1], r[2], r[3], r[4], r[5], r[6]});
    }
    if (file.contains("validation_history")) {
      std::vector<float> validation(size_t{epochs_done_} * 2);
      TAXEL_RETURN_IF_ERROR(RestoreVector(file, "validation_history", validation));
      for (uint32_t e = 0; e < epochs_done_; ++e) {
        history_[e].has_validation = true;
        history_[e].validation_loss = validation[2 * e];
        history_[e].validation_accuracy = validation[2 * e + 1];
      }
    }
  }
  return Status::Ok();
}

}  // namespace taxel::train
