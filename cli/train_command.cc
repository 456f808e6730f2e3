#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/training_run.h"
#include "ir/model_import.h"
#include "train/init.h"

namespace taxel::cli {
namespace {

struct TrainArgs {
  std::string model;
  std::string data;
  std::string out;
  TrainCommonArgs common;
  bool restart = false;
};

int RunTrain(const TrainArgs& args) {
  auto data = LoadTrainingData(args.data);
  if (!data.ok()) return ReportError(data.status());
  auto model = LoadModelForTraining(args.model, args.common);
  if (!model.ok()) return ReportError(model.status());
  TrainingRun run;
  run.model = std::move(model).value();
  run.options = TrainOptionsFrom(args.common);
  run.out_dir = args.out.empty() ? "runs/" + std::filesystem::path(args.model).stem().string() + "-seed" +
                                       std::to_string(args.common.seed)
                                 : args.out;
  run.config = RunConfigJson(args.model, args.data, args.common);
  run.restart = args.restart;
  run.verbose = true;
  run.label = run.model.name;
  auto summary = RunTraining(run, *data);
  if (!summary.ok()) return ReportError(summary.status());
  std::printf("best test accuracy %.2f%% at epoch %u of %u; final %.2f%%; %.2f s per training epoch\n",
              100 * summary->best_accuracy, summary->best_epoch, summary->epochs, 100 * summary->final_accuracy,
              summary->mean_train_seconds);
  std::printf("wrote %s/{best,final}.pbtxt (+ .safetensors), metrics.csv, curves.svg\n", run.out_dir.c_str());
  return 0;
}

}  // namespace

Expected<ir::Model> LoadModelForTraining(const std::string& path, const TrainCommonArgs& args) {
  ir::ImportOptions options;
  options.architecture_only = !args.init_from_model;
  auto model = ir::ImportModelFile(path, options);
  if (!model.ok()) return model.status();
  if (!args.init_from_model) train::InitializeParameters(*model, args.seed);
  return model;
}

train::TrainOptions TrainOptionsFrom(const TrainCommonArgs& args) {
  train::TrainOptions options;
  options.epochs = args.epochs;
  options.batch_size = args.batch_size;
  options.learning_rate = args.learning_rate;
  options.lr_step_epochs = args.lr_step_epochs;
  options.lr_step_factor = args.lr_step_factor;
  options.seed = args.seed;
  options.shuffle = args.shuffle;
  options.network.threads = args.threads;
  return options;
}

std::string RunConfigJson(const std::string& model, const std::string& data, const TrainCommonArgs& args) {
  // Epochs are left out: a finished run can be extended with more.
  nlohmann::json config = {{"model", AbsolutePath(model)},
                           {"data", AbsolutePath(data)},
                           {"seed", args.seed},
                           {"batch_size", args.batch_size},
                           {"learning_rate", args.learning_rate},
                           {"lr_step_epochs", args.lr_step_epochs},
                           {"lr_step_factor", args.lr_step_factor},
                           {"shuffle", args.shuffle},
                           {"init_from_model", args.init_from_model}};
  return JsonText(config) + "\n";
}

void AddTrainOptions(CLI::App& cmd, TrainCommonArgs& args) {
  cmd.add_option("--epochs", args.epochs, "Epochs to train (a finished run given more continues)")
      ->check(CLI::Range(1u, 100000u));
  cmd.add_option("--seed", args.seed, "Seed of the initial weights (and of --shuffle)");
  cmd.add_option("--batch-size", args.batch_size, "Samples per optimizer step (the paper: 1)")
      ->check(CLI::Range(1u, 4096u));
  cmd.add_option("--lr", args.learning_rate, "Adam (AMSGrad) learning rate")->check(CLI::PositiveNumber);
  cmd.add_option("--lr-step", args.lr_step_epochs, "Scale the learning rate every this many epochs (0: never)");
  cmd.add_option("--lr-factor", args.lr_step_factor, "Factor of each learning-rate step")->check(CLI::Range(0.0, 1.0));
  cmd.add_flag("--shuffle", args.shuffle, "Shuffle the training samples every epoch (the reference keeps file order)");
  cmd.add_option("--threads", args.threads, "Threads for each training step (results do not depend on it)")
      ->check(CLI::Range(1u, 256u));
  cmd.add_flag("--init-from-model", args.init_from_model,
               "Start from the model's own weights instead of fresh ones drawn from --seed");
}

void AddTrainCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = app.add_subcommand("train", "Train a model's weights on EvTouch-style data (BPTT, MSE on rates, AMSGrad)");
  cmd->add_option("model", args->model, "Model file (.pbtxt); its architecture is trained")->required();
  cmd->add_option("--data", args->data, "Folder with train/ and test/ sample folders (an unpacked EvTouch zip)")
      ->required();
  cmd->add_option("-o,--out", args->out, "Output folder (default: runs/<model>-seed<S>); an unfinished run there resumes");
  AddTrainOptions(*cmd, args->common);
  cmd->add_flag("--restart", args->restart, "Start over even if the output folder holds a resumable state");
  cmd->callback([args, &exit_code] { exit_code = RunTrain(*args); });
}

}  // namespace taxel::cli
