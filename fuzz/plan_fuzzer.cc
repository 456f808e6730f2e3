// Plan files: read, check, then run what passes (run_accepted_plan.h). Never a crash.
#include <string>

#include "executor/executor.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/run_accepted_plan.h"
#include "plan/plan_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto plan = taxel::plan::DeserializePlan(std::string(reinterpret_cast<const char*>(data), size), "fuzz.plan");
  if (!plan.ok()) return 0;
  auto exec = taxel::executor::Executor::Create(std::move(plan).value(), "fuzz.plan");
  if (!exec.ok()) return 0;
  taxel_fuzz::RunAcceptedPlan(*exec);
  return 0;
}
