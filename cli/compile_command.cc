#include <cstdio>
#include <filesystem>
#include <optional>

#include "cli/commands.h"
#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "plan/plan_io.h"
#include "tools/calibration.h"

namespace taxel::cli {
namespace {

struct CompileArgs {
  std::string model;
  std::string output;
  std::string weights;
  std::string conv_order = "auto";
  double input_density = compiler::ConvCostModel{}.expected_input_density;
  bool no_fold = false;
  bool no_fuse = false;
  bool verbose = false;
  std::string propagation = "auto";
  std::string theta = "auto";
  bool no_fuse_epilogue = false;
  std::string precision = "f32";
  std::string calibrate;
  int threads = 1;
};

void PrintCalibration(const tools::CalibrationReport& r, const std::string& precision) {
  const char* measure = r.is_static ? "exact-match accuracy" : "accuracy";
  std::printf("calibration on %s (%zu samples): %s f32 %.2f%%, %s %.2f%%; predictions agree on %.2f%%; "
              "largest score difference %.3g\n",
              r.data.c_str(), r.samples, measure, 100.0 * r.reference_accuracy, precision.c_str(),
              100.0 * r.candidate_accuracy, 100.0 * r.agreement, r.max_score_difference);
}

int RunCompile(const CompileArgs& args) {
  // CLI11's range check lets NaN through (every comparison with it is false).
  if (!(args.input_density >= 0.0 && args.input_density <= 1.0)) {
    return ReportError(Status::Error("--input-density: expected a fraction in [0, 1], found " +
                                     std::to_string(args.input_density)));
  }
  compiler::CompileOptions options;
  options.fold_batch_norm = !args.no_fold;
  options.fuse_pool_into_conv = !args.no_fuse;
  options.cost_model.expected_input_density = args.input_density;
  if (args.conv_order == "hops-on-inputs") options.force_conv_order = ir::ConvOrder::kHopsOnInputs;
  if (args.conv_order == "hops-on-outputs") options.force_conv_order = ir::ConvOrder::kHopsOnOutputs;
  if (args.conv_order == "event-columns") options.force_conv_order = ir::ConvOrder::kEventColumns;
  if (args.propagation == "factored") options.force_propagation = ir::PropagationForm::kFactored;
  if (args.propagation == "sparse") options.force_propagation = ir::PropagationForm::kSparse;
  if (args.propagation == "dense") options.force_propagation = ir::PropagationForm::kDense;
  if (args.theta != "auto") options.force_theta_first = args.theta == "first";
  options.fuse_epilogue = !args.no_fuse_epilogue;
  options.keep_model_weights = false;  // only the plan is written: hold the weights once
  auto precision = compiler::ParsePrecisionChoice(args.precision);
  if (!precision.ok()) return ReportError(precision.status());
  const std::string weights = args.weights.empty() ? "" : AbsolutePath(args.weights);
  // The f32 plan first: calibration compares the requested precision against it.
  auto compiled = compiler::CompileModelFile(args.model, options, weights);
  if (!compiled.ok()) return ReportError(compiled.status());
  for (const std::string& w : compiled->warnings) std::fprintf(stderr, "taxel: warning: %s\n", w.c_str());
  std::optional<plan::Plan> f32_plan;
  if (!args.calibrate.empty()) f32_plan = compiled->plan;
  if (Status s = precision->all_f32() ? Status::Ok()
                                      : compiler::QuantizeWeights(compiled->plan, *precision, compiled->log);
      !s.ok()) {
    return ReportError(s.WithContext(args.model));
  }
  if (Status s = plan::CheckPlan(compiled->plan, args.model); !s.ok()) return ReportError(s);
  if (f32_plan) {
    auto reference = executor::Executor::Create(std::move(*f32_plan), args.model);
    if (!reference.ok()) return ReportError(reference.status());
    auto candidate = executor::Executor::Create(compiled->plan, args.model);
    if (!candidate.ok()) return ReportError(candidate.status());
    auto report = tools::Calibrate(*reference, *candidate, args.calibrate, args.threads);
    if (!report.ok()) return ReportError(report.status());
    PrintCalibration(*report, args.precision);
  }
  const std::string output = args.output.empty()
                                 ? std::filesystem::path(args.model).replace_extension(".plan").string()
                                 : args.output;
  if (Status s = plan::WritePlanFile(compiled->plan, output); !s.ok()) return ReportError(s);
  if (args.verbose) {
    for (const std::string& line : compiled->log) std::printf("  %s\n", line.c_str());
  }
  std::printf("wrote %s (%zu steps)\n", output.c_str(), compiled->plan.steps.size());
  return 0;
}

}  // namespace

void AddCompileCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<CompileArgs>();
  CLI::App* cmd = app.add_subcommand("compile", "Validate a model file and compile it into a plan");
  cmd->add_option("model", args->model, "Model file (.pbtxt text format or .pb binary)")->required();
  cmd->add_option("-o,--output", args->output, "Plan file to write (default: the model's name with .plan)");
  cmd->add_option("--weights", args->weights, "Safetensors file replacing the model's weights_file");
  cmd->add_option("--conv-order", args->conv_order, "TAGConv evaluation order")
      ->check(CLI::IsMember({"auto", "hops-on-inputs", "hops-on-outputs", "event-columns"}));
  cmd->add_option("--input-density", args->input_density,
                  "Expected fraction of input bins with an event, for the conv cost model")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--no-fold-batch-norm", args->no_fold, "Keep batch norm as its own step");
  cmd->add_flag("--no-fuse-pool", args->no_fuse, "Keep temporal max-pool as its own step");
  cmd->add_option("--propagation", args->propagation,
                  "Static graph convs: form of the operator G (factored: two sparse incidence products)")
      ->check(CLI::IsMember({"auto", "factored", "sparse", "dense"}));
  cmd->add_option("--theta", args->theta, "Static graph convs: apply Theta before or after propagating")
      ->check(CLI::IsMember({"auto", "first", "after"}));
  cmd->add_flag("--no-fuse-epilogue", args->no_fuse_epilogue,
                "Keep ReLU, sigmoid and feature max-pool as their own steps");
  cmd->add_option("--precision", args->precision,
                  "Weights of linear and fully connected layers: f32, bf16 or int8 (per-output scales), "
                  "then LAYER=PRECISION overrides, e.g. int8,fc3=f32");
  cmd->add_option("--calibrate", args->calibrate,
                  "Labelled data (EvTouch samples or a frames split; a folder with test/ reads test/): print "
                  "each plan's accuracy and how often it agrees with the f32 plan, before writing");
  cmd->add_option("--threads", args->threads, "Threads for --calibrate")->check(CLI::Range(1, 256));
  cmd->add_flag("-v,--verbose", args->verbose, "Print what every pass did, with the conv and propagation costs");
  cmd->callback([args, &exit_code] { exit_code = RunCompile(*args); });
}

}  // namespace taxel::cli
