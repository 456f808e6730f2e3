#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "compiler/pipeline.h"
#include "plan/plan_io.h"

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
};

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
  const std::string weights = args.weights.empty() ? "" : AbsolutePath(args.weights);
  auto compiled = compiler::CompileModelFile(args.model, options, weights);
  if (!compiled.ok()) return ReportError(compiled.status());
  for (const std::string& w : compiled->warnings) std::fprintf(stderr, "taxel: warning: %s\n", w.c_str());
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
  cmd->add_flag("-v,--verbose", args->verbose, "Print what every pass did, with the conv and propagation costs");
  cmd->callback([args, &exit_code] { exit_code = RunCompile(*args); });
}

}  // namespace taxel::cli
