#include "training_runs/progress.h"

#include <unistd.h>

#include <cstdio>

namespace taxel::runs {

ProgressBar::ProgressBar(std::string label, size_t total)
    : label_(std::move(label)), total_(total), enabled_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()) {}

void ProgressBar::Update(size_t done) {
  if (!enabled_ || total_ == 0) return;
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(kWidth * done / total_);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "\r%s [%.*s%*s] %zu/%zu %.1fs", label_.c_str(), filled,
               "##############################", kWidth - filled, "", done, total_, seconds);
  std::fflush(stderr);
}

void ProgressBar::Finish() {
  if (!enabled_) return;
  Update(total_);
  std::fputc('\n', stderr);
}

EpochProgress::EpochProgress(const std::string& label, uint32_t epoch, uint32_t epochs, size_t samples, bool verbose)
    : bar_(label + " epoch " + std::to_string(epoch) + "/" + std::to_string(epochs), samples), verbose_(verbose) {}

std::function<void(size_t, size_t)> EpochProgress::callback() {
  if (!verbose_) return nullptr;
  return [this](size_t done, size_t) { bar_.Update(done); };
}

void EpochProgress::Finish() {
  if (verbose_) bar_.Finish();
}

}  // namespace taxel::runs
