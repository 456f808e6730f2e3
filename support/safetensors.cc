// .safetensors reading and writing (SafetensorsFile, WriteSafetensors in support/tensor_io.h).
#include "support/tensor_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <unistd.h>
#include <zlib.h>
#include <string>
#include <utility>
#include <vector>

#include "support/json_checks.h"
#include "support/tensor_bytes.h"

namespace taxel {

using internal::AppendFloats;
using internal::AppendLittleEndian;
using internal::BitCast;
using internal::CheckedElementCount;
using internal::DecodeElements;
using internal::DecodeF32;
using internal::DecodeF64;
using internal::ElementDecoder;
using internal::FileError;
using internal::LoadLittleEndian;
using internal::ShapeAsProduct;

namespace {

// ---------------------------------------------------------------------------------------------
// .safetensors

// Decoders only .safetensors needs; DecodeF32 and DecodeF64 are shared (support/tensor_bytes.h).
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

constexpr uint64_t kMaxSafetensorsHeaderBytes = uint64_t{100} << 20;
constexpr int kMaxSafetensorsHeaderDepth = 3;  // header object, entry object, shape array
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
    return Status::Error(what + " must be a non-negative integer, found " + DescribeJsonValue(value));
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
  // The header is one object of entries ({"dtype", "shape": [...], "data_offsets": [...]}) and
  // the string-valued __metadata__: three levels of nesting.
  Expected<nlohmann::json> parsed =
      ParseUntrustedJson(std::string_view(bytes.data() + 8, header_length), kMaxSafetensorsHeaderDepth);
  if (!parsed.ok()) return parsed.status().WithContext("header");
  nlohmann::json header = std::move(parsed).value();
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

// The header (its length, then the JSON padded to 8 bytes) of tensors laid out in name order.
Expected<std::string> EncodeHeader(const std::map<std::string, FloatTensorView>& tensors,
                                   const std::map<std::string, std::string>& metadata) {
  nlohmann::json header = nlohmann::json::object();
  if (!metadata.empty()) {
    nlohmann::json strings = nlohmann::json::object();
    for (const auto& [key, value] : metadata) {
      if (!IsValidUtf8(key)) return Status::Error("metadata key '" + key + "' is not valid UTF-8");
      if (!IsValidUtf8(value)) {
        return Status::Error("metadata value of '" + key + "' is not valid UTF-8");
      }
      strings[key] = value;
    }
    header[kMetadataKey] = std::move(strings);
  }
  uint64_t offset = 0;
  // std::map iterates in name order, which gives the sorted, contiguous layout.
  for (const auto& [name, tensor] : tensors) {
    if (name == kMetadataKey) return Status::Error("'__metadata__' is reserved, not a tensor name");
    if (!IsValidUtf8(name)) return Status::Error("tensor name '" + name + "' is not valid UTF-8");
    auto count = CheckedElementCount(tensor.shape);
    if (!count.ok()) return count.status().WithContext("tensor '" + name + "'");
    if (static_cast<uint64_t>(*count) != tensor.size) {
      return Status::Error("tensor '" + name + "': shape " + ShapeToString(tensor.shape) + " has " +
                           std::to_string(*count) + " elements but data has " + std::to_string(tensor.size));
    }
    const uint64_t size = tensor.size * uint64_t{4};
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
  AppendLittleEndian(&bytes, header_text.size(), 8);
  return bytes + header_text;
}

std::map<std::string, FloatTensorView> ViewsOf(const std::map<std::string, FloatTensor>& tensors) {
  std::map<std::string, FloatTensorView> views;
  for (const auto& [name, tensor] : tensors) views[name] = ViewOf(tensor);
  return views;
}

Expected<std::string> EncodeSafetensors(const std::map<std::string, FloatTensor>& tensors,
                                        const std::map<std::string, std::string>& metadata) {
  std::vector<std::string> storage;
  auto pieces = SafetensorsPieces(ViewsOf(tensors), metadata, storage);
  if (!pieces.ok()) return pieces.status();
  std::string bytes;
  size_t total = 0;
  for (std::string_view piece : *pieces) total += piece.size();
  bytes.reserve(total);
  for (std::string_view piece : *pieces) bytes += piece;
  return bytes;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API.

// A gzip stream (the golden cases ship weights.safetensors.gz) inflated with zlib, bounded so
// that a small hostile file cannot expand without limit.
static Expected<std::string> Gunzip(const std::string& compressed, const std::string& path) {
  constexpr uint64_t kMaxInflatedBytes = uint64_t{4} << 30;
  if (compressed.size() > std::numeric_limits<uInt>::max()) {
    return Status::Error(path + ": expected a gzip file under 4 GiB, found " + std::to_string(compressed.size()) + " bytes");
  }
  z_stream z{};
  if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK) return Status::Error(path + ": cannot start gzip decompression");
  std::string out;
  char chunk[1 << 16];
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  z.avail_in = static_cast<uInt>(compressed.size());
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    z.next_out = reinterpret_cast<Bytef*>(chunk);
    z.avail_out = sizeof chunk;
    rc = inflate(&z, Z_NO_FLUSH);
    if (rc != Z_OK && rc != Z_STREAM_END) {
      inflateEnd(&z);
      return Status::Error(path + ": damaged gzip stream (" + (z.msg ? z.msg : "zlib error " + std::to_string(rc)) +
                           ") at compressed byte " + std::to_string(z.total_in));
    }
    out.append(chunk, sizeof chunk - z.avail_out);
    if (out.size() > kMaxInflatedBytes) {
      inflateEnd(&z);
      return Status::Error(path + ": expected at most " + std::to_string(kMaxInflatedBytes) +
                           " bytes once decompressed, found more");
    }
    if (rc != Z_STREAM_END && z.avail_in == 0 && z.avail_out != 0) {
      inflateEnd(&z);
      return Status::Error(path + ": truncated gzip stream after " + std::to_string(compressed.size()) + " bytes");
    }
  }
  const bool trailing = z.avail_in != 0;
  inflateEnd(&z);
  if (trailing) return Status::Error(path + ": unexpected bytes after the gzip stream");
  return out;
}

class SafetensorsFile::OpenFile {
 public:
  explicit OpenFile(OpenedFile file) : file_(file) {}
  ~OpenFile() { ::close(file_.fd); }
  OpenFile(const OpenFile&) = delete;
  OpenFile& operator=(const OpenFile&) = delete;
  uint64_t size() const { return file_.size; }
  // False on an I/O error or a file that shrank since it was opened.
  bool Read(uint64_t pos, void* out, size_t n) const { return ReadFileAt(file_.fd, pos, out, n); }

 private:
  OpenedFile file_;
};

Expected<SafetensorsFile> SafetensorsFile::Open(const std::string& path) {
  {
    TAXEL_ASSIGN_OR_RETURN(OpenedFile opened, OpenRegularFile(path));
    auto file = std::make_shared<const OpenFile>(opened);
    char length[8];
    // A header the file holds in full is read alone; anything else (gzip, a short or damaged
    // header, a file over the size limit) is read whole below, where it is reported as before.
    const bool plain = file->size() >= 8 && file->size() <= kMaxFileBytes && file->Read(0, length, 8) &&
                       !(static_cast<unsigned char>(length[0]) == 0x1f && static_cast<unsigned char>(length[1]) == 0x8b);
    if (plain) {
      const uint64_t header_length = LoadLittleEndian(length, 8);
      if (header_length <= kMaxSafetensorsHeaderBytes && header_length <= file->size() - 8) {
        std::string head(static_cast<size_t>(8 + header_length), '\0');
        if (file->Read(0, head.data(), head.size())) {  // else (the file shrank): read whole below
          TAXEL_ASSIGN_OR_RETURN(SafetensorsFile parsed, FromHeader(head, file->size(), path));
          parsed.file_ = std::move(file);
          return parsed;
        }
      }
    }
  }
  TAXEL_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  // Compared through data(): GCC 12 warns (falsely) that operator[] on the moved-in string may
  // read an uninitialized short-string buffer.
  const auto* head = reinterpret_cast<const unsigned char*>(bytes.data());
  if (bytes.size() >= 2 && head[0] == 0x1f && head[1] == 0x8b) {
    TAXEL_ASSIGN_OR_RETURN(std::string inflated, Gunzip(bytes, path));
    return Parse(std::move(inflated), path);
  }
  return Parse(std::move(bytes), path);
}

Expected<SafetensorsFile> SafetensorsFile::Parse(std::string bytes,
                                                 const std::string& name_for_errors) {
  TAXEL_ASSIGN_OR_RETURN(SafetensorsFile file, FromHeader(bytes, bytes.size(), name_for_errors));
  file.bytes_ = std::move(bytes);
  return file;
}

Expected<SafetensorsFile> SafetensorsFile::FromHeader(const std::string& head, uint64_t total_size,
                                                      const std::string& name_for_errors) {
  SafetensorsFile file;
  Expected<nlohmann::json> header = ParseSafetensorsHeader(head, &file.data_offset_);
  if (!header.ok()) return header.status().WithContext(name_for_errors);

  const uint64_t data_size = total_size - file.data_offset_;
  for (auto it = header->begin(); it != header->end(); ++it) {
    if (it.key() == kMetadataKey) {
      if (!it.value().is_object()) {
        return FileError(name_for_errors, "'__metadata__' must be an object of strings, found " +
                                              DescribeJsonValue(it.value()));
      }
      for (auto m = it.value().begin(); m != it.value().end(); ++m) {
        if (!m.value().is_string()) {
          return FileError(name_for_errors, "'__metadata__' value of '" + m.key() + "' must be a string, found " +
                                                DescribeJsonValue(m.value()));
        }
        file.metadata_[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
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
  // The format's layout: the entries' byte ranges tile the data section exactly, from 0 to its
  // end, without gaps, overlaps or trailing bytes.
  std::vector<std::pair<std::pair<uint64_t, uint64_t>, std::string>> ranges;
  for (const auto& [name, entry] : file.entries_) ranges.push_back({{entry.begin, entry.end}, name});
  std::sort(ranges.begin(), ranges.end());
  uint64_t covered = 0;
  for (size_t i = 0; i < ranges.size(); ++i) {
    const auto& [range, name] = ranges[i];
    if (range.first != covered) {
      return FileError(name_for_errors,
                       "tensor '" + name + "': data_offsets [" + std::to_string(range.first) + ", " +
                           std::to_string(range.second) + "] " +
                           (range.first < covered ? "overlap the previous tensor '" + ranges[i - 1].second + "'"
                                                  : "leave a gap after byte " + std::to_string(covered)) +
                           "; the format needs the tensors to tile the data section");
    }
    covered = range.second;
  }
  if (covered != data_size) {
    return FileError(name_for_errors, "the data section has " + std::to_string(data_size) + " bytes, the tensors use " +
                                          std::to_string(covered) + " (" + std::to_string(data_size - covered) +
                                          " trailing bytes)");
  }
  file.path_ = name_for_errors;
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
  if (!file_) {
    tensor.data = DecodeElements(bytes_.data() + data_offset_ + entry.begin, count, dtype->size, dtype->decode);
    return tensor;
  }
  const uint64_t at = data_offset_ + entry.begin, length = entry.end - entry.begin;
  const auto read_failed = [&] {
    return FileError(path_, "tensor '" + name + "': read failed at byte " + std::to_string(at) +
                                " (the file may have changed since it was opened)");
  };
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  if (entry.dtype == "F32") {  // the file's bytes are the floats: read straight into them
    tensor.data.resize(static_cast<size_t>(count));
    if (!file_->Read(at, tensor.data.data(), static_cast<size_t>(length))) return read_failed();
    return tensor;
  }
#endif
  std::string raw(static_cast<size_t>(length), '\0');
  if (!file_->Read(at, raw.data(), raw.size())) return read_failed();
  tensor.data = DecodeElements(raw.data(), count, dtype->size, dtype->decode);
  return tensor;
}

Expected<std::string> SerializeSafetensors(const std::map<std::string, FloatTensor>& tensors) {
  return EncodeSafetensors(tensors, {});
}

Status WriteSafetensors(const std::string& path,
                        const std::map<std::string, FloatTensor>& tensors) {
  return WriteSafetensors(path, tensors, {});
}

Status WriteSafetensors(const std::string& path, const std::map<std::string, FloatTensor>& tensors,
                        const std::map<std::string, std::string>& metadata) {
  return WriteSafetensors(path, ViewsOf(tensors), metadata);
}

Expected<std::vector<std::string_view>> SafetensorsPieces(const std::map<std::string, FloatTensorView>& tensors,
                                                          const std::map<std::string, std::string>& metadata,
                                                          std::vector<std::string>& storage) {
  auto header = EncodeHeader(tensors, metadata);
  if (!header.ok()) return header.status();
  storage.clear();
  storage.reserve(tensors.size() + 1);  // the views below point into it: no reallocation
  storage.push_back(std::move(header).value());
  std::vector<std::string_view> pieces{storage.front()};
  for (const auto& entry : tensors) {
    const FloatTensorView& t = entry.second;
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    // The file's layout is the memory's: the floats are written where they are.
    pieces.emplace_back(reinterpret_cast<const char*>(t.data), t.size * sizeof(float));
#else
    std::string bytes;
    AppendFloats(&bytes, std::vector<float>(t.data, t.data + t.size));
    storage.push_back(std::move(bytes));
    pieces.emplace_back(storage.back());
#endif
  }
  return pieces;
}

Status WriteSafetensors(const std::string& path, const std::map<std::string, FloatTensorView>& tensors,
                        const std::map<std::string, std::string>& metadata) {
  std::vector<std::string> storage;
  auto pieces = SafetensorsPieces(tensors, metadata, storage);
  if (!pieces.ok()) return pieces.status().WithContext(path);
  return WriteFilesAtomically({{path, *pieces}});
}

}  // namespace taxel
