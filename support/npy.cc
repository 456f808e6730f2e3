// NumPy .npy reading and writing (ReadNpy, ParseNpy, WriteNpy in support/tensor_io.h).
#include "support/tensor_io.h"

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "support/tensor_bytes.h"

namespace taxel {

using internal::AppendFloats;
using internal::AppendLittleEndian;
using internal::CheckedElementCount;
using internal::DecodeElements;
using internal::DecodeF32;
using internal::DecodeF64;
using internal::ElementDecoder;
using internal::LoadLittleEndian;
using internal::ShapeAsProduct;
using internal::ValidateTensorForWriting;

namespace {

// ---------------------------------------------------------------------------------------------
// .npy

// Decoders only .npy needs; DecodeF32 and DecodeF64 are shared (support/tensor_bytes.h).
float DecodeU8(const char* p) { return static_cast<float>(static_cast<unsigned char>(*p)); }
float DecodeBool(const char* p) { return *p != 0 ? 1.0f : 0.0f; }
float DecodeI32(const char* p) {
  return static_cast<float>(static_cast<int32_t>(static_cast<uint32_t>(LoadLittleEndian(p, 4))));
}
float DecodeI64(const char* p) {
  return static_cast<float>(static_cast<int64_t>(LoadLittleEndian(p, 8)));
}

constexpr char kNpyMagic[] = "\x93NUMPY";
constexpr size_t kNpyMagicLength = 6;

struct NpyDtype {
  const char* descr;
  const char* name;
  int size;
  ElementDecoder decode;
};

constexpr NpyDtype kNpyDtypes[] = {
    {"<f4", "float32", 4, DecodeF32}, {"<f8", "float64", 8, DecodeF64},
    {"|u1", "uint8", 1, DecodeU8},    {"|b1", "bool", 1, DecodeBool},
    {"<i4", "int32", 4, DecodeI32},   {"<i8", "int64", 8, DecodeI64},
};

std::string SupportedNpyDtypes() {
  std::string text;
  for (const NpyDtype& dtype : kNpyDtypes) {
    if (!text.empty()) text += ", ";
    text += dtype.descr;
  }
  return text;
}

Expected<const NpyDtype*> LookUpNpyDtype(const std::string& descr) {
  for (const NpyDtype& dtype : kNpyDtypes) {
    if (descr == dtype.descr) return &dtype;
  }
  if (!descr.empty() && descr[0] == '>') {
    return Status::Error("dtype '" + descr + "' is big-endian; only little-endian is supported (" +
                         SupportedNpyDtypes() + ")");
  }
  return Status::Error("unsupported dtype '" + descr + "' (supported: " + SupportedNpyDtypes() +
                       ")");
}

struct NpyHeader {
  std::string descr;
  bool fortran_order = false;
  std::vector<int64_t> shape;
};

// Parses the Python dict literal numpy writes, e.g.
//   {'descr': '<f4', 'fortran_order': False, 'shape': (4, 39, 2, 250), }
// Only the three keys numpy defines are accepted (numpy itself rejects others), so each value
// is parsed according to its key instead of by a general Python literal parser.
class NpyHeaderParser {
 public:
  explicit NpyHeaderParser(std::string_view text) : text_(text) {}

  Expected<NpyHeader> Parse() {
    NpyHeader header;
    bool seen_descr = false, seen_fortran = false, seen_shape = false;
    SkipSpace();
    if (!Consume('{')) return Fail("'{'");
    SkipSpace();
    while (!Consume('}')) {
      std::string key;
      TAXEL_RETURN_IF_ERROR(ParseString(&key));
      SkipSpace();
      if (!Consume(':')) return Fail("':' after key '" + key + "'");
      SkipSpace();
      if (key == "descr") {
        if (seen_descr) return Status::Error("header has the key 'descr' twice");
        TAXEL_RETURN_IF_ERROR(ParseString(&header.descr));
        seen_descr = true;
      } else if (key == "fortran_order") {
        if (seen_fortran) return Status::Error("header has the key 'fortran_order' twice");
        TAXEL_RETURN_IF_ERROR(ParseBool(&header.fortran_order));
        seen_fortran = true;
      } else if (key == "shape") {
        if (seen_shape) return Status::Error("header has the key 'shape' twice");
        TAXEL_RETURN_IF_ERROR(ParseShape(&header.shape));
        seen_shape = true;
      } else {
        return Status::Error("header has unexpected key '" + key +
                             "' (expected descr, fortran_order, shape)");
      }
      SkipSpace();
      if (Consume(',')) {
        SkipSpace();
      } else if (Peek() != '}') {
        return Fail("',' or '}'");
      }
    }
    SkipSpace();
    if (pos_ != text_.size()) return Fail("end of header after '}'");
    if (!seen_descr) return Status::Error("header has no 'descr' key");
    if (!seen_fortran) return Status::Error("header has no 'fortran_order' key");
    if (!seen_shape) return Status::Error("header has no 'shape' key");
    return header;
  }

 private:
  char Peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }

  bool Consume(char c) {
    if (pos_ >= text_.size() || text_[pos_] != c) return false;
    ++pos_;
    return true;
  }

  bool ConsumeWord(std::string_view word) {
    if (text_.substr(pos_, word.size()) != word) return false;
    pos_ += word.size();
    return true;
  }

  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }

  Status Fail(const std::string& expected) const {
    std::string found =
        pos_ < text_.size() ? "'" + std::string(1, text_[pos_]) + "'" : "end of header";
    return Status::Error("malformed header: expected " + expected + " at byte " +
                         std::to_string(pos_) + ", found " + found + " in \"" +
                         std::string(text_.substr(0, 100)) + "\"");
  }

  Status ParseString(std::string* out) {
    const char quote = Peek();
    if (quote != '\'' && quote != '"') return Fail("a quoted string");
    const size_t close = text_.find(quote, pos_ + 1);
    if (close == std::string_view::npos) return Fail("a closing quote");
    *out = std::string(text_.substr(pos_ + 1, close - pos_ - 1));
    pos_ = close + 1;
    return Status::Ok();
  }

  Status ParseBool(bool* out) {
    if (ConsumeWord("True")) {
      *out = true;
    } else if (ConsumeWord("False")) {
      *out = false;
    } else {
      return Fail("True or False");
    }
    return Status::Ok();
  }

  Status ParseDimension(int64_t* out) {
    if (Peek() < '0' || Peek() > '9') return Fail("a non-negative integer dimension");
    int64_t value = 0;
    while (Peek() >= '0' && Peek() <= '9') {
      const int digit = Peek() - '0';
      if (value > (std::numeric_limits<int64_t>::max() - digit) / 10) {
        return Status::Error("header has a shape dimension that does not fit in 64 bits");
      }
      value = value * 10 + digit;
      ++pos_;
    }
    Consume('L');  // Python 2 numpy wrote long integers as "3L".
    *out = value;
    return Status::Ok();
  }

  Status ParseShape(std::vector<int64_t>* out) {
    if (!Consume('(')) return Fail("'(' starting the shape tuple");
    SkipSpace();
    while (!Consume(')')) {
      if (out->size() == kMaxTensorRank) {
        return Status::Error("header has a shape of more than " + std::to_string(kMaxTensorRank) + " dimensions");
      }
      int64_t dim = 0;
      TAXEL_RETURN_IF_ERROR(ParseDimension(&dim));
      out->push_back(dim);
      SkipSpace();
      if (Consume(',')) {
        SkipSpace();
      } else if (Peek() != ')') {
        return Fail("',' or ')' in the shape tuple");
      }
    }
    return Status::Ok();
  }

  std::string_view text_;
  size_t pos_ = 0;
};

// Where the header text and the data are inside an .npy file.
struct NpyLayout {
  std::string_view header_text;
  size_t data_offset = 0;
};

Expected<NpyLayout> ParseNpyPrefix(std::string_view bytes) {
  if (bytes.size() < kNpyMagicLength || bytes.substr(0, kNpyMagicLength) != kNpyMagic) {
    return Status::Error("not an .npy file: missing the \\x93NUMPY magic at the start");
  }
  if (bytes.size() < kNpyMagicLength + 2) {
    return Status::Error("truncated: file is " + std::to_string(bytes.size()) +
                         " bytes, ends before the version");
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  const int minor = static_cast<unsigned char>(bytes[7]);
  if ((major != 1 && major != 2 && major != 3) || minor != 0) {
    return Status::Error("unsupported .npy version " + std::to_string(major) + "." +
                         std::to_string(minor) + " (expected 1.0, 2.0 or 3.0)");
  }
  const size_t length_bytes = major == 1 ? 2 : 4;
  const size_t header_start = kNpyMagicLength + 2 + length_bytes;
  if (bytes.size() < header_start) {
    return Status::Error("truncated: file is " + std::to_string(bytes.size()) +
                         " bytes, ends before the header length");
  }
  const uint64_t header_length = LoadLittleEndian(bytes.data() + 8, static_cast<int>(length_bytes));
  if (header_length > bytes.size() - header_start) {
    return Status::Error("truncated: header length is " + std::to_string(header_length) +
                         " bytes but only " + std::to_string(bytes.size() - header_start) +
                         " bytes follow the " + std::to_string(header_start) + "-byte prefix");
  }
  NpyLayout layout;
  layout.header_text = bytes.substr(header_start, header_length);
  layout.data_offset = header_start + header_length;
  return layout;
}

Expected<FloatTensor> ParseNpyUnnamed(std::string_view bytes) {
  TAXEL_ASSIGN_OR_RETURN(NpyLayout layout, ParseNpyPrefix(bytes));
  TAXEL_ASSIGN_OR_RETURN(NpyHeader header, NpyHeaderParser(layout.header_text).Parse());
  TAXEL_ASSIGN_OR_RETURN(const NpyDtype* dtype, LookUpNpyDtype(header.descr));
  if (header.fortran_order) {
    return Status::Error("fortran_order is True; only C-order arrays are supported");
  }
  TAXEL_ASSIGN_OR_RETURN(int64_t count, CheckedElementCount(header.shape));

  // count <= 2^31 and size <= 8, so this cannot overflow.
  const uint64_t expected_bytes = static_cast<uint64_t>(count) * dtype->size;
  const uint64_t actual_bytes = bytes.size() - layout.data_offset;
  if (expected_bytes != actual_bytes) {
    return Status::Error("header says " + ShapeAsProduct(header.shape) + " " + dtype->name + " = " +
                         std::to_string(expected_bytes) + " bytes of data, file has " +
                         std::to_string(actual_bytes) + " after the " +
                         std::to_string(layout.data_offset) + "-byte header (" +
                         (actual_bytes < expected_bytes ? "truncated" : "trailing bytes") + ")");
  }
  FloatTensor tensor;
  tensor.shape = std::move(header.shape);
  tensor.data =
      DecodeElements(bytes.data() + layout.data_offset, count, dtype->size, dtype->decode);
  return tensor;
}

std::string NpyShapeTuple(const std::vector<int64_t>& shape) {
  std::string text = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += ", ";
    text += std::to_string(shape[i]);
  }
  if (shape.size() == 1) text += ",";  // Python's one-element tuple
  return text + ")";
}

Expected<std::string> EncodeNpy(const FloatTensor& tensor) {
  TAXEL_RETURN_IF_ERROR(ValidateTensorForWriting(tensor));
  std::string header =
      "{'descr': '<f4', 'fortran_order': False, 'shape': " + NpyShapeTuple(tensor.shape) + ", }";
  // Same padding rule as numpy: the data starts on a 64-byte boundary and the header ends in
  // '\n'.
  constexpr size_t kPrefixLength = kNpyMagicLength + 2 + 2;
  constexpr size_t kAlignment = 64;
  const size_t padding = kAlignment - (kPrefixLength + header.size() + 1) % kAlignment;
  header.append(padding, ' ');
  header.push_back('\n');
  if (header.size() > std::numeric_limits<uint16_t>::max()) {
    return Status::Error("shape " + ShapeToString(tensor.shape) +
                         " makes the .npy 1.0 header longer than 65535 bytes");
  }

  std::string bytes(kNpyMagic, kNpyMagicLength);
  bytes.push_back('\x01');
  bytes.push_back('\x00');
  AppendLittleEndian(&bytes, header.size(), 2);
  bytes += header;
  AppendFloats(&bytes, tensor.data);
  return bytes;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API.

Expected<FloatTensor> ParseNpy(std::string_view bytes, const std::string& name_for_errors) {
  Expected<FloatTensor> tensor = ParseNpyUnnamed(bytes);
  if (!tensor.ok()) return tensor.status().WithContext(name_for_errors);
  return tensor;
}

Expected<FloatTensor> ReadNpy(const std::string& path) {
  TAXEL_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  return ParseNpy(bytes, path);
}

Status WriteNpy(const std::string& path, const FloatTensor& tensor) {
  Expected<std::string> bytes = EncodeNpy(tensor);
  if (!bytes.ok()) return bytes.status().WithContext(path);
  return WriteFileAtomically(path, *bytes);
}

}  // namespace taxel
