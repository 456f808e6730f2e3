// .safetensors parsing: never a crash or a recursion; every tensor an accepted file lists can be
// read (or is refused by dtype) with exactly its shape's elements.
#include <string>

#include "fuzz/fuzz_target.h"
#include "support/tensor_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto file = taxel::SafetensorsFile::Parse(std::string(reinterpret_cast<const char*>(data), size), "fuzz.safetensors");
  if (!file.ok()) return 0;
  for (const std::string& name : file->names()) {
    TAXEL_FUZZ_CHECK(file->contains(name), "listed names are contained");
    auto tensor = file->Get(name);
    if (!tensor.ok()) continue;  // a dtype that is not read as float
    uint64_t count = 1;
    for (int64_t d : tensor->shape) count *= static_cast<uint64_t>(d);
    TAXEL_FUZZ_CHECK(count == tensor->data.size(), "element count equals the product of the shape");
  }
  return 0;
}
