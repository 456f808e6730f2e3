// Byte-level helpers shared by the .npy (npy.cc) and .safetensors (safetensors.cc) readers and
// writers: little-endian encoding and decoding, checked element counts, message formatting.
// Internal to taxel_support; not part of the public API in support/tensor_io.h.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "support/status.h"
#include "support/tensor_io.h"

namespace taxel {
namespace internal {

// "name: message", the form of every error that names a file.
Status FileError(const std::string& name, const std::string& message);

// Byte-wise little-endian access, so the formats are read correctly on any host and from
// unaligned offsets.
uint64_t LoadLittleEndian(const char* p, int num_bytes);
void AppendLittleEndian(std::string* out, uint64_t value, int num_bytes);

template <class To, class From>
To BitCast(From from) {
  static_assert(sizeof(To) == sizeof(From), "BitCast needs equal sizes");
  To to;
  std::memcpy(&to, &from, sizeof(to));
  return to;
}

// Appends `values` as little-endian float32.
void AppendFloats(std::string* out, const std::vector<float>& values);

// "39*2*250", the form used when explaining a byte count.
std::string ShapeAsProduct(const std::vector<int64_t>& shape);

// Counts the elements of a shape read from a file. The count is checked against
// kMaxTensorElements before every multiplication, so hostile dimensions can neither overflow
// nor make the caller allocate.
Expected<int64_t> CheckedElementCount(const std::vector<int64_t>& shape);

// Checks that a tensor about to be written has a valid shape that matches its data size.
Status ValidateTensorForWriting(const FloatTensor& tensor);

// Decoders from one little-endian element to float; both formats share them.
using ElementDecoder = float (*)(const char*);

float DecodeF32(const char* p);
float DecodeF64(const char* p);

// The caller has checked that `count * element_size` bytes are available at `data`.
std::vector<float> DecodeElements(const char* data, int64_t count, int element_size,
                                  ElementDecoder decode);

}  // namespace internal
}  // namespace taxel
