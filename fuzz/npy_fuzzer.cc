// .npy parsing: never a crash; an accepted array has exactly the elements its shape says.
#include <string_view>

#include "fuzz/fuzz_target.h"
#include "support/tensor_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto tensor = taxel::ParseNpy(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.npy");
  if (!tensor.ok()) {
    TAXEL_FUZZ_CHECK(tensor.status().message().rfind("fuzz.npy: ", 0) == 0, "errors name the file");
    return 0;
  }
  uint64_t count = 1;
  for (int64_t d : tensor->shape) {
    TAXEL_FUZZ_CHECK(d >= 0, "dimensions are non-negative");
    count *= static_cast<uint64_t>(d);
  }
  TAXEL_FUZZ_CHECK(count == tensor->data.size(), "element count equals the product of the shape");
  TAXEL_FUZZ_CHECK(tensor->shape.size() <= taxel::kMaxTensorRank, "rank is bounded");
  return 0;
}
