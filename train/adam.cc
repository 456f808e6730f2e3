#include "train/adam.h"

#include <cmath>

namespace taxel::train {

Adam::Adam(std::vector<Parameter*> parameters, const AdamOptions& options, WorkerPool* pool)
    : parameters_(std::move(parameters)), options_(options), pool_(pool) {
  for (Parameter* p : parameters_) {
    const size_t n = p->value.size();
    moments_.push_back(Moments{std::vector<float>(n, 0.f), std::vector<float>(n, 0.f),
                               std::vector<float>(options_.amsgrad ? n : 0, 0.f)});
  }
}

void Adam::Step(double learning_rate) {
  ++steps_;
  const float b1 = static_cast<float>(options_.beta1), b2 = static_cast<float>(options_.beta2);
  const double correction1 = 1.0 - std::pow(options_.beta1, static_cast<double>(steps_));
  const double correction2 = 1.0 - std::pow(options_.beta2, static_cast<double>(steps_));
  const float step_size = static_cast<float>(learning_rate / correction1);
  const float inv_sqrt_correction2 = static_cast<float>(1.0 / std::sqrt(correction2));
  const float eps = static_cast<float>(options_.eps);
  for (size_t k = 0; k < parameters_.size(); ++k) {
    Parameter& p = *parameters_[k];
    Moments& s = moments_[k];
    float* value = p.value.data();
    float* grad = p.grad.data();
    float* m = s.m.data();
    float* v = s.v.data();
    float* v_max = options_.amsgrad ? s.v_max.data() : s.v.data();
    ParallelFor(pool_, p.value.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i) {
        const float g = grad[i];
        m[i] = b1 * m[i] + (1.f - b1) * g;
        v[i] = b2 * v[i] + (1.f - b2) * (g * g);
        v_max[i] = v[i] > v_max[i] ? v[i] : v_max[i];
        const float denom = std::sqrt(v_max[i]) * inv_sqrt_correction2 + eps;
        value[i] -= step_size * (m[i] / denom);
        grad[i] = 0.f;  // ready for the next step's accumulation
      }
    }, 4096);
  }
}

}  // namespace taxel::train
