// Reading and writing the tensor files taxel exchanges with PyTorch: NumPy .npy and .safetensors.
// Every reader validates sizes against the file length before touching data, so a truncated or
// hostile file gives a Status naming the file, what was expected and what was found.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "support/status.h"

namespace taxel {

// A dense float32 tensor in row-major (C) order; what readers return and writers take.
struct FloatTensor {
  std::vector<int64_t> shape;
  std::vector<float> data;

  int64_t num_elements() const;
};

// A float32 tensor someone else owns, for writing without a copy: `size` floats at `data`.
struct FloatTensorView {
  std::vector<int64_t> shape;
  const float* data = nullptr;
  size_t size = 0;
};
inline FloatTensorView ViewOf(const FloatTensor& tensor) { return {tensor.shape, tensor.data.data(), tensor.data.size()}; }

// "[39, 2, 250]", for messages.
std::string ShapeToString(const std::vector<int64_t>& shape);

// Rejects anything above this many elements (absurd sizes in headers must not allocate).
inline constexpr int64_t kMaxTensorElements = int64_t{1} << 31;
inline constexpr size_t kMaxTensorRank = 32;  // numpy's own limit up to 1.x
// Every file taxel reads whole (models, weights, samples, states): 8 GiB.
inline constexpr uint64_t kMaxFileBytes = uint64_t{8} << 30;

// Writes bytes to `path` through a temporary file in the same directory and a rename, so a
// reader never sees a half-written file and a failure leaves any previous file untouched.
Status WriteFileAtomically(const std::string& path, std::string_view bytes);
// Several files that belong together (a model file and its weights): all are written to
// temporary files first, then renamed in order, so a failure while writing changes none.
Status WriteFilesAtomically(const std::vector<std::pair<std::string, std::string_view>>& files);
// The same, each file given as pieces written one after the other (no joined copy).
Status WriteFilesAtomically(const std::vector<std::pair<std::string, std::vector<std::string_view>>>& files);
// Removes the temporary files of writes in progress; async-signal-safe, for a handler of
// SIGINT or SIGTERM, so that an interrupted command leaves no <file>.tmp.<pid>.<n> behind.
void RemoveTemporaryFiles();
// Reads a whole regular file of at most kMaxFileBytes; anything else (a directory, a FIFO, a
// device such as /dev/zero) is refused without blocking.
Expected<std::string> ReadFileToString(const std::string& path);
// An open descriptor of a regular file and its size; anything else is refused without blocking
// (the file is opened O_NONBLOCK). The caller closes fd.
struct OpenedFile {
  int fd = -1;
  uint64_t size = 0;
};
Expected<OpenedFile> OpenRegularFile(const std::string& path);
// Reads exactly n bytes at `pos` of an open file (retrying short reads and EINTR); false on an
// I/O error or end of file.
bool ReadFileAt(int fd, uint64_t pos, void* out, size_t n);
// Whether `path` is a regular file (what ReadFileToString would accept), without opening it.
Status CheckRegularFile(const std::string& path);
// `path` made absolute against the working directory (unchanged if that fails).
std::string AbsolutePath(const std::string& path);

// .npy: versions 1.0/2.0/3.0, C order, little-endian; dtypes <f4, <f8, |u1, |b1, <i4, <i8 are
// converted to float32 (EvTouch samples are float32 0/1).
Expected<FloatTensor> ReadNpy(const std::string& path);
Expected<FloatTensor> ParseNpy(std::string_view bytes, const std::string& name_for_errors);
Status WriteNpy(const std::string& path, const FloatTensor& tensor);  // <f4, atomic

// .safetensors: 8-byte little-endian header length, JSON header, data. Only F32 (and F64, F16,
// BF16, converted) tensors are accepted by Get(); others are listed but refused with a clear error.
class SafetensorsFile {
 public:
  // An uncompressed file is read in two parts: its header when opened, each tensor's bytes from
  // the file when asked for (so a 500 MB file is never held beside the tensors made from it). A
  // gzip file is inflated into memory.
  static Expected<SafetensorsFile> Open(const std::string& path);
  static Expected<SafetensorsFile> Parse(std::string bytes, const std::string& name_for_errors);

  std::vector<std::string> names() const;  // sorted
  bool contains(const std::string& name) const;
  Expected<FloatTensor> Get(const std::string& name) const;
  const std::string& path() const { return path_; }
  // The header's optional "__metadata__" object: its string values (others are ignored).
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

 private:
  struct Entry {
    std::string dtype;
    std::vector<int64_t> shape;
    uint64_t begin = 0, end = 0;  // offsets into data section
  };
  // The layout of a file whose first `head.size()` bytes hold at least the length field and the
  // header, `total_size` bytes in all.
  static Expected<SafetensorsFile> FromHeader(const std::string& head, uint64_t total_size,
                                              const std::string& name_for_errors);
  class OpenFile;
  std::string path_;
  std::string bytes_;                      // the whole file, when it was read or inflated
  std::shared_ptr<const OpenFile> file_;   // else the open file the tensors are read from
  uint64_t data_offset_ = 0;
  std::map<std::string, Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

Status WriteSafetensors(const std::string& path, const std::map<std::string, FloatTensor>& tensors);
// The bytes WriteSafetensors would write.
Expected<std::string> SerializeSafetensors(const std::map<std::string, FloatTensor>& tensors);
// Same, with a "__metadata__" object of strings in the header (keys and values must be UTF-8).
Status WriteSafetensors(const std::string& path, const std::map<std::string, FloatTensor>& tensors,
                        const std::map<std::string, std::string>& metadata);
// The same bytes from tensors that stay where they are: the header, then each tensor's floats
// streamed to the file (no copy of the weights in memory).
Status WriteSafetensors(const std::string& path, const std::map<std::string, FloatTensorView>& tensors,
                        const std::map<std::string, std::string>& metadata);
// A safetensors file as pieces to write: its header, then views of each tensor's bytes (or,
// on a big-endian host, little-endian copies kept in `storage`).
Expected<std::vector<std::string_view>> SafetensorsPieces(const std::map<std::string, FloatTensorView>& tensors,
                                                          const std::map<std::string, std::string>& metadata,
                                                          std::vector<std::string>& storage);

}  // namespace taxel
