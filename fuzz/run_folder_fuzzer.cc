// A run folder as `taxel train` resumes it (run.json, state.safetensors) and a sweep folder as
// `taxel sweep status` and `collect` read it (sweep.json, each run's metrics.csv, failed.txt,
// summary.json): never a crash, a hang or an allocation sized by the files.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "fuzz/fuzz_folder.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/seed_trainer.h"
#include "ir/model_import.h"
#include "support/tensor_io.h"
#include "train/trainer.h"
#include "training_runs/run_folder.h"
#include "training_runs/sweep.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::filesystem::path dir;
  if (!taxel_fuzz::WriteFolder(data, size, dir)) return 0;
  // Resuming: the folder's own run.json as the run's identity, so that its state is loaded.
  if (auto config = taxel::ReadFileToString((dir / "run.json").string()); config.ok()) {
    taxel::train::Trainer& trainer = taxel_fuzz::SeedTrainer();
    auto resumed = taxel::runs::OpenRunFolder(dir.string(), *config, false,
                                              [&](const std::string& state) { return trainer.LoadState(state); });
    if (resumed.ok() && *resumed) {
      TAXEL_FUZZ_CHECK(trainer.history().size() == trainer.epochs_done(), "one history row per epoch");
    }
  }
  // The sweep's view, with the model and data it names replaced by the seed model and nothing.
  auto sweep = taxel::runs::ReadSweepFile(dir.string());
  if (!sweep.ok()) return 0;
  sweep->model = TAXEL_FUZZ_SEED_MODEL;
  sweep->data = (dir / "no_data").string();
  auto states = taxel::runs::SweepRunStates(*sweep);
  if (states.ok()) {
    for (const auto& state : *states) TAXEL_FUZZ_CHECK(!state.name.empty(), "every run has a folder name");
  }
  (void)taxel::runs::CollectSweep(*sweep);
  return 0;
}
