// Training state files: never a crash, a NaN-to-integer cast or an allocation sized by the file;
// an accepted state holds at most the epochs the CLI allows, with one history row each.
#include <memory>
#include <string>

#include "fuzz/fuzz_target.h"
#include "ir/model_import.h"
#include "support/tensor_io.h"
#include "train/trainer.h"

namespace {

// The spiking seed model of the corpus, whose states the seeds are.
taxel::train::Trainer& SeedTrainer() {
  static std::unique_ptr<taxel::train::Trainer> trainer = [] {
    auto model = taxel::ir::ImportModelFile(TAXEL_FUZZ_SEED_MODEL);
    TAXEL_FUZZ_CHECK(model.ok(), "the seed model imports");
    auto created = taxel::train::Trainer::Create(*model, taxel::train::TrainOptions{});
    TAXEL_FUZZ_CHECK(created.ok(), "the seed model trains");
    return std::move(created).value();
  }();
  return *trainer;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  taxel::train::Trainer& trainer = SeedTrainer();
  auto file = taxel::SafetensorsFile::Parse(std::string(reinterpret_cast<const char*>(data), size), "fuzz_state.safetensors");
  if (!file.ok()) return 0;
  if (!trainer.LoadState(*file).ok()) return 0;
  TAXEL_FUZZ_CHECK(trainer.epochs_done() <= 100000, "epochs are bounded");
  TAXEL_FUZZ_CHECK(trainer.history().size() == trainer.epochs_done(), "one history row per epoch");
  return 0;
}
