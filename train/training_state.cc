// Trainer checkpoints for resuming: one safetensors file holding the parameters, running
// statistics, optimizer moments, the epoch count and the per-epoch history.
#include <map>

#include "train/state_tensors.h"
#include "train/trainer.h"

namespace taxel::train {
namespace {

constexpr int kHistoryColumns = 7;

}  // namespace

Status Trainer::SaveState(const std::string& path) const {
  std::map<std::string, FloatTensor> tensors;
  std::vector<Parameter*> parameters = network_->parameters();
  for (size_t k = 0; k < parameters.size(); ++k) {
    const std::string& name = parameters[k]->name;
    const Adam::Moments& moments = optimizer_->moments()[k];
    tensors["param/" + name] = VectorTensor(parameters[k]->value);
    tensors["adam.m/" + name] = VectorTensor(moments.m);
    tensors["adam.v/" + name] = VectorTensor(moments.v);
    tensors["adam.v_max/" + name] = VectorTensor(moments.v_max);
  }
  for (Parameter* buffer : network_->buffers()) tensors["buffer/" + buffer->name] = VectorTensor(buffer->value);
  // Counts stay below 2^24, so float holds them exactly.
  tensors["progress"] = FloatTensor{{2}, {static_cast<float>(epochs_done_), static_cast<float>(optimizer_->steps())}};
  FloatTensor history{{static_cast<int64_t>(history_.size()), kHistoryColumns}, {}};
  for (const EpochMetrics& m : history_) {
    for (double v : {static_cast<double>(m.epoch), m.learning_rate, m.train_loss, m.train_accuracy, m.test_loss,
                     m.test_accuracy, m.train_seconds}) {
      history.data.push_back(static_cast<float>(v));
    }
  }
  if (!history_.empty()) tensors["history"] = std::move(history);
  return WriteSafetensors(path, tensors);
}

Status Trainer::LoadState(const std::string& path) {
  auto file = SafetensorsFile::Open(path);
  if (!file.ok()) return file.status();
  std::vector<Parameter*> parameters = network_->parameters();
  for (size_t k = 0; k < parameters.size(); ++k) {
    const std::string& name = parameters[k]->name;
    Adam::Moments& moments = optimizer_->moments()[k];
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "param/" + name, parameters[k]->value));
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "adam.m/" + name, moments.m));
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "adam.v/" + name, moments.v));
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "adam.v_max/" + name, moments.v_max));
  }
  for (Parameter* buffer : network_->buffers()) {
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "buffer/" + buffer->name, buffer->value));
  }
  std::vector<float> progress(2);
  TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "progress", progress));
  auto epochs = CountFromFloat(*file, "the epoch count (progress[0])", progress[0], 1u << 24);
  if (!epochs.ok()) return epochs.status();
  auto steps = CountFromFloat(*file, "the optimizer step count (progress[1])", progress[1], 1u << 24);
  if (!steps.ok()) return steps.status();
  epochs_done_ = *epochs;
  optimizer_->set_steps(*steps);
  history_.clear();
  if (epochs_done_ > 0) {
    std::vector<float> rows(size_t{epochs_done_} * kHistoryColumns);
    TAXEL_RETURN_IF_ERROR(RestoreVector(*file, "history", rows));
    for (uint32_t e = 0; e < epochs_done_; ++e) {
      const float* r = rows.data() + size_t{e} * kHistoryColumns;
      history_.push_back(EpochMetrics{static_cast<uint32_t>(r[0]), r[1], r[2], r[3], r[4], r[5], r[6]});
    }
  }
  return Status::Ok();
}

}  // namespace taxel::train
