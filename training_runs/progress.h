// A progress bar on stderr for long runs; silent when stderr is not a terminal (CI logs).
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace taxel::runs {

class ProgressBar {
 public:
  ProgressBar(std::string label, size_t total);
  void Update(size_t done);
  void Finish();

 private:
  std::string label_;
  size_t total_;
  bool enabled_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace taxel::runs
