// WriteFileAtomically and ReadFileToString (declared in support/tensor_io.h).
#include "support/tensor_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <memory>
#include <utility>
#include <vector>
#include <cerrno>
#include <cstdio>
#include <string>
#include <string_view>
#include <system_error>

#include "support/tensor_bytes.h"

namespace taxel {

using internal::FileError;

namespace {

std::string ErrnoText(int error) {
  return std::error_code(error, std::generic_category()).message();
}

const char* FileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// Temporary files being written, for RemoveTemporaryFiles (a signal handler): fixed slots,
// since a handler may neither allocate nor lock. A slot is free (0), being filled (1) or
// holds a path (2).
constexpr int kTemporarySlots = 64;
constexpr size_t kTemporaryPathBytes = 4096;
std::atomic<int> g_slot_state[kTemporarySlots];
char g_slot_path[kTemporarySlots][kTemporaryPathBytes];

class TemporaryRegistration {
 public:
  explicit TemporaryRegistration(const std::string& path) {
    if (path.size() >= kTemporaryPathBytes) return;
    for (int i = 0; i < kTemporarySlots; ++i) {
      int expected = 0;
      if (g_slot_state[i].compare_exchange_strong(expected, 1)) {
        std::memcpy(g_slot_path[i], path.c_str(), path.size() + 1);
        g_slot_state[i].store(2);
        slot_ = i;
        return;
      }
    }
  }
  ~TemporaryRegistration() {
    if (slot_ >= 0) g_slot_state[slot_].store(0);
  }
  TemporaryRegistration(const TemporaryRegistration&) = delete;
  TemporaryRegistration& operator=(const TemporaryRegistration&) = delete;

 private:
  int slot_ = -1;
};

// A temporary file from before it exists until it is renamed into place: registered for the
// signal handler, and removed when the write fails or an exception unwinds past it.
struct PendingTemporary {
  explicit PendingTemporary(std::string temp_path) : path(std::move(temp_path)), registration(path) {}
  ~PendingTemporary() {
    if (!renamed) ::unlink(path.c_str());
  }
  std::string path;
  TemporaryRegistration registration;
  bool renamed = false;
};

std::string TemporaryPathFor(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
}

// Writes `bytes` to the new file `temp_path` (beside `path`) and syncs it; on error nothing is left.
Status WriteTemporary(const std::string& path, const std::string& temp_path, const std::vector<std::string_view>& pieces) {
  const int fd = ::open(temp_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) {
    return FileError(path, "cannot create temporary file " + temp_path + ": " + ErrnoText(errno));
  }
  uint64_t total = 0, written = 0;
  for (std::string_view piece : pieces) total += piece.size();
  Status status;
  for (std::string_view bytes : pieces) {
    size_t done = 0;
    while (status.ok() && done < bytes.size()) {
      const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        status = FileError(path, "writing " + temp_path + " failed after " + std::to_string(written) + " of " +
                                     std::to_string(total) + " bytes: " + ErrnoText(errno));
      } else {
        done += static_cast<size_t>(n);
        written += static_cast<uint64_t>(n);
      }
    }
  }
  // Without the fsync a crash soon after the rename could leave an empty file under `path`.
  if (status.ok() && ::fsync(fd) != 0) {
    status = FileError(path, "fsync of " + temp_path + " failed: " + ErrnoText(errno));
  }
  if (::close(fd) != 0 && status.ok()) {
    status = FileError(path, "closing " + temp_path + " failed: " + ErrnoText(errno));
  }
  if (!status.ok()) ::unlink(temp_path.c_str());
  return status;
}

}  // namespace

void RemoveTemporaryFiles() {
  for (int i = 0; i < kTemporarySlots; ++i) {
    if (g_slot_state[i].load() == 2) ::unlink(g_slot_path[i]);
  }
}

Status WriteFileAtomically(const std::string& path, std::string_view bytes) {
  return WriteFilesAtomically({{path, bytes}});
}

Status WriteFilesAtomically(const std::vector<std::pair<std::string, std::string_view>>& files) {
  std::vector<std::pair<std::string, std::vector<std::string_view>>> pieces;
  for (const auto& [path, bytes] : files) pieces.push_back({path, {bytes}});
  return WriteFilesAtomically(pieces);
}

Status WriteFilesAtomically(const std::vector<std::pair<std::string, std::vector<std::string_view>>>& files) {
  // Every file is written and synced before any is renamed: a failure (or an interruption)
  // while writing leaves each destination as it was.
  std::vector<std::unique_ptr<PendingTemporary>> temporaries;
  for (const auto& [path, pieces] : files) {
    temporaries.push_back(std::make_unique<PendingTemporary>(TemporaryPathFor(path)));
    TAXEL_RETURN_IF_ERROR(WriteTemporary(path, temporaries.back()->path, pieces));
  }
  // A destination that cannot be replaced (a directory, say) fails every rename before the first.
  for (const auto& file : files) {
    struct stat info;
    if (::stat(file.first.c_str(), &info) == 0 && !S_ISREG(info.st_mode)) {
      return FileError(file.first, std::string("cannot be replaced: it is ") + FileKind(info.st_mode));
    }
  }
  for (size_t i = 0; i < files.size(); ++i) {
    PendingTemporary& temp = *temporaries[i];
    if (std::rename(temp.path.c_str(), files[i].first.c_str()) != 0) {
      return FileError(files[i].first, "renaming " + temp.path + " into place failed: " + ErrnoText(errno));
    }
    temp.renamed = true;
  }
  return Status::Ok();
}

Expected<OpenedFile> OpenRegularFile(const std::string& path) {
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return FileError(path, "cannot open for reading: " + ErrnoText(errno));
  struct stat info;
  if (::fstat(fd, &info) != 0) {
    const int error = errno;
    ::close(fd);
    return FileError(path, "cannot stat: " + ErrnoText(error));
  }
  if (!S_ISREG(info.st_mode)) {
    ::close(fd);
    return FileError(path, std::string("expected a regular file, found ") + FileKind(info.st_mode));
  }
  return OpenedFile{fd, static_cast<uint64_t>(info.st_size)};
}

bool ReadFileAt(int fd, uint64_t pos, void* out, size_t n) {
  char* p = static_cast<char*>(out);
  while (n > 0) {
    const ssize_t got = ::pread(fd, p, n, static_cast<off_t>(pos));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    p += got, pos += static_cast<uint64_t>(got), n -= static_cast<size_t>(got);
  }
  return true;
}

Expected<std::string> ReadFileToString(const std::string& path) {
  // Only regular files, and only up to their size: /dev/zero or a pipe never ends.
  TAXEL_ASSIGN_OR_RETURN(const OpenedFile file, OpenRegularFile(path));
  const int fd = file.fd;
  const uint64_t size = file.size;
  if (size > kMaxFileBytes) {
    ::close(fd);
    return FileError(path, "file is " + std::to_string(size) + " bytes, more than the limit of " +
                               std::to_string(kMaxFileBytes) + " (" + std::to_string(kMaxFileBytes >> 30) + " GiB)");
  }
  std::string bytes(static_cast<size_t>(size), '\0');
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      return FileError(path, "read failed after " + std::to_string(done) + " bytes: " + ErrnoText(error));
    }
    if (n == 0) break;  // the file shrank while being read: keep what is there
    done += static_cast<size_t>(n);
  }
  ::close(fd);
  bytes.resize(done);
  return bytes;
}

Status CheckRegularFile(const std::string& path) {
  struct stat info;
  if (::stat(path.c_str(), &info) != 0) return FileError(path, "cannot open for reading: " + ErrnoText(errno));
  if (!S_ISREG(info.st_mode)) {
    return FileError(path, std::string("expected a regular file, found ") + FileKind(info.st_mode));
  }
  return Status::Ok();
}

std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(path, ec);
  return ec ? path : absolute.string();
}

}  // namespace taxel
