// What every fuzz target defines (libFuzzer's entry point), and the invariant check they share:
// a violated invariant is a bug, so it aborts (libFuzzer then saves the input).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

#define TAXEL_FUZZ_CHECK(condition, what)                                       \
  do {                                                                          \
    if (!(condition)) {                                                         \
      std::fprintf(stderr, "invariant broken: %s (%s)\n", what, #condition);   \
      std::abort();                                                             \
    }                                                                           \
  } while (0)
