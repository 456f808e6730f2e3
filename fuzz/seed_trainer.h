// The spiking seed model of the corpus (fuzz/corpus/model/spiking_tiny.pbtxt) as a trainer, made
// once: the training states and run folders the fuzzers feed in are that model's.
#pragma once

#include <memory>

#include "fuzz/fuzz_target.h"
#include "ir/model_import.h"
#include "train/trainer.h"

namespace taxel_fuzz {

inline taxel::train::Trainer& SeedTrainer() {
  static std::unique_ptr<taxel::train::Trainer> trainer = [] {
    auto model = taxel::ir::ImportModelFile(TAXEL_FUZZ_SEED_MODEL);
    TAXEL_FUZZ_CHECK(model.ok(), "the seed model imports");
    auto created = taxel::train::Trainer::Create(*model, taxel::train::TrainOptions{});
    TAXEL_FUZZ_CHECK(created.ok(), "the seed model trains");
    return std::move(created).value();
  }();
  return *trainer;
}

}  // namespace taxel_fuzz
