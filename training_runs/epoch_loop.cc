#include "training_runs/epoch_loop.h"

#include <cstdio>
#include <filesystem>

#include "training_runs/progress.h"
#include "training_runs/run_folder.h"

namespace taxel::runs {

Expected<uint32_t> RunEpochLoop(EpochTrainer& trainer, const EpochLoopOptions& options) {
  auto resumed = OpenRunFolder(options.out_dir, options.config, options.restart,
                               [&](const std::string& state) { return trainer.LoadState(state); });
  if (!resumed.ok()) return resumed.status();
  if (options.on_open) TAXEL_RETURN_IF_ERROR(options.on_open());
  const uint32_t resumed_after = *resumed ? trainer.epochs_done() : 0;
  if (options.verbose && resumed_after > 0) {
    std::printf("%s: resuming after epoch %u of %u\n", options.label.c_str(), resumed_after, options.epochs);
  }
  const std::filesystem::path dir(options.out_dir);
  while (trainer.epochs_done() < options.epochs) {
    const uint32_t epoch = trainer.epochs_done() + 1;
    EpochProgress progress(options.label, epoch, options.epochs, options.train_samples, options.verbose);
    const EpochRecord record = trainer.RunEpoch(progress.callback());
    progress.Finish();
    // Checkpoints first and the state last: a run stopped in between redoes this epoch, which
    // is deterministic, and rewrites the same files.
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((dir / "metrics.csv").string(), record.metrics_csv));
    TAXEL_RETURN_IF_ERROR(WriteFileAtomically((dir / "curves.svg").string(), record.curves_svg));
    for (const std::string& stem : record.checkpoints) {
      TAXEL_RETURN_IF_ERROR(WriteCheckpoint(trainer.TrainedModel(), options.out_dir, stem, record.checkpoint_note));
    }
    TAXEL_RETURN_IF_ERROR(trainer.SaveState((dir / "state.safetensors").string()));
    if (options.verbose) {
      std::printf("%s\n", record.progress_line.c_str());
      std::fflush(stdout);
    }
    if (options.on_epoch) TAXEL_RETURN_IF_ERROR(options.on_epoch(record.row));
  }
  return resumed_after;
}

}  // namespace taxel::runs
