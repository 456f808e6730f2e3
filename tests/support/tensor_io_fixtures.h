// What the tensor file tests share: byte builders for hand-made .npy and .safetensors files, the
// error-message checks, and a fixture with a scratch folder.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "support/status.h"

namespace taxel {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Byte builders for hand-made files.

inline std::string LittleEndian(uint64_t value, int num_bytes) {
  std::string out;
  for (int i = 0; i < num_bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
  return out;
}

inline std::string FloatBytes(const std::vector<float>& values) {
  std::string out;
  for (float v : values) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    out += LittleEndian(bits, 4);
  }
  return out;
}

inline std::string DoubleBytes(const std::vector<double>& values) {
  std::string out;
  for (double v : values) {
    uint64_t bits;
    std::memcpy(&bits, &v, 8);
    out += LittleEndian(bits, 8);
  }
  return out;
}

// An .npy file with the given version and header text (no padding added).
inline std::string Npy(int major, const std::string& header, const std::string& data) {
  std::string out = std::string("\x93NUMPY", 6);
  out.push_back(static_cast<char>(major));
  out.push_back('\0');
  out += LittleEndian(header.size(), major == 1 ? 2 : 4);
  return out + header + data;
}

inline std::string NpyHeader(const std::string& descr, const std::string& shape,
                      const std::string& fortran = "False") {
  return "{'descr': '" + descr + "', 'fortran_order': " + fortran + ", 'shape': " + shape + ", }\n";
}

inline std::string Safetensors(const std::string& header_json, const std::string& data) {
  return LittleEndian(header_json.size(), 8) + header_json + data;
}

inline void ExpectMessageContains(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
  }
}

// Fails the test unless `result` is an error whose message contains every one of `parts`.
template <class T>
inline void ExpectError(const Expected<T>& result, const std::vector<std::string>& parts) {
  ASSERT_FALSE(result.ok()) << "expected an error containing '" << parts.front() << "'";
  ExpectMessageContains(result.status().message(), parts);
}

inline void ExpectError(const Status& status, const std::vector<std::string>& parts) {
  ASSERT_FALSE(status.ok()) << "expected an error containing '" << parts.front() << "'";
  ExpectMessageContains(status.message(), parts);
}

class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = ::testing::TempDir() + "/tensor_io_test_XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr) << "mkdtemp failed for " << pattern;
    dir_ = pattern;
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  std::string PathFor(const std::string& name) const { return (dir_ / name).string(); }

  std::vector<std::string> DirectoryEntries() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
};

}  // namespace taxel
