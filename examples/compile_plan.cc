// Compiles a model file into a plan file with the compiler library, as `taxel compile` does:
// what a build step of a robot project would run.
//
//   compile_plan model.pbtxt model.plan
#include <cstdio>

#include "compiler/pipeline.h"
#include "plan/plan_io.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s MODEL.pbtxt OUT.plan\n", argv[0]);
    return 2;
  }
  auto compiled = taxel::compiler::CompileModelFile(argv[1], taxel::compiler::CompileOptions{});
  if (!compiled.ok()) {
    std::fprintf(stderr, "error: %s\n", compiled.status().message().c_str());
    return 1;
  }
  if (taxel::Status s = taxel::plan::WritePlanFile(compiled->plan, argv[2]); !s.ok()) {
    std::fprintf(stderr, "error: %s\n", s.message().c_str());
    return 1;
  }
  std::printf("wrote %s: %zu steps, producer \"%s\"\n", argv[2], compiled->plan.steps.size(),
              compiled->plan.producer.c_str());
  return 0;
}
