// `taxel bench` for static plans: a batch of frames through a preallocated session (batch up to
// 16, as a control loop would call it) or through RunStatic over threads (larger batches).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "cli/commands.h"
#include "support/tensor_io.h"

namespace taxel::cli {

int BenchStaticPlan(const executor::Executor& exec, const StaticBenchArgs& args) {
  const plan::Plan& plan = exec.plan();
  const uint32_t batch = static_cast<uint32_t>(args.batch);
  for (const plan::InputSpec& in : plan.inputs) {
    if (uint64_t{batch} * in.width() > (uint64_t{1} << 28)) {
      return ReportError(Status::Error("--batch: " + std::to_string(batch) + " frames of input '" + in.name +
                                       "' are over 2^28 values; time fewer at a time"));
    }
  }
  std::vector<std::vector<float>> data(plan.inputs.size());
  if (args.inputs.empty()) {
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (size_t k = 0; k < plan.inputs.size(); ++k) {
      data[k].resize(size_t{batch} * plan.inputs[k].width());
      for (float& v : data[k]) v = u(rng);
    }
  } else if (args.inputs.size() != plan.inputs.size()) {
    return ReportError(Status::Error("inputs: expected " + std::to_string(plan.inputs.size()) +
                                     " .npy files (one per model input) or none, found " +
                                     std::to_string(args.inputs.size())));
  } else {
    // The given frames, repeated to fill the batch.
    for (size_t k = 0; k < plan.inputs.size(); ++k) {
      auto t = ReadNpy(args.inputs[k]);
      if (!t.ok()) return ReportError(t.status());
      const size_t width = plan.inputs[k].width();
      if (t->data.empty() || t->data.size() % width != 0) {
        return ReportError(Status::Error(args.inputs[k] + ": expected frames of " + std::to_string(width) +
                                         " values for input '" + plan.inputs[k].name + "', found shape " +
                                         ShapeToString(t->shape)));
      }
      const size_t frames = t->data.size() / width;
      for (uint32_t b = 0; b < batch; ++b) {
        const float* f = t->data.data() + (b % frames) * width;
        data[k].insert(data[k].end(), f, f + width);
      }
    }
  }
  std::vector<executor::InputView> views;
  for (size_t k = 0; k < plan.inputs.size(); ++k) {
    std::vector<int64_t> shape = {static_cast<int64_t>(batch)};
    if (plan.inputs[k].taxels) shape.insert(shape.end(), {plan.inputs[k].taxels, plan.inputs[k].channels});
    else shape.push_back(plan.inputs[k].features);
    views.push_back({data[k].data(), shape});
  }
  if (auto checked = exec.CheckStaticInputs(views); !checked.ok()) return ReportError(checked.status());
  const bool session_mode = batch <= executor::Executor::kStaticBlock && args.threads == 1;
  auto session = exec.NewStaticSession(std::min(batch, executor::Executor::kStaticBlock));
  if (!session.ok()) return ReportError(session.status());
  std::vector<const float*> pointers;
  for (const auto& d : data) pointers.push_back(d.data());
  std::vector<float> scores(size_t{batch} * plan.num_outputs());
  executor::BatchOptions options;
  options.threads = args.threads;
  std::vector<double> ms;
  for (int r = 0; r < args.warmup + args.runs; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    if (session_mode) {
      session->RunUnchecked(pointers.data(), batch, scores.data());
    } else {
      auto result = exec.RunStatic(views, options);
      if (!result.ok()) return ReportError(result.status());
    }
    const auto t1 = std::chrono::steady_clock::now();
    if (r >= args.warmup) ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  auto at = [&](double q) { return ms[std::min(ms.size() - 1, static_cast<size_t>(q * (ms.size() - 1) + 0.5))]; };
  const double p50 = at(0.5);
  std::printf("%s: static, batch %u, %d thread(s), %s, %d runs after %d warm-up\n", plan.model_name.c_str(), batch,
              args.threads, session_mode ? "one session" : "RunStatic", args.runs, args.warmup);
  std::printf("latency (ms per batch): min %.4g  p50 %.4g  p90 %.4g  p99 %.4g  max %.4g\n", ms.front(), p50,
              at(0.9), at(0.99), ms.back());
  std::printf("per sample (p50): %.4g ms; session state %.1f KiB\n", p50 / batch, session->state_bytes() / 1024.0);
  if (!args.json_path.empty()) {
    const nlohmann::json report = {{"model", plan.model_name}, {"mode", "static"}, {"batch", batch},
                                   {"threads", args.threads}, {"runs", args.runs}, {"unit", "ms per batch"},
                                   {"latency", {{"min", ms.front()}, {"p50", p50}, {"p90", at(0.9)},
                                                {"p99", at(0.99)}, {"max", ms.back()}}},
                                   {"ms_per_sample_p50", p50 / batch},
                                   {"session_state_bytes", session->state_bytes()}};
    if (Status s = WriteFileAtomically(args.json_path, JsonText(report) + "\n"); !s.ok()) return ReportError(s);
  }
  return 0;
}

}  // namespace taxel::cli
