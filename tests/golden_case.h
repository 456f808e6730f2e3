// A golden reference case from ../shared/golden, compiled through a taxel model file.
#pragma once

#include <gtest/gtest.h>

#include <ostream>
#include <string>

#include "compiler/pipeline.h"
#include "executor/executor.h"
#include "support/tensor_io.h"
#include "tests/test_paths.h"

namespace taxel::testing {

struct GoldenCase {
  std::string name;        // directory under golden/
  std::string model_file;  // under models/
};

// gtest prints parameters with this (and not as raw bytes) in test names and messages.
inline void PrintTo(const GoldenCase& c, std::ostream* os) { *os << c.name; }

inline const GoldenCase kSgnetObjects{"sgnet_objects_mst_k3", "tactile_sgnet_objects.pbtxt"};
inline const GoldenCase kSgcnObjects{"sgcn_objects_mst_k3_w5s2_tdbn", "sgcn_objects.pbtxt"};

inline Expected<compiler::CompileResult> CompileGolden(const GoldenCase& c,
                                                       const compiler::CompileOptions& options = {}) {
  return compiler::CompileModelFile(ModelPath(c.model_file), options,
                                    GoldenDir(c.name) + "/weights.safetensors");
}

inline FloatTensor MustGet(const SafetensorsFile& file, const std::string& name) {
  auto t = file.Get(name);
  EXPECT_TRUE(t.ok()) << t.status().message();
  return t.ok() ? std::move(t).value() : FloatTensor{};
}

}  // namespace taxel::testing
