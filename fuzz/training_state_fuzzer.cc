// Training state files: never a crash, a NaN-to-integer cast or an allocation sized by the file;
// an accepted state holds at most the epochs the CLI allows, with one history row each.
#include <memory>
#include <string>

#include "fuzz/fuzz_target.h"
#include "fuzz/seed_trainer.h"
#include "ir/model_import.h"
#include "support/tensor_io.h"
#include "train/trainer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  taxel::train::Trainer& trainer = taxel_fuzz::SeedTrainer();
  auto file = taxel::SafetensorsFile::Parse(std::string(reinterpret_cast<const char*>(data), size), "fuzz_state.safetensors");
  if (!file.ok()) return 0;
  if (!trainer.LoadState(*file).ok()) return 0;
  TAXEL_FUZZ_CHECK(trainer.epochs_done() <= 100000, "epochs are bounded");
  TAXEL_FUZZ_CHECK(trainer.history().size() == trainer.epochs_done(), "one history row per epoch");
  return 0;
}
