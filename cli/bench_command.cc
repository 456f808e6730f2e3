#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "cli/commands.h"
#include "data/sample_set.h"
#include "training_runs/progress.h"
#include "tools/synaptic_ops.h"
#include "support/tensor_io.h"

namespace taxel::cli {
namespace {

struct BenchArgs {
  std::vector<std::string> inputs;
  std::string model, input, weights, json_path;
  int warmup = 5, runs = 50, threads = 1, batch = 1;
  bool stream = false;
};

struct Percentiles {
  double mean = 0, min = 0, p50 = 0, p90 = 0, p99 = 0, max = 0;
};

Percentiles Summarize(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  Percentiles p;
  for (double x : v) p.mean += x / v.size();
  auto at = [&](double q) { return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))]; };
  p.min = v.front();
  p.max = v.back();
  p.p50 = at(0.5);
  p.p90 = at(0.9);
  p.p99 = at(0.99);
  return p;
}

int RunBench(BenchArgs args) {
  auto exec = LoadExecutor(args.model, args.weights);
  if (!exec.ok()) return ReportError(exec.status());
  if (exec->plan().is_static) {
    return BenchStaticPlan(*exec, StaticBenchArgs{args.inputs, args.json_path, args.warmup, args.runs, args.threads,
                                                  args.batch});
  }
  if (args.inputs.size() != 1) {
    return ReportError(Status::Error(args.model + ": a spiking model takes one input (a sample, a batch or a folder), found " +
                                     std::to_string(args.inputs.size())));
  }
  args.input = args.inputs[0];
  auto samples = data::LoadSamples(args.input);
  if (!samples.ok()) return ReportError(samples.status());
  const plan::InputSpec& in = exec->plan().inputs[0];
  if (Status s = exec->CheckInputShape(samples->batch_shape(1)); !s.ok()) return ReportError(s.WithContext(args.input));
  const size_t per_sample = samples->data.size() / samples->size();
  // One batch of `batch` samples, cycling through the inputs.
  std::vector<float> batch_data;
  for (int b = 0; b < args.batch; ++b) {
    const float* s = samples->data.data() + (b % samples->size()) * per_sample;
    batch_data.insert(batch_data.end(), s, s + per_sample);
  }
  const std::vector<int64_t> shape = samples->batch_shape(static_cast<size_t>(args.batch));
  executor::BatchOptions options;
  options.threads = args.threads;

  std::vector<double> latencies;  // milliseconds per run (batch) or microseconds per bin (stream)
  runs::ProgressBar bar("bench", args.warmup + args.runs);
  executor::Stream stream = exec->NewStream();
  std::vector<float> bins(per_sample);
  for (int r = 0; r < args.warmup + args.runs; ++r) {
    if (args.stream) {
      const float* s = samples->data.data() + (r % samples->size()) * per_sample;
      executor::ToTimeMajor(s, in.width(), in.time_bins, bins.data());
      stream.Reset();
      for (uint32_t t = 0; t < in.time_bins; ++t) {
        const auto t0 = std::chrono::steady_clock::now();
        Status st = stream.Push(bins.data() + size_t{t} * in.width(), in.width());
        const auto t1 = std::chrono::steady_clock::now();
        if (!st.ok()) return ReportError(st);
        if (r >= args.warmup) latencies.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      auto result = exec->RunBatch(batch_data.data(), shape, options);
      const auto t1 = std::chrono::steady_clock::now();
      if (!result.ok()) return ReportError(result.status());
      if (r >= args.warmup) latencies.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    bar.Update(r + 1);
  }
  bar.Finish();
  const Percentiles p = Summarize(latencies);
  auto counted = tools::CountSynapticOps(*exec, samples->data.data(), samples->batch_shape(samples->size()));
  if (!counted.ok()) return ReportError(counted.status());
  const tools::SynapticOps& ops = *counted;
  const char* unit = args.stream ? "us per time bin" : "ms per batch";
  nlohmann::json report = {
      {"model", exec->plan().model_name}, {"mode", args.stream ? "stream" : "batch"},
      {"batch", args.batch}, {"threads", args.threads}, {"runs", args.runs}, {"warmup", args.warmup},
      {"unit", unit},
      {"latency", {{"mean", p.mean}, {"min", p.min}, {"p50", p.p50}, {"p90", p.p90}, {"p99", p.p99}, {"max", p.max}}},
      {"synaptic_ops_per_sample", {{"event_driven", ops.event_driven}, {"dense", ops.dense}}}};
  if (!args.stream) report["ms_per_sample_p50"] = p.p50 / args.batch;
  std::printf("%s: %s, batch %d, %d thread(s), %d runs after %d warm-up\n", exec->plan().model_name.c_str(),
              args.stream ? "streaming" : "batch", args.batch, args.threads, args.runs, args.warmup);
  std::printf("latency (%s): mean %.4g  min %.4g  p50 %.4g  p90 %.4g  p99 %.4g  max %.4g\n", unit, p.mean,
              p.min, p.p50, p.p90, p.p99, p.max);
  if (!args.stream) std::printf("per sample (p50): %.4g ms\n", p.p50 / args.batch);
  std::printf("synaptic operations per sample: %.3g event-driven, %.3g dense\n", ops.event_driven, ops.dense);
  std::printf("spike rates:");
  for (const auto& [name, rate] : ops.spike_rates) {
    std::printf(" %s %.2f%%", name.c_str(), 100 * rate);
    report["spike_rates"][name] = rate;
  }
  std::printf("\n");
  if (!args.json_path.empty()) {
    if (Status s = WriteFileAtomically(args.json_path, JsonText(report) + "\n"); !s.ok()) return ReportError(s);
  }
  return 0;
}

}  // namespace

void AddBenchCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand("bench", "Time a plan: warm-up, then N timed runs; latency percentiles");
  cmd->add_option("model", args->model, "Plan file (.plan) or model file")->required();
  cmd->add_option("inputs", args->inputs,
                  "Spiking: a .npy sample or batch, or a directory of samples. Static: one .npy per model input "
                  "(none: seeded random frames)");
  cmd->add_option("--weights", args->weights, "Safetensors file replacing a model file's weights_file");
  cmd->add_option("--warmup", args->warmup, "Untimed runs first")->check(CLI::Range(0, 100000));
  cmd->add_option("-n,--runs", args->runs, "Timed runs")->check(CLI::Range(1, 1000000));
  cmd->add_option("-b,--batch", args->batch, "Samples per run")->check(CLI::Range(1, 100000));
  cmd->add_option("-j,--threads", args->threads, "Worker threads")->check(CLI::Range(1, 256));
  cmd->add_flag("--stream", args->stream, "Time single time bins through the streaming API instead");
  cmd->add_option("--json", args->json_path, "Write the figures as JSON to this file");
  cmd->callback([args, &exit_code] { exit_code = RunBench(*args); });
}

}  // namespace taxel::cli
