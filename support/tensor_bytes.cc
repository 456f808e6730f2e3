#include "support/tensor_bytes.h"

#include <algorithm>

#include <limits>

namespace taxel {
namespace internal {

Status FileError(const std::string& name, const std::string& message) {
  return Status::Error(name + ": " + message);
}

uint64_t LoadLittleEndian(const char* p, int num_bytes) {
  uint64_t value = 0;
  for (int i = num_bytes - 1; i >= 0; --i) value = (value << 8) | static_cast<unsigned char>(p[i]);
  return value;
}

void AppendLittleEndian(std::string* out, uint64_t value, int num_bytes) {
  for (int i = 0; i < num_bytes; ++i) out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

void AppendFloats(std::string* out, const std::vector<float>& values) {
  out->reserve(out->size() + values.size() * 4);
  for (float v : values) AppendLittleEndian(out, BitCast<uint32_t>(v), 4);
}

std::string ShapeAsProduct(const std::vector<int64_t>& shape) {
  if (shape.empty()) return "scalar";
  std::string text;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += "*";
    text += std::to_string(shape[i]);
  }
  return text;
}

Expected<int64_t> CheckedElementCount(const std::vector<int64_t>& shape) {
  if (shape.size() > kMaxTensorRank) {
    return Status::Error("shape has " + std::to_string(shape.size()) + " dimensions, more than the limit of " +
                         std::to_string(kMaxTensorRank));
  }
  for (int64_t dim : shape) {
    if (dim < 0) {
      return Status::Error("shape " + ShapeToString(shape) + " has a negative dimension");
    }
  }
  // The extent counts a zero dimension as one: [0, 10^15] holds no element, but whoever reads it
  // would still loop over 10^15 "samples". Both the extent and the count are bounded.
  int64_t extent = 1;
  const bool empty = std::find(shape.begin(), shape.end(), int64_t{0}) != shape.end();
  for (int64_t dim : shape) {
    const int64_t factor = std::max<int64_t>(dim, 1);
    if (factor > kMaxTensorElements / extent) {
      return Status::Error("shape " + ShapeToString(shape) + " has more than " +
                           std::to_string(kMaxTensorElements) + " elements (the limit)" +
                           (empty ? ", counting each zero dimension as 1" : ""));
    }
    extent *= factor;
  }
  return empty ? int64_t{0} : extent;
}

Status ValidateTensorForWriting(const FloatTensor& tensor) {
  TAXEL_ASSIGN_OR_RETURN(int64_t count, CheckedElementCount(tensor.shape));
  if (static_cast<uint64_t>(count) != tensor.data.size()) {
    return Status::Error("shape " + ShapeToString(tensor.shape) + " has " + std::to_string(count) +
                         " elements but data has " + std::to_string(tensor.data.size()));
  }
  return Status::Ok();
}

float DecodeF32(const char* p) {
  return BitCast<float>(static_cast<uint32_t>(LoadLittleEndian(p, 4)));
}
float DecodeF64(const char* p) {
  return static_cast<float>(BitCast<double>(LoadLittleEndian(p, 8)));
}

std::vector<float> DecodeElements(const char* data, int64_t count, int element_size,
                                  ElementDecoder decode) {
  std::vector<float> values(static_cast<size_t>(count));
  for (int64_t i = 0; i < count; ++i) values[i] = decode(data + i * element_size);
  return values;
}

}  // namespace internal

// ---------------------------------------------------------------------------------------------
// Public API.

int64_t FloatTensor::num_elements() const {
  // Saturates instead of overflowing; anything that large is rejected by the size checks.
  int64_t count = 1;
  for (int64_t dim : shape) {
    if (__builtin_mul_overflow(count, dim, &count)) return std::numeric_limits<int64_t>::max();
  }
  return count;
}

std::string ShapeToString(const std::vector<int64_t>& shape) {
  std::string text = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += ", ";
    text += std::to_string(shape[i]);
  }
  return text + "]";
}

}  // namespace taxel
