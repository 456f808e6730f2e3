// A progress bar on stderr for long runs; silent when stderr is not a terminal (CI logs).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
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

// The bar of one training epoch ("<label> epoch E/N"), shared by the spiking and static epoch
// loops: `callback()` is what the trainers report progress to, empty unless `verbose`.
class EpochProgress {
 public:
  EpochProgress(const std::string& label, uint32_t epoch, uint32_t epochs, size_t samples, bool verbose);
  std::function<void(size_t done, size_t total)> callback();
  void Finish();

 private:
  ProgressBar bar_;
  bool verbose_;
};

}  // namespace taxel::runs
