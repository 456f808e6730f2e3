// Helpers for the training tests: networks from IR models, losses, and gradients read back in
// the model's own tensor layout.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "tests/test_models.h"
#include "train/network.h"
#include "train/trainer.h"

namespace taxel::testing {

inline std::unique_ptr<train::Network> MustBuild(const ir::Model& model, const train::NetworkOptions& options = {}) {
  return Must(train::Network::Build(model, options), "build network");
}

// The loss of one training-mode forward over `batch` samples.
inline double TrainingLoss(train::Network& net, const std::vector<float>& samples, const std::vector<int32_t>& labels) {
  const auto batch = static_cast<uint32_t>(labels.size());
  const train::Activation& rates = net.Forward(samples.data(), batch, train::Mode::kTrain);
  return train::MseOneHotLoss(rates.values.data(), labels.data(), batch, net.outputs(), nullptr);
}

// Runs forward and backward and returns the loss; gradients are left in the parameters.
inline double LossAndGradients(train::Network& net, const std::vector<float>& samples,
                               const std::vector<int32_t>& labels) {
  const auto batch = static_cast<uint32_t>(labels.size());
  net.ZeroGrad();
  const train::Activation& rates = net.Forward(samples.data(), batch, train::Mode::kTrain);
  std::vector<float> grad(rates.values.size());
  const double loss = train::MseOneHotLoss(rates.values.data(), labels.data(), batch, net.outputs(), grad.data());
  net.Backward(grad.data());
  return loss;
}

// The gradients written into a copy of `model` in place of the values, so that they can be
// compared tensor by tensor in the model's [out, in] layout.
inline ir::Model GradientsAsModel(train::Network& net, const ir::Model& model) {
  ir::Model out = model;
  std::vector<train::Parameter*> params = net.parameters();
  for (train::Parameter* p : params) std::swap(p->value, p->grad);
  Status written = net.WriteBack(out);
  for (train::Parameter* p : params) std::swap(p->value, p->grad);
  EXPECT_TRUE(written.ok()) << written.message();
  return out;
}

// Compares every parameter's gradient (up to `per_tensor` entries, spread over it) with central
// differences of the training loss; returns how many entries it checked. The gradients must be
// in the parameters already (LossAndGradients).
inline size_t ExpectGradientsMatchCentralDifferences(train::Network& net, const std::vector<float>& samples,
                                                     const std::vector<int32_t>& labels, size_t per_tensor,
                                                     double step = 1e-2) {
  size_t checked = 0;
  for (train::Parameter* p : net.parameters()) {
    const std::vector<float> analytic = p->grad;
    double largest = 0;
    for (float g : analytic) largest = std::max(largest, double{std::fabs(g)});
    EXPECT_GT(largest, 0.0) << p->name << " has no gradient at all";
    const size_t stride = std::max<size_t>(1, p->value.size() / per_tensor);
    for (size_t i = 0; i < p->value.size(); i += stride) {
      const float saved = p->value[i];
      p->value[i] = static_cast<float>(saved + step);
      const double up = TrainingLoss(net, samples, labels);
      p->value[i] = static_cast<float>(saved - step);
      const double down = TrainingLoss(net, samples, labels);
      p->value[i] = saved;
      EXPECT_NEAR(analytic[i], (up - down) / (2 * step), 2e-3 * largest + 2e-5) << p->name << "[" << i << "]";
      ++checked;
    }
  }
  return checked;
}

inline size_t SampleSize(const ir::Model& model) {
  return size_t{model.inputs[0].taxels} * model.inputs[0].channels * model.inputs[0].time_bins;
}

// A random batch for `model`: binary spikes (30%) or uniform values, labels cycling over the
// classes.
struct RandomBatch {
  std::vector<float> samples;
  std::vector<int32_t> labels;
};
inline RandomBatch MakeRandomBatch(const ir::Model& model, bool binary, uint32_t batch, uint32_t classes,
                                   uint32_t seed) {
  std::mt19937 rng(seed);
  const size_t n = SampleSize(model) * batch;
  RandomBatch out;
  out.samples = binary ? RandomBinary(n, rng, 0.3) : RandomValues(n, rng, 0.f, 1.f);
  for (uint32_t b = 0; b < batch; ++b) out.labels.push_back(static_cast<int32_t>(b % classes));
  return out;
}

}  // namespace taxel::testing
