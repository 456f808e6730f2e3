// Where tests find the reference material (../shared beside the project) and the project's own
// models. TAXEL_SHARED_DIR in the environment overrides the configured location.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace taxel::testing {

inline std::string SharedDir() {
  if (const char* env = std::getenv("TAXEL_SHARED_DIR"); env && *env) return env;
#ifdef TAXEL_DEFAULT_SHARED_DIR
  return TAXEL_DEFAULT_SHARED_DIR;
#else
  return "../shared";
#endif
}

inline std::string SourceDir() {
#ifdef TAXEL_SOURCE_DIR
  return TAXEL_SOURCE_DIR;
#else
  return ".";
#endif
}

inline std::string GoldenDir(const std::string& name) { return SharedDir() + "/golden/" + name; }
inline std::string ModelPath(const std::string& file) { return SourceDir() + "/models/" + file; }

inline bool Exists(const std::string& path) { return std::filesystem::exists(path); }

}  // namespace taxel::testing

// Skips the current test, saying what is missing and how to point the tests at it.
#define TAXEL_SKIP_UNLESS_EXISTS(path)                                                        \
  do {                                                                                        \
    if (!::taxel::testing::Exists(path)) {                                                    \
      GTEST_SKIP() << "reference material not found at " << (path)                             \
                   << " (set TAXEL_SHARED_DIR to the folder holding golden/ and data/)";      \
    }                                                                                         \
  } while (0)
