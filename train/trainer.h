// Supervised training as the TactileSGNet reference does it: MSE between output rates and
// one-hot labels, Adam (AMSGrad), the learning rate scaled by a factor every few epochs. Each
// epoch trains over the training samples (in file order, or shuffled from the seed) and then
// evaluates on the test samples. Deterministic for a given model, options and data.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"
#include "support/tensor_io.h"
#include "train/train_options.h"

namespace taxel::train {

class Adam;
class Network;

// Samples and labels the caller owns.
struct LabeledSamples {
  const float* data = nullptr;  // [count][taxels][channels][T]
  const int32_t* labels = nullptr;
  size_t count = 0;
  std::vector<int64_t> sample_shape;
};

enum class LearningRateSchedule {
  kStep,    // multiplied by lr_step_factor every lr_step_epochs epochs (the reference)
  kCosine,  // lr * (1 + cos(pi * (epoch - 1) / epochs)) / 2: from lr down to near 0 at the last epoch
};

struct TrainOptions {
  uint32_t epochs = 100;
  uint32_t batch_size = 1;
  double learning_rate = 1e-3;
  LearningRateSchedule schedule = LearningRateSchedule::kStep;
  uint32_t lr_step_epochs = 40;  // multiply the rate by lr_step_factor every this many epochs
  double lr_step_factor = 0.1;
  // Decoupled weight decay (as AdamW): every step, weights shrink by learning rate x this before
  // the Adam update. Only the weights of graph convolutions and linear layers; not biases or tdBN.
  double weight_decay = 0.0;
  Augmentation augmentation;  // of training samples only
  uint64_t seed = 0;
  bool shuffle = false;  // the reference keeps the file order every epoch
  NetworkOptions network;
};

struct EpochMetrics {
  uint32_t epoch = 0;  // 1-based
  double learning_rate = 0;
  double train_loss = 0, train_accuracy = 0;  // over the epoch's training steps
  double test_loss = 0, test_accuracy = 0;    // after the epoch, running statistics
  double train_seconds = 0;
  // On the held-out part of the training split, when the run has one (as test, after the epoch).
  bool has_validation = false;
  double validation_loss = 0, validation_accuracy = 0;
};

struct Evaluation {
  double loss = 0, accuracy = 0;
  std::vector<int32_t> predictions;
};

// Mean squared error between rates [batch][classes] and one-hot labels, as nn.MSELoss (mean over
// every element); writes dL/d(rates) into grad when it is not null.
double MseOneHotLoss(const float* rates, const int32_t* labels, uint32_t batch, uint32_t classes, float* grad);

// The data against the network: non-empty, every sample of the model's input shape, every label
// in [0, classes). `what` names the set in the message ("training data 'dir'").
Status CheckLabeledSamples(const LabeledSamples& samples, const Network& network, const std::string& what);

using ProgressCallback = std::function<void(size_t done, size_t total)>;

class Trainer {
 public:
  // `model` must have every tensor present (see InitializeParameters).
  static Expected<std::unique_ptr<Trainer>> Create(const ir::Model& model, const TrainOptions& options);
  ~Trainer();

  // Trains epoch epochs_done() + 1 and evaluates on `test`, and on `validation` when given.
  EpochMetrics RunEpoch(const LabeledSamples& train, const LabeledSamples& test,
                        const ProgressCallback& progress = nullptr, const LabeledSamples* validation = nullptr);
  Evaluation Evaluate(const LabeledSamples& samples);

  // One optimizer step on samples [first, first + count) of `samples` in the given order; returns
  // the summed loss and adds the correct predictions to `correct`.
  double TrainStep(const LabeledSamples& samples, const std::vector<uint32_t>& order, size_t first,
                   size_t count, size_t& correct);

  double LearningRate(uint32_t epoch) const;  // for 1-based epoch
  uint32_t epochs_done() const { return epochs_done_; }
  const std::vector<EpochMetrics>& history() const { return history_; }
  const TrainOptions& options() const { return options_; }
  Network& network();

  // The model with the trained values, ready for ir::ExportModel.
  Expected<ir::Model> TrainedModel() const;

  // Everything needed to continue bit-identically (parameters, running statistics, optimizer
  // moments, history) in one safetensors file, written atomically.
  Status SaveState(const std::string& path) const;
  Status LoadState(const std::string& path);
  Status LoadState(const SafetensorsFile& file);  // an opened state file (what LoadState(path) reads)

 private:
  Trainer() = default;
  ir::Model model_;
  TrainOptions options_;
  std::unique_ptr<Network> network_;
  std::unique_ptr<Adam> optimizer_;
  uint32_t epochs_done_ = 0;
  std::vector<EpochMetrics> history_;
  std::vector<float> grad_scratch_;
  std::vector<float> batch_scratch_;
};

// The training order of an epoch: file order, or a seeded shuffle that depends only on (seed,
// epoch) so that a resumed run sees the same order.
std::vector<uint32_t> EpochOrder(size_t count, uint64_t seed, uint32_t epoch, bool shuffle);

}  // namespace taxel::train
