// `taxel run` for static (one frame per sample) plans, e.g. HGCN on a hand's tactile frame:
// multi-label outputs (score > 0.5), per-output and exact-match accuracy against 0/1 labels.
#include <chrono>
#include <cstdio>
#include <sstream>

#include "cli/commands.h"
#include "support/tensor_io.h"

namespace taxel::cli {

int RunStaticPlan(const executor::Executor& exec, const StaticRunArgs& args) {
  const plan::Plan& plan = exec.plan();
  if (args.inputs.size() != plan.inputs.size()) {
    std::string names;
    for (const plan::InputSpec& in : plan.inputs) names += (names.empty() ? "'" : ", '") + in.name + "'";
    return ReportError(Status::Error("inputs: expected " + std::to_string(plan.inputs.size()) + " .npy files (" +
                                     names + ", in that order), found " + std::to_string(args.inputs.size())));
  }
  std::vector<FloatTensor> arrays;
  std::vector<executor::InputView> views;
  for (const std::string& path : args.inputs) {
    auto t = ReadNpy(path);
    if (!t.ok()) return ReportError(t.status());
    arrays.push_back(std::move(t).value());
  }
  for (size_t k = 0; k < arrays.size(); ++k) views.push_back({arrays[k].data.data(), arrays[k].shape});
  size_t failed = args.inputs.size();
  auto batch = exec.CheckStaticInputs(views, &failed);
  if (!batch.ok()) {
    // The executor names the plan's input; the file is named here.
    return ReportError(failed < args.inputs.size() ? batch.status().WithContext(args.inputs[failed]) : batch.status());
  }
  const uint32_t outputs = plan.num_outputs();
  FloatTensor labels;
  if (!args.labels.empty()) {
    auto t = ReadNpy(args.labels);
    if (!t.ok()) return ReportError(t.status());
    labels = std::move(t).value();
    const std::vector<int64_t> want = {static_cast<int64_t>(*batch), outputs};
    if (labels.shape != want) {
      return ReportError(Status::Error(args.labels + ": expected labels of shape " + ShapeToString(want) +
                                       " (samples, outputs), found " + ShapeToString(labels.shape)));
    }
    for (size_t i = 0; i < labels.data.size(); ++i) {
      if (labels.data[i] != 0.f && labels.data[i] != 1.f) {
        return ReportError(Status::Error(args.labels + ": expected 0 or 1, found " + std::to_string(labels.data[i]) +
                                         " at sample " + std::to_string(i / outputs) + ", output " +
                                         std::to_string(i % outputs)));
      }
    }
  }
  executor::BatchOptions options;
  options.threads = args.threads;
  const auto start = std::chrono::steady_clock::now();
  auto result = exec.RunStatic(views, options);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!result.ok()) return ReportError(result.status());

  const uint32_t n = *batch;
  nlohmann::json report = {{"model", plan.model_name}, {"samples", n}, {"threads", args.threads},
                           {"seconds", seconds}, {"ms_per_sample", 1e3 * seconds / n}};
  std::vector<double> per_output(outputs, 0.0);
  size_t exact = 0;
  if (!labels.data.empty()) {
    for (uint32_t b = 0; b < n; ++b) {
      bool all = true;
      for (uint32_t o = 0; o < outputs; ++o) {
        const bool right = result->labels[size_t{b} * outputs + o] == (labels.data[size_t{b} * outputs + o] == 1.f);
        per_output[o] += right;
        all = all && right;
      }
      exact += all;
    }
    for (double& a : per_output) a = 100.0 * a / n;
    report["per_output_accuracy_percent"] = per_output;
    report["exact_match_accuracy_percent"] = 100.0 * exact / n;
  }
  if (!args.predictions.empty()) {
    std::ostringstream csv;
    csv << "sample";
    for (uint32_t o = 0; o < outputs; ++o) csv << ",score_" << o;
    for (uint32_t o = 0; o < outputs; ++o) csv << ",predicted_" << o;
    if (!labels.data.empty()) for (uint32_t o = 0; o < outputs; ++o) csv << ",label_" << o;
    csv << '\n';
    char buf[32];
    for (uint32_t b = 0; b < n; ++b) {
      csv << b;
      for (uint32_t o = 0; o < outputs; ++o) {
        std::snprintf(buf, sizeof buf, "%.9g", result->scores[size_t{b} * outputs + o]);
        csv << ',' << buf;
      }
      for (uint32_t o = 0; o < outputs; ++o) csv << ',' << int{result->labels[size_t{b} * outputs + o]};
      if (!labels.data.empty()) for (uint32_t o = 0; o < outputs; ++o) csv << ',' << labels.data[size_t{b} * outputs + o];
      csv << '\n';
    }
    if (Status s = WriteFileAtomically(args.predictions, csv.str()); !s.ok()) return ReportError(s);
  }
  if (args.json) {
    std::printf("%s\n", JsonText(report).c_str());
    return 0;
  }
  std::printf("model %s: %u samples, %d thread(s), %.3f ms per sample\n", plan.model_name.c_str(), n, args.threads,
              1e3 * seconds / n);
  if (!labels.data.empty()) {
    std::printf("per-output accuracy (score > 0.5 against the label):");
    for (uint32_t o = 0; o < outputs; ++o) std::printf(" %u: %.2f%%", o, per_output[o]);
    std::printf("\nexact-match accuracy (every output right): %.2f%% (%zu/%u)\n", 100.0 * exact / n, exact, n);
  }
  if (!args.predictions.empty()) std::printf("predictions written to %s\n", args.predictions.c_str());
  return 0;
}

}  // namespace taxel::cli
