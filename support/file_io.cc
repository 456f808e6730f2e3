// WriteFileAtomically and ReadFileToString (declared in support/tensor_io.h).
#include "support/tensor_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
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

}  // namespace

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

}  // namespace taxel
