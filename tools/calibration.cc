#include "tools/calibration.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "data/frame_binding.h"
#include "data/frame_dataset.h"
#include "data/sample_set.h"

namespace taxel::tools {
namespace {

std::string DataFolder(const std::string& data) {
  std::error_code ec;
  const std::filesystem::path test = std::filesystem::path(data) / "test";
  return std::filesystem::is_directory(test, ec) ? test.string() : data;
}

Status SameModel(const plan::Plan& a, const plan::Plan& b) {
  const bool same_inputs = a.inputs.size() == b.inputs.size() &&
                           std::equal(a.inputs.begin(), a.inputs.end(), b.inputs.begin(),
                                      [](const plan::InputSpec& x, const plan::InputSpec& y) {
                                        return x.name == y.name && x.width() == y.width() && x.time_bins == y.time_bins;
                                      });
  if (a.is_static != b.is_static || !same_inputs || a.num_outputs() != b.num_outputs()) {
    return Status::Error("calibration: expected two plans of one model, found '" + a.model_name + "' and '" +
                         b.model_name + "' with different inputs or outputs");
  }
  return Status::Ok();
}

void CompareScores(const executor::BatchResult& r, const executor::BatchResult& c, CalibrationReport& report) {
  for (size_t i = 0; i < r.scores.size(); ++i) {
    report.max_score_difference = std::max(report.max_score_difference,
                                           static_cast<double>(std::fabs(r.scores[i] - c.scores[i])));
  }
}

Expected<CalibrationReport> CalibrateSpiking(const executor::Executor& reference, const executor::Executor& candidate,
                                             const std::string& folder, int threads) {
  auto samples = data::LoadSamples(folder, [&](const std::vector<int64_t>& shape) {
    return reference.CheckInputShape(shape);
  });
  if (!samples.ok()) return samples.status().WithContext("calibration data " + folder);
  TAXEL_RETURN_IF_ERROR(reference.CheckInputShape(samples->batch_shape(samples->size())).WithContext(folder));
  for (size_t i = 0; i < samples->size(); ++i) {
    if (samples->labels[i] < 0 || static_cast<uint32_t>(samples->labels[i]) >= reference.plan().num_outputs()) {
      return Status::Error(samples->files[i] + ": expected a label 0.." +
                           std::to_string(reference.plan().num_outputs() - 1) + " in the file name, found " +
                           std::to_string(samples->labels[i]));
    }
  }
  executor::BatchOptions options;
  options.threads = threads;
  const std::vector<int64_t> shape = samples->batch_shape(samples->size());
  auto r = reference.RunBatch(samples->data.data(), shape, options);
  if (!r.ok()) return r.status();
  auto c = candidate.RunBatch(samples->data.data(), shape, options);
  if (!c.ok()) return c.status();
  CalibrationReport report;
  report.data = folder;
  report.samples = samples->size();
  size_t right_r = 0, right_c = 0, same = 0;
  for (size_t i = 0; i < report.samples; ++i) {
    const uint32_t label = static_cast<uint32_t>(samples->labels[i]);
    right_r += r->predictions[i] == label;
    right_c += c->predictions[i] == label;
    same += r->predictions[i] == c->predictions[i];
  }
  report.reference_accuracy = static_cast<double>(right_r) / report.samples;
  report.candidate_accuracy = static_cast<double>(right_c) / report.samples;
  report.agreement = static_cast<double>(same) / report.samples;
  CompareScores(*r, *c, report);
  return report;
}

Expected<CalibrationReport> CalibrateStatic(const executor::Executor& reference, const executor::Executor& candidate,
                                            const std::string& folder, int threads) {
  auto split = data::LoadFrameSplit(folder);
  if (!split.ok()) return split.status().WithContext("calibration data");
  const plan::Plan& plan = reference.plan();
  auto bound = data::BindFrames(*split, data::BindingsOf(plan.inputs), plan.num_outputs());
  if (!bound.ok()) return bound.status();
  std::vector<executor::InputView> views;
  for (size_t k = 0; k < plan.inputs.size(); ++k) {
    executor::InputView view{bound->inputs[k].data(), {static_cast<int64_t>(bound->count)}};
    const plan::InputSpec& in = plan.inputs[k];
    if (in.taxels != 0) {
      view.shape.push_back(in.taxels);
      view.shape.push_back(in.channels);
    } else {
      view.shape.push_back(in.features);
    }
    views.push_back(view);
  }
  executor::BatchOptions options;
  options.threads = threads;
  auto r = reference.RunStatic(views, options);
  if (!r.ok()) return r.status();
  auto c = candidate.RunStatic(views, options);
  if (!c.ok()) return c.status();
  CalibrationReport report;
  report.data = folder;
  report.samples = bound->count;
  report.is_static = true;
  const uint32_t outputs = plan.num_outputs();
  size_t right_r = 0, right_c = 0, same = 0;
  for (size_t i = 0; i < report.samples; ++i) {
    bool all_r = true, all_c = true, all_same = true;
    for (uint32_t o = 0; o < outputs; ++o) {
      const size_t at = i * outputs + o;
      const uint8_t label = bound->targets[at] > 0.5f ? 1 : 0;
      all_r = all_r && r->labels[at] == label;
      all_c = all_c && c->labels[at] == label;
      all_same = all_same && r->labels[at] == c->labels[at];
    }
    right_r += all_r, right_c += all_c, same += all_same;
  }
  report.reference_accuracy = static_cast<double>(right_r) / report.samples;
  report.candidate_accuracy = static_cast<double>(right_c) / report.samples;
  report.agreement = static_cast<double>(same) / report.samples;
  CompareScores(*r, *c, report);
  return report;
}

}  // namespace

Expected<CalibrationReport> Calibrate(const executor::Executor& reference, const executor::Executor& candidate,
                                      const std::string& data, int threads) {
  TAXEL_RETURN_IF_ERROR(SameModel(reference.plan(), candidate.plan()));
  const std::string folder = DataFolder(data);
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec)) {
    return Status::Error("calibration data " + folder + ": expected a folder, found none");
  }
  return reference.plan().is_static ? CalibrateStatic(reference, candidate, folder, threads)
                                    : CalibrateSpiking(reference, candidate, folder, threads);
}

}  // namespace taxel::tools
