#include "train/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "compiler/passes.h"
#include "train/adam.h"
#include "train/augment.h"
#include "train/network.h"

namespace taxel::train {
namespace {

uint32_t FirstMax(const float* values, uint32_t n) {
  return static_cast<uint32_t>(std::max_element(values, values + n) - values);
}

const float* SampleAt(const LabeledSamples& samples, size_t index) {
  size_t per_sample = 1;
  for (int64_t d : samples.sample_shape) per_sample *= static_cast<size_t>(d);
  return samples.data + index * per_sample;
}

// The layout's mirror permutation, checked against the graph the model's convolutions use.
Expected<std::vector<uint32_t>> MirrorOf(const ir::Model& model, char axis) {
  ir::Model graph = model;
  compiler::PassLog log;
  TAXEL_RETURN_IF_ERROR(compiler::MaterializeGraph(graph, log));
  const ir::Sensor& sensor = graph.sensor;
  if (sensor.position_dims == 0 || sensor.positions.size() != sensor.num_taxels) {
    return Status::Error("mirror: the model's sensor has no taxel positions");
  }
  std::vector<float> x, y;
  for (const auto& p : sensor.positions) x.push_back(static_cast<float>(p[0])), y.push_back(static_cast<float>(p[1]));
  const auto edges_of = [](const ir::GraphSpec& graph) {
    std::vector<LayoutEdge> edges;
    if (const auto* list = std::get_if<ir::EdgeList>(&graph)) {
      for (size_t e = 0; e < list->source.size(); ++e) edges.push_back({list->source[e], list->target[e]});
    }
    return edges;
  };
  // Layout coordinates are given to 0.01 mm or so; a mirror partner within 0.05 is the same spot.
  // The permutation comes from the positions alone; every graph must map onto itself under it.
  for (const ir::NamedGraph& named : sensor.graphs) {
    auto checked = MirrorPermutation(x, y, edges_of(named.graph), axis, 0.05f);
    if (!checked.ok()) return checked.status().WithContext("graph '" + named.name + "'");
  }
  return MirrorPermutation(x, y, edges_of(sensor.graph), axis, 0.05f);
}

}  // namespace

double MseOneHotLoss(const float* rates, const int32_t* labels, uint32_t batch, uint32_t classes, float* grad) {
  const double count = static_cast<double>(batch) * classes;
  double sum = 0.0;
  for (uint32_t b = 0; b < batch; ++b) {
    for (uint32_t c = 0; c < classes; ++c) {
      const size_t i = size_t{b} * classes + c;
      const double diff = double{rates[i]} - (static_cast<int32_t>(c) == labels[b] ? 1.0 : 0.0);
      sum += diff * diff;
      if (grad) grad[i] = static_cast<float>(2.0 * diff / count);
    }
  }
  return sum / count;
}

Status CheckLabeledSamples(const LabeledSamples& samples, const Network& network, const std::string& what) {
  if (samples.count == 0) return Status::Error(what + ": no samples");
  if (samples.sample_shape != network.sample_shape()) {
    return Status::Error(what + ": samples of shape " + ShapeToString(samples.sample_shape) +
                         ", the model's input is " + ShapeToString(network.sample_shape()));
  }
  for (size_t i = 0; i < samples.count; ++i) {
    const int32_t label = samples.labels[i];
    if (label < 0 || static_cast<uint32_t>(label) >= network.outputs()) {
      return Status::Error(what + ": sample " + std::to_string(i) + " has label " + std::to_string(label) +
                           ", expected 0.." + std::to_string(network.outputs() - 1) + " (the model has " +
                           std::to_string(network.outputs()) + " outputs)");
    }
  }
  // What `taxel run` refuses must not train either: one NaN turns every weight into NaN.
  size_t per_sample = 1;
  for (int64_t d : samples.sample_shape) per_sample *= static_cast<size_t>(d);
  for (size_t i = 0; i < samples.count * per_sample; ++i) {
    const float x = samples.data[i];
    if (network.binary_input() ? (x != 0.f && x != 1.f) : !std::isfinite(x)) {
      return Status::Error(what + ": sample " + std::to_string(i / per_sample) + " has the value " + std::to_string(x) +
                           " at element " + std::to_string(i % per_sample) + ", expected " +
                           (network.binary_input() ? "0 or 1 (the model takes binary spikes)" : "a finite number"));
    }
  }
  return Status::Ok();
}

std::vector<uint32_t> EpochOrder(size_t count, uint64_t seed, uint32_t epoch, bool shuffle) {
  std::vector<uint32_t> order(count);
  for (size_t i = 0; i < count; ++i) order[i] = static_cast<uint32_t>(i);
  if (!shuffle) return order;
  std::mt19937_64 engine(seed * 0x9E3779B97F4A7C15ull + epoch);
  // Fisher-Yates with the engine's raw output: the same order on every standard library.
  for (size_t i = count; i > 1; --i) std::swap(order[i - 1], order[engine() % i]);
  return order;
}

Trainer::~Trainer() = default;

Network& Trainer::network() { return *network_; }

Expected<std::unique_ptr<Trainer>> Trainer::Create(const ir::Model& model, const TrainOptions& options) {
  if (options.batch_size == 0) return Status::Error("batch size must be at least 1, found 0");
  if (!(options.learning_rate > 0) || !std::isfinite(options.learning_rate)) {
    return Status::Error("learning rate must be a positive number, found " + std::to_string(options.learning_rate));
  }
  if (!(options.lr_step_factor >= 0 && options.lr_step_factor <= 1)) {
    return Status::Error("learning-rate factor must be in [0, 1], found " + std::to_string(options.lr_step_factor));
  }
  if (!(options.weight_decay >= 0 && options.weight_decay < 1)) {
    return Status::Error("weight decay must be in [0, 1), found " + std::to_string(options.weight_decay));
  }
  auto network = Network::Build(model, options.network);
  if (!network.ok()) return network.status();
  const std::vector<int64_t>& shape = (*network)->sample_shape();
  TrainOptions resolved = options;
  if (options.augmentation.enabled()) {
    if (!(*network)->binary_input()) {
      return Status::Error("augmentation: the model's input is not binary spikes; the transforms move events");
    }
    if (options.augmentation.mirror_axis != 0) {
      auto mirror = MirrorOf(model, options.augmentation.mirror_axis);
      if (!mirror.ok()) return mirror.status().WithContext("augmentation");
      resolved.augmentation.mirror = std::move(mirror).value();
    }
    TAXEL_RETURN_IF_ERROR(CheckAugmentation(resolved.augmentation, static_cast<uint32_t>(shape[0]),
                                            static_cast<uint32_t>(shape[1]), static_cast<uint32_t>(shape[2]))
                              .WithContext("augmentation"));
  }
  std::unique_ptr<Trainer> trainer(new Trainer());
  trainer->model_ = model;
  trainer->options_ = std::move(resolved);
  trainer->network_ = std::move(network).value();
  trainer->optimizer_ = std::make_unique<Adam>(trainer->network_->parameters(), AdamOptions{},
                                               trainer->network_->pool());
  return trainer;
}

double Trainer::LearningRate(uint32_t epoch) const {
  if (options_.schedule == LearningRateSchedule::kCosine) {
    const double progress = static_cast<double>(epoch - 1) / static_cast<double>(std::max(1u, options_.epochs));
    return options_.learning_rate * 0.5 * (1.0 + std::cos(3.14159265358979323846 * std::min(1.0, progress)));
  }
  const uint32_t steps = options_.lr_step_epochs == 0 ? 0 : (epoch - 1) / options_.lr_step_epochs;
  return options_.learning_rate * std::pow(options_.lr_step_factor, steps);
}

double Trainer::TrainStep(const LabeledSamples& samples, const std::vector<uint32_t>& order, size_t first,
                          size_t count, size_t& correct) {
  const std::vector<int64_t>& shape = samples.sample_shape;
  const size_t per_sample = static_cast<size_t>(shape[0] * shape[1] * shape[2]);
  std::vector<float>& batch = batch_scratch_;
  batch.resize(count * per_sample);
  std::vector<int32_t> labels(count);
  const Augmentation& augmentation = options_.augmentation;
  for (size_t b = 0; b < count; ++b) {
    const float* sample = SampleAt(samples, order[first + b]);
    if (augmentation.enabled()) {
      AugmentSample(augmentation, sample, batch.data() + b * per_sample, static_cast<uint32_t>(shape[0]),
                    static_cast<uint32_t>(shape[1]), static_cast<uint32_t>(shape[2]), options_.seed,
                    epochs_done_ + 1, first + b);
    } else {
      std::copy(sample, sample + per_sample, batch.begin() + b * per_sample);
    }
    labels[b] = samples.labels[order[first + b]];
  }
  // Gradients are zero here: Adam::Step clears them after using them (and Create starts at 0).
  const Activation& rates = network_->Forward(batch.data(), static_cast<uint32_t>(count), Mode::kTrain);
  const uint32_t classes = network_->outputs();
  grad_scratch_.resize(rates.values.size());
  const double loss = MseOneHotLoss(rates.values.data(), labels.data(), static_cast<uint32_t>(count), classes,
                                    grad_scratch_.data());
  for (size_t b = 0; b < count; ++b) {
    if (static_cast<int32_t>(FirstMax(rates.row(b), classes)) == labels[b]) ++correct;
  }
  network_->Backward(grad_scratch_.data());
  optimizer_->Step(LearningRate(epochs_done_ + 1), options_.weight_decay);
  return loss * static_cast<double>(count);
}

EpochMetrics Trainer::RunEpoch(const LabeledSamples& train, const LabeledSamples& test,
                               const ProgressCallback& progress, const LabeledSamples* validation) {
  const uint32_t epoch = epochs_done_ + 1;
  const auto start = std::chrono::steady_clock::now();
  const std::vector<uint32_t> order = EpochOrder(train.count, options_.seed, epoch, options_.shuffle);
  double loss_sum = 0.0;
  size_t correct = 0;
  for (size_t first = 0; first < train.count; first += options_.batch_size) {
    const size_t count = std::min<size_t>(options_.batch_size, train.count - first);
    loss_sum += TrainStep(train, order, first, count, correct);
    if (progress) progress(first + count, train.count);
  }
  EpochMetrics metrics;
  metrics.epoch = epoch;
  metrics.learning_rate = LearningRate(epoch);
  metrics.train_loss = loss_sum / static_cast<double>(train.count);
  metrics.train_accuracy = static_cast<double>(correct) / static_cast<double>(train.count);
  metrics.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const Evaluation evaluation = Evaluate(test);
  metrics.test_loss = evaluation.loss;
  metrics.test_accuracy = evaluation.accuracy;
  if (validation != nullptr) {
    const Evaluation held_out = Evaluate(*validation);
    metrics.has_validation = true;
    metrics.validation_loss = held_out.loss;
    metrics.validation_accuracy = held_out.accuracy;
  }
  epochs_done_ = epoch;
  history_.push_back(metrics);
  return metrics;
}

Evaluation Trainer::Evaluate(const LabeledSamples& samples) {
  Evaluation result;
  const uint32_t classes = network_->outputs();
  size_t correct = 0;
  double loss_sum = 0.0;
  for (size_t i = 0; i < samples.count; ++i) {
    const Activation& rates = network_->Forward(SampleAt(samples, i), 1, Mode::kEval);
    loss_sum += MseOneHotLoss(rates.values.data(), &samples.labels[i], 1, classes, nullptr);
    const int32_t predicted = static_cast<int32_t>(FirstMax(rates.values.data(), classes));
    result.predictions.push_back(predicted);
    if (predicted == samples.labels[i]) ++correct;
  }
  if (samples.count > 0) {
    result.loss = loss_sum / static_cast<double>(samples.count);
    result.accuracy = static_cast<double>(correct) / static_cast<double>(samples.count);
  }
  return result;
}

Expected<ir::Model> Trainer::TrainedModel() const {
  ir::Model model = model_;
  TAXEL_RETURN_IF_ERROR(network_->WriteBack(model));
  return model;
}

}  // namespace taxel::train
