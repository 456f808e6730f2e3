#include "cli/commands.h"
#include "training_runs/train_request.h"

namespace taxel::cli {
namespace {

int RunTrain(const runs::TrainRequest& args) {
  auto summary = runs::TrainModel(args);
  return summary.ok() ? 0 : ReportError(summary.status());
}

}  // namespace

void AddTrainOptions(CLI::App& cmd, runs::TrainSettings& args) {
  cmd.add_option("--epochs", args.epochs, "Epochs to train (a finished run given more continues)")
      ->check(CLI::Range(1u, 100000u));
  cmd.add_option("--seed", args.seed, "Seed of the initial weights (and of --shuffle)");
  cmd.add_option("--batch-size", args.batch_size, "Samples per optimizer step (default: 1 for spiking models, as the papers; 32 for static ones)")
      ->check(CLI::Range(1u, 4096u));
  cmd.add_option("--lr", args.learning_rate, "Adam (AMSGrad) learning rate")->check(CLI::PositiveNumber);
  cmd.add_option("--lr-step", args.lr_step_epochs, "Scale the learning rate every this many epochs (0: never)");
  cmd.add_option("--lr-factor", args.lr_step_factor, "Factor of each learning-rate step")->check(CLI::Range(0.0, 1.0));
  cmd.add_flag("--shuffle", args.shuffle, "Shuffle the training samples every epoch (the reference keeps file order)");
  cmd.add_option("--threads", args.threads, "Threads for each training step (results do not depend on it)")
      ->check(CLI::Range(1u, 256u));
  cmd.add_flag("--init-from-model", args.init_from_model,
               "Start from the model's own weights instead of fresh ones drawn from --seed");
  cmd.add_option("--validation", args.validation,
                 "Hold out part of the training split to choose the epoch: a fraction of each class (0.125: 2 of "
                 "16) or a file naming the samples, one per line (a run's validation.txt); static models hold "
                 "out whole trials");
  cmd.add_option("--validation-seed", args.validation_seed, "Seed of the stratified validation choice (not --seed's)");
  cmd.add_option("--lr-schedule", args.lr_schedule, "step (--lr-step, --lr-factor) or cosine (from --lr to 0 over --epochs)")
      ->check(CLI::IsMember({"step", "cosine"}));
  cmd.add_option("--weight-decay", args.weight_decay, "Decoupled weight decay of conv and linear weights (AdamW)")
      ->check(CLI::Range(0.0, 0.999));
  cmd.add_option("--surrogate-half-width", args.surrogate_half_width,
                 "Spikes pass gradient 1 where |v - threshold| < this (the reference: 0.5)")
      ->check(CLI::Range(0.01f, 100.f));
  cmd.add_option("--augment-shift", args.augment_shift, "Move each training sample by up to this many input bins")
      ->check(CLI::Range(0u, 100000u));
  cmd.add_option("--augment-jitter", args.augment_jitter, "Move each training spike by up to this many input bins")
      ->check(CLI::Range(0u, 100000u));
  cmd.add_option("--augment-taxel-dropout", args.augment_taxel_dropout,
                 "Silence each taxel of a training sample with this probability")
      ->check(CLI::Range(0.0, 0.999));
  cmd.add_option("--augment-polarity-flip", args.augment_polarity_flip,
                 "Move each training spike to the other polarity channel with this probability")
      ->check(CLI::Range(0.0, 0.999));
  cmd.add_option("--augment-mirror", args.augment_mirror,
                 "Mirror half of the training samples across the layout's x or y axis (the graph must be symmetric)")
      ->check(CLI::IsMember({"none", "x", "y"}));
  cmd.add_flag("--learn-lif", args.learn_lif,
               "Train each LIF layer's decay and threshold with the weights (PLIF-style; written into the model)");
}

void AddTrainCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<runs::TrainRequest>();
  CLI::App* cmd = app.add_subcommand("train", "Train a model's weights: spiking models on EvTouch-style data (BPTT, MSE on rates, "
                                         "AMSGrad), static models on a frames folder (BCE or MSE, Adam)");
  cmd->add_option("model", args->model, "Model file (.pbtxt); its architecture is trained")->required();
  cmd->add_option("--data", args->data, "Folder with train/ and test/: sample folders (an unpacked EvTouch zip) for spiking models, "
                  "frame files (taxel simulate's layout) for static models")
      ->required();
  cmd->add_option("-o,--out", args->out, "Output folder (default: runs/<model>-seed<S>); an unfinished run there resumes");
  AddTrainOptions(*cmd, args->common);
  cmd->add_flag("--restart", args->restart, "Start over even if the output folder holds a resumable state");
  cmd->add_option("--loss", args->loss, "Static models: bce (binary cross-entropy on the sigmoid outputs) or mse")
      ->check(CLI::IsMember({"bce", "mse"}));
  cmd->callback([args, cmd, &exit_code] {
    args->batch_size_given = cmd->count("--batch-size") > 0;
    exit_code = RunTrain(*args);
  });
}

}  // namespace taxel::cli
