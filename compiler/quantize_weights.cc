// GCC 12's own AVX-512 intrinsic headers (`__m512 __Y = __Y;`), inlined from Eigen's kernels or
// ours, read as uninitialized registers to -Wmaybe-uninitialized: off for this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Stores linear and fully connected weights in bf16 or int8, on the lowered plan: precision is
// a property of how the plan holds a layer, not of the authored model, so it is chosen last.
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <set>

#include "compiler/passes.h"
#include "plan/plan_io.h"
#include "support/overloaded.h"

namespace taxel::compiler {
namespace {

using plan::WeightPrecision;

Expected<WeightPrecision> ParseOnePrecision(const std::string& text, const std::string& where) {
  if (text == "f32") return WeightPrecision::kF32;
  if (text == "bf16") return WeightPrecision::kBf16;
  if (text == "int8") return WeightPrecision::kInt8;
  return Status::Error(where + ": expected a precision f32, bf16 or int8, found '" + text + "'");
}

// The symmetric per-output int8 form of `weight`, whose entry (i, o) is at i * in_stride +
// o * out_stride: scale[o] = max |w[.][o]| / 127 and q = w / scale rounded to nearest, ties to
// even; an output whose weights are all zero gets scale 0.
void QuantizeInt8(const std::vector<float>& weight, uint32_t inputs, uint32_t outputs, size_t in_stride,
                  size_t out_stride, plan::LowPrecisionWeights& low) {
  low.int8.assign(weight.size(), 0);
  low.scale.assign(outputs, 0.f);
  for (uint32_t o = 0; o < outputs; ++o) {
    float max_abs = 0.f;
    for (uint32_t i = 0; i < inputs; ++i) max_abs = std::max(max_abs, std::fabs(weight[i * in_stride + o * out_stride]));
    if (!(max_abs / 127.f > 0.f)) continue;  // all zero, or so small the step would round to 0
    // The clipping range with the least squared error over this output's weights, from max |w|
    // down to half of it: a few large weights should not coarsen every other one's step.
    float scale = max_abs / 127.f;
    double best_error = -1;
    for (int step = 0; step <= 20; ++step) {
      const float s = max_abs * (1.f - 0.025f * static_cast<float>(step)) / 127.f;
      double error = 0;
      for (uint32_t i = 0; i < inputs; ++i) {
        const float w = weight[i * in_stride + o * out_stride];
        const float q = std::clamp(std::nearbyint(w / s), -127.f, 127.f);
        error += static_cast<double>(w - q * s) * (w - q * s);
      }
      if (best_error < 0 || error < best_error) best_error = error, scale = s;
    }
    low.scale[o] = scale;
    for (uint32_t i = 0; i < inputs; ++i) {
      const size_t at = i * in_stride + o * out_stride;
      const float q = std::nearbyint(weight[at] / scale);
      low.int8[at] = static_cast<int8_t>(std::clamp(q, -127.f, 127.f));
    }
  }
}

void ToBf16(const std::vector<float>& weight, plan::LowPrecisionWeights& low) {
  low.bf16.resize(weight.size());
  for (size_t i = 0; i < weight.size(); ++i) low.bf16[i] = Eigen::bfloat16(weight[i]).value;  // nearest even
}

// Whether every weight is finite: the scales and rounding assume it (a plan read from a file or
// built by a compile is checked before, a plan built in code may not be).
bool AllFinite(const std::vector<float>& weight) {
  return std::all_of(weight.begin(), weight.end(), [](float w) { return std::isfinite(w); });
}

// Replaces the float matrix of a step by `precision`'s form; `by_input`: stored [in][out].
void Store(WeightPrecision precision, std::vector<float>& weight, uint32_t in, uint32_t out, bool by_input,
           WeightPrecision& step_precision, plan::LowPrecisionWeights& low) {
  step_precision = precision;
  if (precision == WeightPrecision::kF32) return;
  if (precision == WeightPrecision::kBf16) {
    ToBf16(weight, low);
  } else if (by_input) {
    QuantizeInt8(weight, in, out, out, 1, low);
  } else {
    QuantizeInt8(weight, in, out, 1, in, low);
  }
  std::vector<float>().swap(weight);
}

}  // namespace

Expected<PrecisionChoice> ParsePrecisionChoice(const std::string& text) {
  PrecisionChoice choice;
  size_t begin = 0;
  bool first = true;
  while (begin <= text.size()) {
    const size_t end = std::min(text.find(',', begin), text.size());
    const std::string item = text.substr(begin, end - begin);
    const size_t eq = item.find('=');
    if (eq == std::string::npos) {
      if (!first) {
        return Status::Error("--precision: expected LAYER=PRECISION after the first entry, found '" + item + "'");
      }
      auto p = ParseOnePrecision(item, "--precision");
      if (!p.ok()) return p.status();
      choice.all = *p;
    } else {
      const std::string layer = item.substr(0, eq);
      if (layer.empty()) return Status::Error("--precision: expected a layer name before '=' in '" + item + "'");
      auto p = ParseOnePrecision(item.substr(eq + 1), "--precision " + layer);
      if (!p.ok()) return p.status();
      for (const auto& [name, _] : choice.layers) {
        if (name == layer) return Status::Error("--precision: layer '" + layer + "' is given twice");
      }
      choice.layers.emplace_back(layer, *p);
    }
    first = false;
    begin = end + 1;
  }
  return choice;
}

Status QuantizeWeights(plan::Plan& plan, const PrecisionChoice& choice, PassLog& log) {
  std::set<std::string> takers, all_steps;
  for (const plan::Step& step : plan.steps) {
    all_steps.insert(step.name);
    if (std::holds_alternative<plan::LinearOp>(step.op) || std::holds_alternative<plan::FullyConnectedOp>(step.op)) {
      takers.insert(step.name);
    }
  }
  for (const plan::Step& step : plan.steps) {
    const auto* linear = std::get_if<plan::LinearOp>(&step.op);
    const auto* fc = std::get_if<plan::FullyConnectedOp>(&step.op);
    if ((linear && !AllFinite(linear->weight_by_input)) || (fc && !AllFinite(fc->weight))) {
      return Status::Error("layer '" + step.name + "': expected finite weights to store in a lower precision, "
                           "found a NaN or infinity");
    }
  }
  for (const auto& [layer, precision] : choice.layers) {
    if (takers.count(layer)) continue;
    std::string names;
    for (const std::string& n : takers) names += (names.empty() ? "" : ", ") + n;
    if (all_steps.count(layer)) {
      return Status::Error("--precision " + layer + ": only linear and fully connected layers take " +
                           plan::WeightPrecisionName(precision) + " weights (in this plan: " +
                           (names.empty() ? "none" : names) + "); '" + layer + "' keeps f32");
    }
    return Status::Error("--precision " + layer + ": expected a layer of the plan that holds a weight matrix (" +
                         (names.empty() ? "none" : names) + "), found no step named '" + layer + "'");
  }
  for (plan::Step& step : plan.steps) {
    // The precision named for this layer, else `all` for a matrix above min_bytes.
    std::string note;
    auto precision_of = [&](uint32_t in, uint32_t out) {
      for (const auto& [layer, p] : choice.layers) {
        if (layer == step.name) return p;
      }
      const uint64_t bytes = uint64_t{in} * out * 4;
      if (choice.all != WeightPrecision::kF32 && bytes <= choice.min_bytes) {
        note = " (" + std::to_string(bytes >> 10) + " KiB: at most " + std::to_string(choice.min_bytes >> 10) +
               " KiB stays f32 unless named)";
        return WeightPrecision::kF32;
      }
      return choice.all;
    };
    std::visit(Overloaded{
                   [&](plan::LinearOp& linear) {
                     const WeightPrecision precision = precision_of(linear.in_features, linear.out_features);
                     Store(precision, linear.weight_by_input, linear.in_features, linear.out_features, true,
                           linear.precision, linear.low);
                     log.push_back(step.name + ": weights " + plan::WeightPrecisionName(precision) + note);
                   },
                   [&](plan::FullyConnectedOp& fc) {
                     const WeightPrecision precision = precision_of(fc.in_features, fc.out_features);
                     Store(precision, fc.weight, fc.in_features, fc.out_features, false, fc.precision, fc.low);
                     log.push_back(step.name + ": weights " + plan::WeightPrecisionName(precision) + note);
                   },
                   // Their weights stay f32: small next to the layers above, or read as sparse or
                   // per-event tables whose float sums the reference rounds the same way.
                   [](plan::GraphConvOp&) {}, [](plan::StaticGraphConvOp&) {}, [](plan::ChannelAffineOp&) {},
                   [](plan::TemporalMaxPoolOp&) {}, [](plan::LifOp&) {}, [](plan::SpikeRateOp&) {},
                   [](plan::VotingOp&) {}, [](plan::ActivationOp&) {}, [](plan::FeatureMaxPoolOp&) {},
                   [](plan::ConcatOp&) {},
               },
               step.op);
  }
  return Status::Ok();
}

}  // namespace taxel::compiler
