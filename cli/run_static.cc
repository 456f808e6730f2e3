// `taxel run` for static (one frame per sample) plans, e.g. HGCN on a hand's tactile frame:
// multi-label outputs (score > 0.5), per-output and exact-match accuracy against 0/1 labels.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>

#include <filesystem>

#include "cli/commands.h"
#include "data/frame_binding.h"
#include "train/static_trainer.h"
#include "support/tensor_io.h"
#include "tools/confusion_svg.h"

namespace taxel::cli {

namespace {

// The plan's inputs and the optional labels, from one .npy per input or from a frames folder.
struct StaticInputs {
  std::vector<FloatTensor> arrays;  // from .npy files
  data::BoundFrames frames;               // from a folder
  std::vector<executor::InputView> views;
  std::vector<float> labels;        // [samples][outputs] or empty
  std::string labels_source;
};

Status ReadLabels(const std::string& path, uint32_t samples, uint32_t outputs, StaticInputs& in) {
  auto t = ReadNpy(path);
  if (!t.ok()) return t.status();
  const std::vector<int64_t> want = {static_cast<int64_t>(samples), outputs};
  if (t->shape != want) {
    return Status::Error(path + ": expected labels of shape " + ShapeToString(want) + " (samples, outputs), found " +
                         ShapeToString(t->shape));
  }
  for (size_t i = 0; i < t->data.size(); ++i) {
    if (t->data[i] != 0.f && t->data[i] != 1.f) {
      return Status::Error(path + ": expected 0 or 1, found " + std::to_string(t->data[i]) + " at sample " +
                           std::to_string(i / outputs) + ", output " + std::to_string(i % outputs));
    }
  }
  in.labels = std::move(t->data);
  in.labels_source = path;
  return Status::Ok();
}

Expected<StaticInputs> GatherInputs(const executor::Executor& exec, const StaticRunArgs& args, uint32_t& samples) {
  const plan::Plan& plan = exec.plan();
  StaticInputs in;
  std::error_code ec;
  if (args.inputs.size() == 1 && std::filesystem::is_directory(args.inputs[0], ec)) {
    if (!args.labels.empty()) {
      return Status::Error("--labels: a frames folder carries its own labels; give .npy inputs to use --labels");
    }
    auto split = data::LoadFrameSplit(args.inputs[0]);
    if (!split.ok()) return split.status();
    auto bound = data::BindFrames(*split, data::BindingsOf(plan.inputs), plan.num_outputs());
    if (!bound.ok()) return bound.status();
    in.frames = std::move(bound).value();
    for (size_t k = 0; k < plan.inputs.size(); ++k) {
      const plan::InputSpec& spec = plan.inputs[k];
      const int64_t count = static_cast<int64_t>(in.frames.count);
      in.views.push_back({in.frames.inputs[k].data(), spec.taxels != 0 ? std::vector<int64_t>{count, spec.taxels, spec.channels}
                                                                       : std::vector<int64_t>{count, spec.features}});
    }
    in.labels = std::move(in.frames.targets);
    in.labels_source = args.inputs[0];
  } else {
    if (args.inputs.size() != plan.inputs.size()) {
      std::string names;
      for (const plan::InputSpec& spec : plan.inputs) names += (names.empty() ? "'" : ", '") + spec.name + "'";
      return Status::Error("inputs: expected " + std::to_string(plan.inputs.size()) + " .npy files (" + names +
                           ", in that order) or one frames folder, found " + std::to_string(args.inputs.size()));
    }
    for (const std::string& path : args.inputs) {
      auto t = ReadNpy(path);
      if (!t.ok()) return t.status();
      in.arrays.push_back(std::move(t).value());
    }
    for (const FloatTensor& t : in.arrays) in.views.push_back({t.data.data(), t.shape});
  }
  size_t failed = in.views.size();
  auto batch = exec.CheckStaticInputs(in.views, &failed);
  if (!batch.ok()) {
    // The executor names the plan's input; the file is named here.
    return failed < args.inputs.size() ? batch.status().WithContext(args.inputs[failed]) : batch.status();
  }
  samples = *batch;
  if (!args.labels.empty()) TAXEL_RETURN_IF_ERROR(ReadLabels(args.labels, samples, plan.num_outputs(), in));
  return in;
}

}  // namespace

int RunStaticPlan(const executor::Executor& exec, const StaticRunArgs& args) {
  const plan::Plan& plan = exec.plan();
  uint32_t samples = 0;
  auto gathered = GatherInputs(exec, args, samples);
  if (!gathered.ok()) return ReportError(gathered.status());
  const std::vector<executor::InputView>& views = gathered->views;
  const std::vector<float>& label_values = gathered->labels;
  const uint32_t outputs = plan.num_outputs();
  // Reference scores are read and checked before anything runs or is written.
  std::optional<FloatTensor> expected;
  if (!args.expect.empty()) {
    auto read = ReadNpy(args.expect);
    if (!read.ok()) return ReportError(read.status().WithContext("--expect"));
    const std::vector<int64_t> want = {static_cast<int64_t>(samples), static_cast<int64_t>(outputs)};
    if (read->shape != want) {
      return ReportError(Status::Error(args.expect + ": expected reference scores of shape " + ShapeToString(want) +
                                       " (samples, outputs), found " + ShapeToString(read->shape)));
    }
    expected = std::move(read).value();
  }
  executor::BatchOptions options;
  options.threads = args.threads;
  const auto start = std::chrono::steady_clock::now();
  auto result = exec.RunStatic(views, options);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!result.ok()) return ReportError(result.status());

  const uint32_t n = samples;
  nlohmann::json report = {{"model", plan.model_name}, {"samples", n}, {"threads", args.threads},
                           {"seconds", seconds}, {"ms_per_sample", 1e3 * seconds / n}};
  std::vector<double> per_output(outputs, 0.0);
  size_t exact = 0;
  if (!label_values.empty()) {
    for (uint32_t b = 0; b < n; ++b) {
      bool all = true;
      for (uint32_t o = 0; o < outputs; ++o) {
        const bool right = result->labels[size_t{b} * outputs + o] == (label_values[size_t{b} * outputs + o] == 1.f);
        per_output[o] += right;
        all = all && right;
      }
      exact += all;
    }
    for (double& a : per_output) a = 100.0 * a / n;
    report["per_output_accuracy_percent"] = per_output;
    report["exact_match_accuracy_percent"] = 100.0 * exact / n;
    train::MultiLabelTally tally(outputs);
    tally.Add(result->scores.data(), label_values.data(), n, 0.0);
    report["detection_rate_percent"] = 100.0 * tally.Result().detection_rate;
  }
  if (!args.predictions.empty()) {
    std::ostringstream csv;
    csv << "sample";
    for (uint32_t o = 0; o < outputs; ++o) csv << ",score_" << o;
    for (uint32_t o = 0; o < outputs; ++o) csv << ",predicted_" << o;
    if (!label_values.empty()) for (uint32_t o = 0; o < outputs; ++o) csv << ",label_" << o;
    csv << '\n';
    char buf[32];
    for (uint32_t b = 0; b < n; ++b) {
      csv << b;
      for (uint32_t o = 0; o < outputs; ++o) {
        std::snprintf(buf, sizeof buf, "%.9g", result->scores[size_t{b} * outputs + o]);
        csv << ',' << buf;
      }
      for (uint32_t o = 0; o < outputs; ++o) csv << ',' << int{result->labels[size_t{b} * outputs + o]};
      if (!label_values.empty()) for (uint32_t o = 0; o < outputs; ++o) csv << ',' << label_values[size_t{b} * outputs + o];
      csv << '\n';
    }
    if (Status s = WriteFileAtomically(args.predictions, csv.str()); !s.ok()) return ReportError(s);
    if (!label_values.empty()) {
      // One 2 x 2 panel per output (property): absent or present, true against predicted.
      std::vector<tools::ConfusionPanel> panels;
      for (uint32_t o = 0; o < outputs; ++o) {
        tools::ConfusionPanel panel;
        char title[96];
        std::snprintf(title, sizeof title, "output %u: %.2f%%", o, per_output[o]);
        panel.title = title;
        panel.classes = {"absent", "present"};
        panel.counts.assign(2, std::vector<uint32_t>(2, 0));
        for (uint32_t b = 0; b < n; ++b) {
          ++panel.counts[label_values[size_t{b} * outputs + o] == 1.f][result->labels[size_t{b} * outputs + o] ? 1 : 0];
        }
        panels.push_back(std::move(panel));
      }
      const std::string picture = tools::ConfusionSvgPath(args.predictions);
      if (Status s = WriteFileAtomically(picture, tools::ConfusionSvg(panels)); !s.ok()) return ReportError(s);
    }
  }
  // Against reference scores: the largest difference, and a failure beyond the tolerance (after
  // the report, so that what was computed is still shown).
  std::string mismatch;
  if (expected) {
    double largest = 0;
    size_t at = 0;
    for (size_t i = 0; i < expected->data.size(); ++i) {
      const double difference = std::fabs(double{result->scores[i]} - double{expected->data[i]});
      if (std::isnan(difference)) {  // a NaN on either side is a mismatch, whatever follows
        largest = difference, at = i;
        break;
      }
      if (difference > largest) largest = difference, at = i;
    }
    report["expected_scores"] = args.expect;
    report["max_abs_score_difference"] = largest;
    if (!(largest <= args.atol)) {
      char where[256];
      std::snprintf(where, sizeof where, "sample %zu, output %zu: score %.9g, expected %.9g (difference %.3g > atol %.3g)",
                    at / outputs, at % outputs, result->scores[at], expected->data[at], largest, args.atol);
      mismatch = args.expect + ": scores differ from the reference at " + std::string(where);
    }
  }
  if (args.json) {
    std::printf("%s\n", JsonText(report).c_str());
    if (!mismatch.empty()) return ReportError(Status::Error(mismatch));
    return 0;
  }
  std::printf("model %s: %u samples, %d thread(s), %.3f ms per sample\n", plan.model_name.c_str(), n, args.threads,
              1e3 * seconds / n);
  if (!label_values.empty()) {
    std::printf("per-output accuracy (score > 0.5 against the label):");
    for (uint32_t o = 0; o < outputs; ++o) std::printf(" %u: %.2f%%", o, per_output[o]);
    std::printf("\nexact-match accuracy (every output right): %.2f%% (%zu/%u)\n", 100.0 * exact / n, exact, n);
    std::printf("detection rate (present properties predicted present): %.2f%%\n",
                report["detection_rate_percent"].get<double>());
  }
  if (expected) {
    if (!mismatch.empty()) return ReportError(Status::Error(mismatch));
    std::printf("scores match %s: largest difference %.3g (atol %.3g)\n", args.expect.c_str(),
                report["max_abs_score_difference"].get<double>(), args.atol);
  }
  if (!args.predictions.empty()) {
    std::printf("predictions written to %s%s%s\n", args.predictions.c_str(),
                label_values.empty() ? "" : ", confusion matrices to ",
                label_values.empty() ? "" : tools::ConfusionSvgPath(args.predictions).c_str());
  }
  return 0;
}

}  // namespace taxel::cli
