#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "cli/commands.h"
#include "data/sample_set.h"
#include "training_runs/progress.h"
#include "support/tensor_io.h"
#include "tools/confusion_svg.h"

namespace taxel::cli {
namespace {

struct RunArgs {
  std::string model;
  std::vector<std::string> inputs;
  std::string labels;
  std::string weights;
  std::string predictions;
  std::string mode = "batch";
  int threads = 1;
  bool json = false;
  std::string expect;
  double atol = 1e-5;
};

struct Outcome {
  std::vector<uint32_t> predictions;
  std::vector<float> scores;  // [samples][outputs]
  uint32_t num_outputs = 0;
  double seconds = 0;
};

Expected<Outcome> RunBatches(const executor::Executor& exec, const data::SampleSet& samples, int threads) {
  Outcome outcome;
  outcome.num_outputs = exec.plan().num_outputs();
  const size_t per_sample = samples.data.size() / samples.size();
  constexpr size_t kChunk = 16;  // progress granularity; every sample runs independently anyway
  runs::ProgressBar bar("running", samples.size());
  const auto start = std::chrono::steady_clock::now();
  for (size_t begin = 0; begin < samples.size(); begin += kChunk) {
    const size_t count = std::min(kChunk, samples.size() - begin);
    executor::BatchOptions options;
    options.threads = threads;
    auto result = exec.RunBatch(samples.data.data() + begin * per_sample, samples.batch_shape(count), options);
    if (!result.ok()) return result.status().WithContext(samples.files[begin]);
    outcome.predictions.insert(outcome.predictions.end(), result->predictions.begin(), result->predictions.end());
    outcome.scores.insert(outcome.scores.end(), result->scores.begin(), result->scores.end());
    bar.Update(begin + count);
  }
  outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  bar.Finish();
  return outcome;
}

// One time bin at a time through a single stream, as a control loop would feed it.
Expected<Outcome> RunStreaming(const executor::Executor& exec, const data::SampleSet& samples) {
  Outcome outcome;
  outcome.num_outputs = exec.plan().num_outputs();
  const plan::InputSpec& in = exec.plan().inputs[0];
  TAXEL_RETURN_IF_ERROR(exec.CheckInputShape(samples.batch_shape(1)).WithContext(samples.files[0]));
  executor::Stream stream = exec.NewStream();
  std::vector<float> bins(size_t{in.width()} * in.time_bins);
  runs::ProgressBar bar("streaming", samples.size());
  const auto start = std::chrono::steady_clock::now();
  for (size_t b = 0; b < samples.size(); ++b) {
    const float* sample = samples.data.data() + b * in.width() * in.time_bins;
    executor::ToTimeMajor(sample, in.width(), in.time_bins, bins.data());
    stream.Reset();
    for (uint32_t t = 0; t < in.time_bins; ++t) {
      if (Status s = stream.Push(bins.data() + size_t{t} * in.width(), in.width()); !s.ok()) {
        return s.WithContext(samples.files[b]);
      }
    }
    outcome.predictions.push_back(stream.predicted_class());
    outcome.scores.insert(outcome.scores.end(), stream.scores().begin(), stream.scores().end());
    bar.Update(b + 1);
  }
  outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  bar.Finish();
  return outcome;
}

std::string PredictionsCsv(const data::SampleSet& samples, const Outcome& outcome) {
  std::ostringstream out;
  out << "file,label,predicted,correct\n";
  for (size_t b = 0; b < samples.size(); ++b) {
    out << std::filesystem::path(samples.files[b]).filename().string() << ',' << samples.labels[b] << ','
        << outcome.predictions[b] << ','
        << (samples.labels[b] < 0 ? "" : (samples.labels[b] == static_cast<int32_t>(outcome.predictions[b]) ? "1" : "0"))
        << '\n';
  }
  return out.str();
}

int RunRun(const RunArgs& args) {
  auto exec = LoadExecutor(args.model, args.weights);
  if (!exec.ok()) return ReportError(exec.status());
  if (exec->plan().is_static) {
    return RunStaticPlan(*exec, StaticRunArgs{args.inputs, args.labels, args.predictions, args.threads, args.json,
                                              args.expect, args.atol});
  }
  if (!args.expect.empty()) {
    return ReportError(Status::Error("--expect: compares a static plan's scores; " + args.model + " is spiking"));
  }
  if (args.inputs.size() != 1 || !args.labels.empty()) {
    return ReportError(Status::Error(args.model + ": a spiking model takes one input (a sample, a batch or a "
                                     "folder of samples, labels in the file names), found " +
                                     std::to_string(args.inputs.size()) + (args.inputs.size() == 1 ? " input" : " inputs") +
                                     (args.labels.empty() ? "" : " and --labels")));
  }
  auto samples = data::LoadSamples(args.inputs[0], [&](const std::vector<int64_t>& shape) { return exec->CheckInputShape(shape); });
  if (!samples.ok()) return ReportError(samples.status());
  const uint32_t outputs = exec->plan().num_outputs();
  for (size_t b = 0; b < samples->size(); ++b) {
    if (samples->labels[b] >= static_cast<int32_t>(outputs)) {
      return ReportError(Status::Error(samples->files[b] + ": expected a label in 0.." + std::to_string(outputs - 1) +
                                       " (the model has " + std::to_string(outputs) + " classes), found " +
                                       std::to_string(samples->labels[b])));
    }
  }
  auto outcome = args.mode == "stream" ? RunStreaming(*exec, *samples) : RunBatches(*exec, *samples, args.threads);
  if (!outcome.ok()) return ReportError(outcome.status());

  size_t labelled = 0, correct = 0;
  // One row and one column per class of the model, whatever labels the samples happen to carry
  // (labels were checked against it above; predictions are always below it).
  const uint32_t classes = outputs;
  std::vector<std::vector<uint32_t>> confusion(classes, std::vector<uint32_t>(classes, 0));
  for (size_t b = 0; b < samples->size(); ++b) {
    if (samples->labels[b] < 0) continue;
    ++labelled;
    correct += samples->labels[b] == static_cast<int32_t>(outcome->predictions[b]);
    ++confusion[samples->labels[b]][outcome->predictions[b]];
  }
  const double accuracy = labelled ? 100.0 * correct / labelled : 0.0;
  const double ms_per_sample = 1e3 * outcome->seconds / samples->size();

  nlohmann::json report = {{"model", exec->plan().model_name}, {"samples", samples->size()},
                           {"mode", args.mode}, {"threads", args.threads},
                           {"seconds", outcome->seconds}, {"ms_per_sample", ms_per_sample},
                           {"samples_per_second", samples->size() / outcome->seconds}};
  if (labelled) {
    report["accuracy_percent"] = accuracy;
    report["correct"] = correct;
    report["confusion"] = confusion;
  }
  if (!args.predictions.empty()) {
    std::string text;
    if (std::filesystem::path(args.predictions).extension() == ".json") {
      nlohmann::json rows = nlohmann::json::array();
      for (size_t b = 0; b < samples->size(); ++b) {
        rows.push_back({{"file", samples->files[b]}, {"label", samples->labels[b]},
                        {"predicted", outcome->predictions[b]},
                        {"scores", std::vector<float>(outcome->scores.begin() + b * outputs,
                                                      outcome->scores.begin() + (b + 1) * outputs)}});
      }
      nlohmann::json full = report;
      full["predictions"] = rows;
      text = JsonText(full) + "\n";
    } else {
      text = PredictionsCsv(*samples, *outcome);
    }
    if (Status s = WriteFileAtomically(args.predictions, text); !s.ok()) return ReportError(s);
    if (labelled) {
      tools::ConfusionPanel panel;
      char title[160];
      std::snprintf(title, sizeof title, "%s: %zu samples, accuracy %.2f%%", exec->plan().model_name.c_str(), labelled,
                    accuracy);
      panel.title = title;
      for (uint32_t c = 0; c < classes; ++c) panel.classes.push_back(std::to_string(c));
      panel.counts = confusion;
      const std::string picture = tools::ConfusionSvgPath(args.predictions);
      if (Status s = WriteFileAtomically(picture, tools::ConfusionSvg({panel})); !s.ok()) return ReportError(s);
    }
  }
  if (args.json) {
    std::printf("%s\n", JsonText(report).c_str());
    return 0;
  }
  std::printf("model %s: %zu samples, %s mode, %d thread(s)\n", exec->plan().model_name.c_str(),
              samples->size(), args.mode.c_str(), args.threads);
  if (labelled) std::printf("accuracy: %.2f%% (%zu/%zu)\n", accuracy, correct, labelled);
  std::printf("throughput: %.0f samples/s (%.3f ms per sample)\n", samples->size() / outcome->seconds, ms_per_sample);
  if (labelled && classes <= 64) {
    std::printf("confusion matrix (row: true label, column: predicted; '.' = 0):\n     ");
    for (uint32_t c = 0; c < classes; ++c) std::printf("%3u", c);
    std::printf("\n");
    for (uint32_t r = 0; r < classes; ++r) {
      std::printf("%4u ", r);
      for (uint32_t c = 0; c < classes; ++c) {
        if (confusion[r][c]) std::printf("%3u", confusion[r][c]); else std::printf("  .");
      }
      std::printf("\n");
    }
  }
  if (!args.predictions.empty()) {
    std::printf("predictions written to %s%s%s\n", args.predictions.c_str(), labelled ? ", confusion matrix to " : "",
                labelled ? tools::ConfusionSvgPath(args.predictions).c_str() : "");
  }
  return 0;
}

}  // namespace

void AddRunCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand("run", "Run a plan (or a model file) on a sample or a directory of samples");
  cmd->add_option("model", args->model, "Plan file (.plan) or model file (.pbtxt, compiled in memory)")->required();
  cmd->add_option("inputs", args->inputs,
                  "Spiking: a .npy sample [taxels, channels, T] or batch [B, taxels, channels, T], or a directory "
                  "of sample_<i>_label_<c>.npy files. Static: a frames folder (e.g. DATA/test), or one .npy per model input, in the model's order "
                  "(e.g. features [B, taxels, channels] and joints [B, 16])")->required();
  cmd->add_option("--labels", args->labels, "Static models: .npy of 0/1 labels [B, outputs], for accuracy");
  cmd->add_option("--weights", args->weights, "Safetensors file replacing a model file's weights_file");
  cmd->add_option("-p,--predictions", args->predictions, "Write per-sample predictions (.csv, or .json with scores)");
  cmd->add_option("--mode", args->mode, "batch: whole samples; stream: one time bin at a time")
      ->check(CLI::IsMember({"batch", "stream"}));
  cmd->add_option("-j,--threads", args->threads, "Worker threads (batch mode; static: over blocks of 16 samples)")->check(CLI::Range(1, 256));
  cmd->add_flag("--json", args->json, "Print the summary as JSON");
  cmd->add_option("--expect", args->expect,
                  "Static models: .npy of reference scores [samples, outputs] (e.g. a golden case's "
                  "expected_output.npy); exit 1 when a score differs by more than --atol");
  cmd->add_option("--atol", args->atol, "Largest score difference --expect accepts")->check(CLI::Range(0.0, 1.0));
  cmd->callback([args, &exit_code] { exit_code = RunRun(*args); });
}

}  // namespace taxel::cli
