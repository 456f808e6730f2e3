// Supervised multi-label training of static models (HGCN, GCN, FNN): binary cross-entropy on
// the sigmoid outputs (or MSE), Adam, mini-batches in a seeded order, the learning rate scaled by
// a factor every few epochs. Each epoch trains over the training frames and then evaluates on
// the test frames. Deterministic for a given model, options and data, for any thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ir/model.h"
#include "support/status.h"
#include "support/tensor_io.h"
#include "train/trainer.h"

namespace taxel::train {

class StaticNetwork;
struct Activation;

// Frames and their 0/1 targets, which the caller owns.
struct LabeledFrames {
  std::vector<const float*> inputs;  // per model input: [count][that input's width]
  const float* targets = nullptr;    // [count][outputs], each 0 or 1
  size_t count = 0;
};

enum class StaticLoss { kBinaryCrossEntropy, kMeanSquaredError };
const char* StaticLossName(StaticLoss loss);

struct StaticTrainOptions {
  uint32_t epochs = 30;
  uint32_t batch_size = 32;
  double learning_rate = 1e-3;
  uint32_t lr_step_epochs = 0;  // 0: a constant rate
  double lr_step_factor = 0.1;
  uint64_t seed = 0;
  bool shuffle = true;
  StaticLoss loss = StaticLoss::kBinaryCrossEntropy;
  bool amsgrad = false;  // plain Adam, as torch.optim.Adam's default
  unsigned threads = 1;
};

// Multi-label scores: a property is predicted present where its probability is above 0.5.
struct MultiLabelMetrics {
  double loss = 0;
  double exact_match = 0;     // frames with every property right
  double detection_rate = 0;  // present properties predicted present: TP / (TP + FN), over all frames
  double mean_accuracy = 0;   // per-property accuracy, averaged over the properties
  std::vector<double> property_accuracy;
};

struct StaticEpochMetrics {
  uint32_t epoch = 0;  // 1-based
  double learning_rate = 0;
  MultiLabelMetrics train;  // over the epoch's training steps (train-mode outputs as they were)
  MultiLabelMetrics test;   // after the epoch
  double train_seconds = 0;
  bool has_validation = false;
  MultiLabelMetrics validation;  // frames held out of the training split, after the epoch
};

// Counts predictions against targets, batch by batch.
class MultiLabelTally {
 public:
  explicit MultiLabelTally(uint32_t properties) : correct_(properties, 0) {}
  void Add(const float* probabilities, const float* targets, uint32_t batch, double summed_loss);
  MultiLabelMetrics Result() const;

 private:
  std::vector<uint64_t> correct_;
  uint64_t frames_ = 0, exact_ = 0, true_positive_ = 0, present_ = 0;
  double loss_sum_ = 0;
};

// The loss summed over the batch (mean over outputs per frame), and dL/d(logits) or
// dL/d(probabilities) for the mean over batch x outputs, as torch's reductions give.
// BCE takes logits z (sigmoid(z) = p) so that it is exact where p rounds to 0 or 1.
double BinaryCrossEntropyWithLogits(const float* logits, const float* targets, size_t count, uint32_t outputs,
                                    float* grad_logits);
double MeanSquaredError(const float* outputs_, const float* targets, size_t count, uint32_t outputs, float* grad);

// Targets against the network: non-empty, one input array per model input, every target 0 or 1.
// `what` names the set in the message.
Status CheckLabeledFrames(const LabeledFrames& frames, const StaticNetwork& network, const std::string& what);

class StaticTrainer {
 public:
  // Takes the model (move a large one in): the trainer keeps its architecture and the network
  // the weights, not both.
  static Expected<std::unique_ptr<StaticTrainer>> Create(ir::Model model, const StaticTrainOptions& options);
  ~StaticTrainer();

  // With `validation`, the held-out frames are scored after the epoch too.
  StaticEpochMetrics RunEpoch(const LabeledFrames& train, const LabeledFrames& test,
                              const ProgressCallback& progress = nullptr, const LabeledFrames* validation = nullptr);
  // Probabilities [count][outputs] into `probabilities` when it is not null.
  MultiLabelMetrics Evaluate(const LabeledFrames& frames, std::vector<float>* probabilities = nullptr);
  // One optimizer step on frames order[first, first + count); adds to `tally`.
  void TrainStep(const LabeledFrames& frames, const std::vector<uint32_t>& order, size_t first, size_t count,
                 MultiLabelTally& tally);

  double LearningRate(uint32_t epoch) const;  // for 1-based epoch
  uint32_t epochs_done() const { return epochs_done_; }
  const std::vector<StaticEpochMetrics>& history() const { return history_; }
  const StaticTrainOptions& options() const { return options_; }
  StaticNetwork& network();

  Expected<ir::Model> TrainedModel() const;
  // Parameters, optimizer moments and history in one safetensors file, written atomically.
  Status SaveState(const std::string& path) const;
  Status LoadState(const std::string& path);
  Status LoadState(const SafetensorsFile& file);  // an opened state file (what LoadState(path) reads)

 private:
  StaticTrainer() = default;
  // The loss of a forward's output, and its gradient for Backward when grad is not null.
  double Loss(const Activation& output, const float* targets, size_t count, float* grad);
  void Gather(const LabeledFrames& frames, const std::vector<uint32_t>& order, size_t first, size_t count);

  ir::Model model_;
  StaticTrainOptions options_;
  std::unique_ptr<StaticNetwork> network_;
  std::unique_ptr<Adam> optimizer_;
  uint32_t epochs_done_ = 0;
  std::vector<StaticEpochMetrics> history_;
  std::vector<std::vector<float>> batch_inputs_;
  std::vector<float> batch_targets_, grad_;
};

}  // namespace taxel::train
