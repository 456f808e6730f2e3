#include "train/static_trainer.h"
#include "train/adam.h"
#include "train/static_network.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace taxel::train {

const char* StaticLossName(StaticLoss loss) {
  return loss == StaticLoss::kBinaryCrossEntropy ? "bce" : "mse";
}

void MultiLabelTally::Add(const float* probabilities, const float* targets, uint32_t batch, double summed_loss) {
  const size_t properties = correct_.size();
  for (uint32_t b = 0; b < batch; ++b) {
    bool all = true;
    for (size_t j = 0; j < properties; ++j) {
      const bool predicted = probabilities[b * properties + j] > 0.5f;  // as the executor's labels
      const bool present = targets[b * properties + j] != 0.f;
      if (predicted == present) {
        ++correct_[j];
      } else {
        all = false;
      }
      if (present) {
        ++present_;
        if (predicted) ++true_positive_;
      }
    }
    if (all) ++exact_;
  }
  frames_ += batch;
  loss_sum_ += summed_loss;
}

MultiLabelMetrics MultiLabelTally::Result() const {
  MultiLabelMetrics m;
  if (frames_ == 0) return m;
  const double frames = static_cast<double>(frames_);
  m.loss = loss_sum_ / frames;
  m.exact_match = static_cast<double>(exact_) / frames;
  m.detection_rate = present_ == 0 ? 0.0 : static_cast<double>(true_positive_) / static_cast<double>(present_);
  double sum = 0;
  for (uint64_t c : correct_) {
    m.property_accuracy.push_back(static_cast<double>(c) / frames);
    sum += m.property_accuracy.back();
  }
  m.mean_accuracy = correct_.empty() ? 0.0 : sum / static_cast<double>(correct_.size());
  return m;
}

double BinaryCrossEntropyWithLogits(const float* logits, const float* targets, size_t count, uint32_t outputs,
                                    float* grad_logits) {
  const double elements = static_cast<double>(count) * outputs;
  double sum = 0;
  for (size_t i = 0; i < count * outputs; ++i) {
    const double z = logits[i], t = targets[i];
    // log(1 + e^z) - t z, written so that neither term overflows.
    sum += std::max(z, 0.0) - z * t + std::log1p(std::exp(-std::fabs(z)));
    if (grad_logits) grad_logits[i] = static_cast<float>((1.0 / (1.0 + std::exp(-z)) - t) / elements);
  }
  return sum / outputs;
}

double MeanSquaredError(const float* values, const float* targets, size_t count, uint32_t outputs, float* grad) {
  const double elements = static_cast<double>(count) * outputs;
  double sum = 0;
  for (size_t i = 0; i < count * outputs; ++i) {
    const double d = double{values[i]} - targets[i];
    sum += d * d;
    if (grad) grad[i] = static_cast<float>(2.0 * d / elements);
  }
  return sum / outputs;
}

Status CheckLabeledFrames(const LabeledFrames& frames, const StaticNetwork& network, const std::string& what) {
  if (frames.count == 0) return Status::Error(what + ": no frames");
  if (frames.inputs.size() != network.input_count()) {
    return Status::Error(what + ": " + std::to_string(frames.inputs.size()) + " input arrays, the model has " +
                         std::to_string(network.input_count()) + " inputs");
  }
  const uint32_t outputs = network.outputs();
  for (size_t i = 0; i < frames.count * outputs; ++i) {
    const float t = frames.targets[i];
    if (t != 0.f && t != 1.f) {
      return Status::Error(what + ": frame " + std::to_string(i / outputs) + " has target " + std::to_string(t) +
                           " for output " + std::to_string(i % outputs) + ", expected 0 or 1");
    }
  }
  for (size_t k = 0; k < frames.inputs.size(); ++k) {
    const size_t values = frames.count * network.input_width(k);
    for (size_t i = 0; i < values; ++i) {
      if (!std::isfinite(frames.inputs[k][i])) {
        return Status::Error(what + ": input " + std::to_string(k) + " of frame " +
                             std::to_string(i / network.input_width(k)) + " has the value " +
                             std::to_string(frames.inputs[k][i]) + ", expected a finite number");
      }
    }
  }
  return Status::Ok();
}

StaticTrainer::~StaticTrainer() = default;

StaticNetwork& StaticTrainer::network() { return *network_; }

Expected<std::unique_ptr<StaticTrainer>> StaticTrainer::Create(ir::Model model,
                                                               const StaticTrainOptions& options) {
  if (options.batch_size == 0) return Status::Error("batch size must be at least 1, found 0");
  if (!(options.learning_rate > 0) || !std::isfinite(options.learning_rate)) {
    return Status::Error("learning rate must be a positive number, found " + std::to_string(options.learning_rate));
  }
  if (!(options.lr_step_factor >= 0 && options.lr_step_factor <= 1)) {
    return Status::Error("learning-rate factor must be in [0, 1], found " + std::to_string(options.lr_step_factor));
  }
  StaticNetworkOptions network_options;
  network_options.threads = options.threads;
  auto network = StaticNetwork::Build(model, network_options);
  if (!network.ok()) return network.status();
  if (options.loss == StaticLoss::kBinaryCrossEntropy && !(*network)->output_is_sigmoid()) {
    return Status::Error((model.source_path.empty() ? "model" : model.source_path) +
                         ": binary cross-entropy needs a sigmoid output layer; end the model with sigmoid or "
                         "train with --loss mse");
  }
  std::unique_ptr<StaticTrainer> trainer(new StaticTrainer());
  // The network holds the weights now; TrainedModel writes them back into the architecture, so
  // the weight matrices (all but a few KiB of a large model) are not kept twice.
  for (ir::Layer& layer : model.layers) {
    ir::Tensor* weight = nullptr;
    if (auto* linear = std::get_if<ir::Linear>(&layer.kind)) weight = &linear->weight;
    if (auto* hypergraph = std::get_if<ir::HypergraphConv>(&layer.kind)) weight = &hypergraph->weight;
    if (auto* gcn = std::get_if<ir::GcnConv>(&layer.kind)) weight = &gcn->weight;
    if (weight != nullptr) std::vector<float>().swap(weight->values);
  }
  trainer->model_ = std::move(model);
  trainer->options_ = options;
  trainer->network_ = std::move(network).value();
  AdamOptions adam;
  adam.amsgrad = options.amsgrad;
  trainer->optimizer_ = std::make_unique<Adam>(trainer->network_->parameters(), adam, trainer->network_->pool());
  return trainer;
}

double StaticTrainer::LearningRate(uint32_t epoch) const {
  const uint32_t steps = options_.lr_step_epochs == 0 ? 0 : (epoch - 1) / options_.lr_step_epochs;
  return options_.learning_rate * std::pow(options_.lr_step_factor, steps);
}

void StaticTrainer::Gather(const LabeledFrames& frames, const std::vector<uint32_t>& order, size_t first,
                           size_t count) {
  const uint32_t outputs = network_->outputs();
  batch_inputs_.resize(frames.inputs.size());
  for (size_t i = 0; i < frames.inputs.size(); ++i) {
    const size_t width = network_->input_width(i);
    batch_inputs_[i].resize(count * width);
    for (size_t b = 0; b < count; ++b) {
      const float* from = frames.inputs[i] + size_t{order[first + b]} * width;
      std::copy_n(from, width, batch_inputs_[i].begin() + b * width);
    }
  }
  batch_targets_.resize(count * outputs);
  for (size_t b = 0; b < count; ++b) {
    std::copy_n(frames.targets + size_t{order[first + b]} * outputs, outputs, batch_targets_.begin() + b * outputs);
  }
}

double StaticTrainer::Loss(const Activation& output, const float* targets, size_t count, float* grad) {
  const uint32_t outputs = network_->outputs();
  if (options_.loss == StaticLoss::kBinaryCrossEntropy) {
    return BinaryCrossEntropyWithLogits(network_->logits()->values.data(), targets, count, outputs, grad);
  }
  return MeanSquaredError(output.values.data(), targets, count, outputs, grad);
}

void StaticTrainer::TrainStep(const LabeledFrames& frames, const std::vector<uint32_t>& order, size_t first,
                              size_t count, MultiLabelTally& tally) {
  Gather(frames, order, first, count);
  std::vector<const float*> inputs;
  for (const auto& input : batch_inputs_) inputs.push_back(input.data());
  // Gradients are zero here: Adam::Step clears them after using them (and Create starts at 0).
  const Activation& output = network_->Forward(inputs, static_cast<uint32_t>(count), Mode::kTrain);
  grad_.resize(output.values.size());
  const double loss = Loss(output, batch_targets_.data(), count, grad_.data());
  tally.Add(output.values.data(), batch_targets_.data(), static_cast<uint32_t>(count), loss);
  network_->Backward(grad_.data(), options_.loss == StaticLoss::kBinaryCrossEntropy);
  optimizer_->Step(LearningRate(epochs_done_ + 1));
}

StaticEpochMetrics StaticTrainer::RunEpoch(const LabeledFrames& train, const LabeledFrames& test,
                                           const ProgressCallback& progress, const LabeledFrames* validation) {
  const uint32_t epoch = epochs_done_ + 1;
  const auto start = std::chrono::steady_clock::now();
  const std::vector<uint32_t> order = EpochOrder(train.count, options_.seed, epoch, options_.shuffle);
  MultiLabelTally tally(network_->outputs());
  for (size_t first = 0; first < train.count; first += options_.batch_size) {
    const size_t count = std::min<size_t>(options_.batch_size, train.count - first);
    TrainStep(train, order, first, count, tally);
    if (progress) progress(first + count, train.count);
  }
  StaticEpochMetrics metrics;
  metrics.epoch = epoch;
  metrics.learning_rate = LearningRate(epoch);
  metrics.train = tally.Result();
  metrics.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  metrics.test = Evaluate(test);
  if (validation != nullptr) {
    metrics.has_validation = true;
    metrics.validation = Evaluate(*validation);
  }
  epochs_done_ = epoch;
  // Kept as the state file stores them (float), so that the epochs a resumed run read back and
  // the ones it trains compare as an uninterrupted run's do (the best and chosen epochs).
  const auto stored = [](MultiLabelMetrics& m) {
    for (double* v : {&m.loss, &m.exact_match, &m.detection_rate, &m.mean_accuracy}) *v = static_cast<float>(*v);
    for (double& v : m.property_accuracy) v = static_cast<float>(v);
  };
  stored(metrics.train), stored(metrics.test), stored(metrics.validation);
  metrics.learning_rate = static_cast<float>(metrics.learning_rate);
  metrics.train_seconds = static_cast<float>(metrics.train_seconds);
  history_.push_back(metrics);
  return metrics;
}

MultiLabelMetrics StaticTrainer::Evaluate(const LabeledFrames& frames, std::vector<float>* probabilities) {
  // The training batch: evaluation keeps no more activations than a training step.
  const size_t evaluation_batch = options_.batch_size;
  const uint32_t outputs = network_->outputs();
  MultiLabelTally tally(outputs);
  std::vector<uint32_t> order(frames.count);
  for (size_t i = 0; i < frames.count; ++i) order[i] = static_cast<uint32_t>(i);
  if (probabilities) probabilities->resize(frames.count * outputs);
  for (size_t first = 0; first < frames.count; first += evaluation_batch) {
    const size_t count = std::min(evaluation_batch, frames.count - first);
    Gather(frames, order, first, count);
    std::vector<const float*> inputs;
    for (const auto& input : batch_inputs_) inputs.push_back(input.data());
    const Activation& output = network_->Forward(inputs, static_cast<uint32_t>(count), Mode::kEval);
    const double loss = Loss(output, batch_targets_.data(), count, nullptr);
    tally.Add(output.values.data(), batch_targets_.data(), static_cast<uint32_t>(count), loss);
    if (probabilities) std::copy(output.values.begin(), output.values.end(), probabilities->begin() + first * outputs);
  }
  return tally.Result();
}

Expected<ir::Model> StaticTrainer::TrainedModel() const {
  ir::Model model = model_;
  TAXEL_RETURN_IF_ERROR(network_->WriteBack(model));
  return model;
}

}  // namespace taxel::train
