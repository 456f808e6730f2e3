#include "support/tensor_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <system_error>

namespace taxel {
namespace {

// ---------------------------------------------------------------------------------------------
// Small shared helpers.

Status FileError(const std::string& name, const std::string& message) {
  return Status::Error(name + ": " + message);
}

std::string ErrnoText(int error) {
  return std::error_code(error, std::generic_category()).message();
}

// Byte-wise little-endian access, so the formats are read correctly on any host and from
// unaligned offsets.
uint64_t LoadLittleEndian(const char* p, int num_bytes) {
  uint64_t value = 0;
  for (int i = num_bytes - 1; i >= 0; --i) value = (value << 8) | static_cast<unsigned char>(p[i]);
  return value;
}

void AppendLittleEndian(std::string* out, uint64_t value, int num_bytes) {
  for (int i = 0; i < num_bytes; ++i) out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

template <class To, class From>
To BitCast(From from) {
  static_assert(sizeof(To) == sizeof(From), "BitCast needs equal sizes");
  To to;
  std::memcpy(&to, &from, sizeof(to));
  return to;
}

void AppendFloats(std::string* out, const std::vector<float>& values) {
  out->reserve(out->size() + values.size() * 4);
  for (float v : values) AppendLittleEndian(out, BitCast<uint32_t>(v), 4);
}


// "39*2*250", the form used when explaining a byte count.
std::string ShapeAsProduct(const std::vector<int64_t>& shape) {
  if (shape.empty()) return "scalar";
  std::string text;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += "*";
    text += std::to_string(shape[i]);
  }
  return text;
}

// Counts the elements of a shape read from a file. The count is checked against
// kMaxTensorElements before every multiplication, so hostile dimensions can neither overflow
// nor make the caller allocate.
Expected<int64_t> CheckedElementCount(const std::vector<int64_t>& shape) {
  for (int64_t dim : shape) {
    if (dim < 0) {
      return Status::Error("shape " + ShapeToString(shape) + " has a negative dimension");
    }
  }
  for (int64_t dim : shape) {
    if (dim == 0) return int64_t{0};
  }
  int64_t count = 1;
  for (int64_t dim : shape) {
    if (dim > kMaxTensorElements / count) {
      return Status::Error("shape " + ShapeToString(shape) + " has more than " +
                           std::to_string(kMaxTensorElements) + " elements (the limit)");
    }
    count *= dim;
  }
  return count;
}

Status ValidateTensorForWriting(const FloatTensor& tensor) {
  TAXEL_ASSIGN_OR_RETURN(int64_t count, CheckedElementCount(tensor.shape));
  if (static_cast<uint64_t>(count) != tensor.data.size()) {
    return Status::Error("shape " + ShapeToString(tensor.shape) + " has " + std::to_string(count) +
                         " elements but data has " + std::to_string(tensor.data.size()));
  }
  return Status::Ok();
}

// Decoders from one little-endian element to float; both formats share them.
using ElementDecoder = float (*)(const char*);

float DecodeF32(const char* p) {
  return BitCast<float>(static_cast<uint32_t>(LoadLittleEndian(p, 4)));
}
float DecodeF64(const char* p) {
  return static_cast<float>(BitCast<double>(LoadLittleEndian(p, 8)));
}
float DecodeU8(const char* p) { return static_cast<float>(static_cast<unsigned char>(*p)); }
float DecodeBool(const char* p) { return *p != 0 ? 1.0f : 0.0f; }
float DecodeI32(const char* p) {
  return static_cast<float>(static_cast<int32_t>(static_cast<uint32_t>(LoadLittleEndian(p, 4))));
}
float DecodeI64(const char* p) {
  return static_cast<float>(static_cast<int64_t>(LoadLittleEndian(p, 8)));
}
float DecodeBF16(const char* p) {
  return BitCast<float>(static_cast<uint32_t>(LoadLittleEndian(p, 2) << 16));
}
float DecodeF16(const char* p) {
  const auto bits = static_cast<uint32_t>(LoadLittleEndian(p, 2));
  const uint32_t exponent = (bits >> 10) & 0x1f;
  const uint32_t mantissa = bits & 0x3ff;
  float magnitude;
  if (exponent == 0) {
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);  // zero or subnormal
  } else if (exponent == 31) {
    magnitude = mantissa != 0 ? std::numeric_limits<float>::quiet_NaN()
                              : std::numeric_limits<float>::infinity();
  } else {
    magnitude = std::ldexp(static_cast<float>(mantissa | 0x400), static_cast<int>(exponent) - 25);
  }
  return (bits & 0x8000) != 0 ? -magnitude : magnitude;
}

// The caller has checked that `count * element_size` bytes are available at `data`.
std::vector<float> DecodeElements(const char* data, int64_t count, int element_size,
                                  ElementDecoder decode) {
  std::vector<float> values(static_cast<size_t>(count));
  for (int64_t i = 0; i < count; ++i) values[i] = decode(data + i * element_size);
  return values;
}

// ---------------------------------------------------------------------------------------------
// .npy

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
        TAXEL_RETURN_IF_ERROR(ParseString(&header.descr));
        seen_descr = true;
      } else if (key == "fortran_order") {
        TAXEL_RETURN_IF_ERROR(ParseBool(&header.fortran_order));
        seen_fortran = true;
      } else if (key == "shape") {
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

// ---------------------------------------------------------------------------------------------
// .safetensors

constexpr uint64_t kMaxSafetensorsHeaderBytes = uint64_t{100} << 20;
constexpr const char* kMetadataKey = "__metadata__";

struct SafetensorsDtype {
  const char* name;
  int size;
  ElementDecoder decode;  // nullptr: recognised (so the file opens) but Get() refuses it
};

constexpr SafetensorsDtype kSafetensorsDtypes[] = {
    {"F32", 4, DecodeF32},   {"F64", 8, DecodeF64},   {"F16", 2, DecodeF16},
    {"BF16", 2, DecodeBF16}, {"BOOL", 1, nullptr},    {"U8", 1, nullptr},
    {"I8", 1, nullptr},      {"I16", 2, nullptr},     {"U16", 2, nullptr},
    {"I32", 4, nullptr},     {"U32", 4, nullptr},     {"I64", 8, nullptr},
    {"U64", 8, nullptr},     {"F8_E4M3", 1, nullptr}, {"F8_E5M2", 1, nullptr},
};

const SafetensorsDtype* LookUpSafetensorsDtype(const std::string& name) {
  for (const SafetensorsDtype& dtype : kSafetensorsDtypes) {
    if (name == dtype.name) return &dtype;
  }
  return nullptr;
}

// Mirrors SafetensorsFile::Entry, which is private to the class.
struct SafetensorsEntry {
  const SafetensorsDtype* dtype = nullptr;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;
};

// Type checks before every access: nlohmann's accessors throw (or abort, without exceptions)
// on a type mismatch, and a hostile header must only ever produce a Status.
Expected<uint64_t> JsonToUnsigned(const nlohmann::json& value, const std::string& what) {
  if (!value.is_number_unsigned()) {
    return Status::Error(what + " must be a non-negative integer, found " + value.dump());
  }
  return value.get<uint64_t>();
}

Expected<std::vector<int64_t>> ParseSafetensorsShape(const nlohmann::json& entry) {
  const auto it = entry.find("shape");
  if (it == entry.end() || !it->is_array()) {
    return Status::Error("'shape' is missing or not an array");
  }
  std::vector<int64_t> shape;
  for (const nlohmann::json& dim : *it) {
    TAXEL_ASSIGN_OR_RETURN(uint64_t value, JsonToUnsigned(dim, "shape dimension"));
    if (value > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      return Status::Error("shape dimension " + std::to_string(value) + " does not fit in 64 bits");
    }
    shape.push_back(static_cast<int64_t>(value));
  }
  return shape;
}

Expected<SafetensorsEntry> ParseSafetensorsEntry(const nlohmann::json& entry, uint64_t data_size) {
  if (!entry.is_object()) return Status::Error("entry is not a JSON object");
  SafetensorsEntry parsed;

  const auto dtype = entry.find("dtype");
  if (dtype == entry.end() || !dtype->is_string()) {
    return Status::Error("'dtype' is missing or not a string");
  }
  parsed.dtype = LookUpSafetensorsDtype(dtype->get<std::string>());
  if (parsed.dtype == nullptr) {
    return Status::Error("unknown dtype '" + dtype->get<std::string>() + "'");
  }

  TAXEL_ASSIGN_OR_RETURN(parsed.shape, ParseSafetensorsShape(entry));
  TAXEL_ASSIGN_OR_RETURN(int64_t count, CheckedElementCount(parsed.shape));

  const auto offsets = entry.find("data_offsets");
  if (offsets == entry.end() || !offsets->is_array() || offsets->size() != 2) {
    return Status::Error("'data_offsets' is missing or not a [begin, end] pair");
  }
  TAXEL_ASSIGN_OR_RETURN(parsed.begin, JsonToUnsigned((*offsets)[0], "data_offsets begin"));
  TAXEL_ASSIGN_OR_RETURN(parsed.end, JsonToUnsigned((*offsets)[1], "data_offsets end"));
  if (parsed.begin > parsed.end || parsed.end > data_size) {
    return Status::Error("data_offsets [" + std::to_string(parsed.begin) + ", " +
                         std::to_string(parsed.end) + "] are out of range of the " +
                         std::to_string(data_size) + "-byte data section");
  }
  const uint64_t expected_bytes = static_cast<uint64_t>(count) * parsed.dtype->size;
  if (parsed.end - parsed.begin != expected_bytes) {
    return Status::Error(
        "shape " + ShapeToString(parsed.shape) + " of " + parsed.dtype->name + " needs " +
        ShapeAsProduct(parsed.shape) + "*" + std::to_string(parsed.dtype->size) + " = " +
        std::to_string(expected_bytes) + " bytes, data_offsets [" + std::to_string(parsed.begin) +
        ", " + std::to_string(parsed.end) + "] hold " + std::to_string(parsed.end - parsed.begin));
  }
  return parsed;
}

// Locates and parses the JSON header; `data_offset` receives where the data section starts.
Expected<nlohmann::json> ParseSafetensorsHeader(const std::string& bytes, uint64_t* data_offset) {
  if (bytes.size() < 8) {
    return Status::Error("truncated: file is " + std::to_string(bytes.size()) +
                         " bytes, shorter than the 8-byte header length");
  }
  const uint64_t header_length = LoadLittleEndian(bytes.data(), 8);
  if (header_length > kMaxSafetensorsHeaderBytes) {
    return Status::Error("header length " + std::to_string(header_length) +
                         " exceeds the limit of " + std::to_string(kMaxSafetensorsHeaderBytes) +
                         " bytes (100 MB)");
  }
  if (header_length > bytes.size() - 8) {
    return Status::Error("truncated: header length " + std::to_string(header_length) +
                         " is larger than the " + std::to_string(bytes.size() - 8) +
                         " bytes after the length field");
  }
  const char* header_begin = bytes.data() + 8;
  nlohmann::json header = nlohmann::json::parse(header_begin, header_begin + header_length, nullptr,
                                                /*allow_exceptions=*/false);
  if (header.is_discarded()) return Status::Error("header is not valid JSON");
  if (!header.is_object()) return Status::Error("header is not a JSON object");
  *data_offset = 8 + header_length;
  return header;
}

bool IsValidUtf8(const std::string& text) {
  size_t i = 0;
  while (i < text.size()) {
    const auto lead = static_cast<unsigned char>(text[i]);
    size_t length;
    uint32_t code_point;
    if (lead < 0x80) {
      length = 1, code_point = lead;
    } else if ((lead & 0xe0) == 0xc0) {
      length = 2, code_point = lead & 0x1f;
    } else if ((lead & 0xf0) == 0xe0) {
      length = 3, code_point = lead & 0x0f;
    } else if ((lead & 0xf8) == 0xf0) {
      length = 4, code_point = lead & 0x07;
    } else {
      return false;
    }
    if (i + length > text.size()) return false;
    for (size_t k = 1; k < length; ++k) {
      const auto byte = static_cast<unsigned char>(text[i + k]);
      if ((byte & 0xc0) != 0x80) return false;
      code_point = (code_point << 6) | (byte & 0x3f);
    }
    static constexpr uint32_t kMinForLength[] = {0, 0, 0x80, 0x800, 0x10000};
    if (code_point < kMinForLength[length] || code_point > 0x10ffff ||
        (code_point >= 0xd800 && code_point <= 0xdfff)) {
      return false;  // overlong, out of range or a surrogate
    }
    i += length;
  }
  return true;
}

Expected<std::string> EncodeSafetensors(const std::map<std::string, FloatTensor>& tensors) {
  nlohmann::json header = nlohmann::json::object();
  uint64_t offset = 0;
  // std::map iterates in name order, which gives the sorted, contiguous layout.
  for (const auto& [name, tensor] : tensors) {
    if (name == kMetadataKey) return Status::Error("'__metadata__' is reserved, not a tensor name");
    if (!IsValidUtf8(name)) return Status::Error("tensor name '" + name + "' is not valid UTF-8");
    Status valid = ValidateTensorForWriting(tensor);
    if (!valid.ok()) return valid.WithContext("tensor '" + name + "'");
    const uint64_t size = tensor.data.size() * uint64_t{4};
    nlohmann::json entry = nlohmann::json::object();
    entry["dtype"] = "F32";
    entry["shape"] = tensor.shape;
    entry["data_offsets"] = nlohmann::json::array({offset, offset + size});
    header[name] = std::move(entry);
    offset += size;
  }
  // Names were checked to be UTF-8, so `replace` never triggers; it only guarantees that dump()
  // cannot throw.
  std::string header_text = header.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  header_text.append((8 - header_text.size() % 8) % 8, ' ');  // 8-byte aligned data section

  std::string bytes;
  bytes.reserve(8 + header_text.size() + offset);
  AppendLittleEndian(&bytes, header_text.size(), 8);
  bytes += header_text;
  for (const auto& entry : tensors) AppendFloats(&bytes, entry.second.data);
  return bytes;
}

}  // namespace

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

Status WriteFileAtomically(const std::string& path, std::string_view bytes) {
  static std::atomic<uint64_t> counter{0};
  const std::string temp_path =
      path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);

  const int fd = ::open(temp_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) {
    return FileError(path, "cannot create temporary file " + temp_path + ": " + ErrnoText(errno));
  }
  Status status;
  size_t written = 0;
  while (status.ok() && written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      status = FileError(path, "writing " + temp_path + " failed after " + std::to_string(written) +
                                   " of " + std::to_string(bytes.size()) +
                                   " bytes: " + ErrnoText(errno));
    } else {
      written += static_cast<size_t>(n);
    }
  }
  // Without the fsync a crash soon after the rename could leave an empty file under `path`.
  if (status.ok() && ::fsync(fd) != 0) {
    status = FileError(path, "fsync of " + temp_path + " failed: " + ErrnoText(errno));
  }
  if (::close(fd) != 0 && status.ok()) {
    status = FileError(path, "closing " + temp_path + " failed: " + ErrnoText(errno));
  }
  if (status.ok() && std::rename(temp_path.c_str(), path.c_str()) != 0) {
    status = FileError(path, "renaming " + temp_path + " into place failed: " + ErrnoText(errno));
  }
  if (!status.ok()) ::unlink(temp_path.c_str());
  return status;
}

Expected<std::string> ReadFileToString(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return FileError(path, "cannot open for reading: " + ErrnoText(errno));
  std::string bytes;
  struct stat info;
  if (::fstat(fd, &info) == 0) {
    if (S_ISDIR(info.st_mode)) {
      ::close(fd);
      return FileError(path, "is a directory, expected a file");
    }
    if (S_ISREG(info.st_mode)) bytes.reserve(static_cast<size_t>(info.st_size));
  }

  char buffer[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, buffer, sizeof(buffer));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      return FileError(path, "read failed after " + std::to_string(bytes.size()) +
                                 " bytes: " + ErrnoText(error));
    }
    if (n == 0) break;
    bytes.append(buffer, static_cast<size_t>(n));
  }
  ::close(fd);
  return bytes;
}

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

Expected<SafetensorsFile> SafetensorsFile::Open(const std::string& path) {
  TAXEL_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  return Parse(std::move(bytes), path);
}

Expected<SafetensorsFile> SafetensorsFile::Parse(std::string bytes,
                                                 const std::string& name_for_errors) {
  SafetensorsFile file;
  Expected<nlohmann::json> header = ParseSafetensorsHeader(bytes, &file.data_offset_);
  if (!header.ok()) return header.status().WithContext(name_for_errors);

  const uint64_t data_size = bytes.size() - file.data_offset_;
  for (auto it = header->begin(); it != header->end(); ++it) {
    if (it.key() == kMetadataKey) continue;
    Expected<SafetensorsEntry> parsed = ParseSafetensorsEntry(it.value(), data_size);
    if (!parsed.ok()) {
      return parsed.status().WithContext(name_for_errors + ": tensor '" + it.key() + "'");
    }
    Entry& entry = file.entries_[it.key()];
    entry.dtype = parsed->dtype->name;
    entry.shape = std::move(parsed->shape);
    entry.begin = parsed->begin;
    entry.end = parsed->end;
  }
  file.path_ = name_for_errors;
  file.bytes_ = std::move(bytes);
  return file;
}

std::vector<std::string> SafetensorsFile::names() const {
  std::vector<std::string> result;
  result.reserve(entries_.size());
  for (const auto& entry : entries_) result.push_back(entry.first);
  return result;
}

bool SafetensorsFile::contains(const std::string& name) const { return entries_.count(name) != 0; }

Expected<FloatTensor> SafetensorsFile::Get(const std::string& name) const {
  const auto it = entries_.find(name);
  if (it == entries_.end()) {
    constexpr size_t kMaxListed = 20;
    std::string listed;
    size_t shown = 0;
    for (const auto& entry : entries_) {
      if (shown == kMaxListed) {
        listed += ", ...";
        break;
      }
      listed += (shown++ == 0 ? "" : ", ") + entry.first;
    }
    return FileError(path_, "no tensor named '" + name + "' (the file has " +
                                std::to_string(entries_.size()) + ": " + listed + ")");
  }
  const Entry& entry = it->second;
  // Parse() only stores dtypes from the table, so the lookup succeeds.
  const SafetensorsDtype* dtype = LookUpSafetensorsDtype(entry.dtype);
  if (dtype == nullptr || dtype->decode == nullptr) {
    return FileError(path_, "tensor '" + name + "' has dtype " + entry.dtype +
                                "; only F32, F64, F16 and BF16 can be read as float");
  }
  FloatTensor tensor;
  tensor.shape = entry.shape;
  // Parse() checked that [begin, end) lies in the data section and matches the shape.
  const int64_t count = static_cast<int64_t>((entry.end - entry.begin) / dtype->size);
  tensor.data =
      DecodeElements(bytes_.data() + data_offset_ + entry.begin, count, dtype->size, dtype->decode);
  return tensor;
}

Status WriteSafetensors(const std::string& path,
                        const std::map<std::string, FloatTensor>& tensors) {
  Expected<std::string> bytes = EncodeSafetensors(tensors);
  if (!bytes.ok()) return bytes.status().WithContext(path);
  return WriteFileAtomically(path, *bytes);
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
