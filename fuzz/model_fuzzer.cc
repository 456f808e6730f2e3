// Model text to compile to run: never a crash; whatever the compiler accepts gives a plan that
// passes the executor's check and runs.
#include <string>
#include <vector>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "fuzz/fuzz_target.h"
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
  const taxel::plan::Plan& plan = exec->plan();
  if (plan.is_static) {
    std::vector<std::vector<float>> values;
    std::vector<taxel::executor::InputView> views;
    uint64_t total = 0;
    for (const taxel::plan::InputSpec& in : plan.inputs) total += in.width();
    if (total > (1u << 16)) return 0;
    for (const taxel::plan::InputSpec& in : plan.inputs) {
      values.emplace_back(in.width(), 0.25f);
      std::vector<int64_t> shape = {1};
      if (in.taxels != 0) shape.insert(shape.end(), {in.taxels, in.channels});
      else shape.push_back(in.features);
      views.push_back({values.back().data(), shape});
    }
    TAXEL_FUZZ_CHECK(exec->RunStatic(views).ok(), "a compiled static plan runs");
    return 0;
  }
  const taxel::plan::InputSpec& in = plan.inputs[0];
  if (uint64_t{in.width()} * in.time_bins > (1u << 16)) return 0;
  std::vector<float> sample(size_t{in.width()} * in.time_bins, 0.f);
  for (size_t i = 0; i < sample.size(); i += 2) sample[i] = 1.f;
  TAXEL_FUZZ_CHECK(exec->RunBatch(sample.data(), {in.taxels, in.channels, in.time_bins}).ok(), "a compiled plan runs");
  return 0;
}
