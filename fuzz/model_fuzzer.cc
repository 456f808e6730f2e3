// Model text to compile to run: never a crash; whatever the compiler accepts gives a plan that
// passes the executor's check and does what every accepted plan does (run_accepted_plan.h).
#include <string>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "fuzz/fuzz_target.h"
#include "fuzz/run_accepted_plan.h"
#include "ir/model_import.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // External tensors resolve beside this path, where there is nothing: inline weights only.
  auto model = taxel::ir::ImportModelText(std::string(reinterpret_cast<const char*>(data), size),
                                          "/nonexistent/fuzz/model.pbtxt");
  if (!model.ok()) return 0;
  auto compiled = taxel::compiler::CompileModel(std::move(model).value(), taxel::compiler::CompileOptions{});
  if (!compiled.ok()) return 0;
  auto exec = taxel::executor::Executor::Create(std::move(compiled->plan), "fuzz.pbtxt");
  TAXEL_FUZZ_CHECK(exec.ok(), "the compiler's plans pass the executor's check");
  taxel_fuzz::RunAcceptedPlan(*exec);
  return 0;
}
