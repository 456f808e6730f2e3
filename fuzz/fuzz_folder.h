// The folder readers' fuzz input: one buffer holding several files, each introduced by a header
// line "==> relative/path <==" (as `head` prints several files), written into a fresh scratch
// folder of this process before the reader runs. Paths are checked first (letters, digits, '_',
// '-', '.', at most 3 components, no '..'), so that no input writes outside the scratch folder.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <cstddef>
#include <cstdlib>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace taxel_fuzz {

inline bool SafeRelativePath(std::string_view path) {
  if (path.empty() || path.size() > 100 || path.front() == '/' || path.back() == '/') return false;
  int components = 1;
  for (char c : path) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '-' || c == '.' || c == '/';
    if (!ok) return false;
    components += c == '/';
  }
  return components <= 3 && path.find("..") == std::string_view::npos && path.find("//") == std::string_view::npos;
}

// A scratch folder of this process, emptied; then the buffer's files in it. False (and nothing
// to read) when the buffer has no file or a file's path is refused.
// The process's scratch root, made once by mkdtemp (a name nobody else can have taken) and removed
// at exit; each input's files go into a fresh "input" folder inside it.
inline const std::filesystem::path& ScratchRoot() {
  static const std::filesystem::path root = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "taxel_fuzz_folder_XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(ScratchRoot(), ignored);
    });
    return std::filesystem::path(pattern);
  }();
  return root;
}

inline bool WriteFolder(const uint8_t* data, size_t size, std::filesystem::path& dir) {
  dir = ScratchRoot() / "input";
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir, ec);
  if (ec) return false;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view kOpen = "==> ", kClose = " <==\n";
  size_t at = bytes.find(kOpen);
  if (at != 0) return false;
  int files = 0;
  while (at != std::string_view::npos) {
    const size_t name_end = bytes.find(kClose, at + kOpen.size());
    if (name_end == std::string_view::npos || ++files > 16) return false;
    const std::string_view name = bytes.substr(at + kOpen.size(), name_end - at - kOpen.size());
    if (!SafeRelativePath(name)) return false;
    const size_t body = name_end + kClose.size();
    const size_t next = bytes.find(std::string("\n") + std::string(kOpen), body);
    const size_t body_end = next == std::string_view::npos ? bytes.size() : next;
    const std::filesystem::path path = dir / std::string(name);
    std::filesystem::create_directories(path.parent_path(), ec);
    if (ec || std::filesystem::is_directory(path)) return false;
    std::ofstream(path, std::ios::binary).write(bytes.data() + body, static_cast<std::streamsize>(body_end - body));
    at = next == std::string_view::npos ? next : next + 1;
  }
  return true;
}

}  // namespace taxel_fuzz
