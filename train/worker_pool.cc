#include "train/worker_pool.h"

#include <algorithm>

namespace taxel::train {
namespace {

inline void Pause() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// A step's loops follow each other within microseconds: workers spin this long for the next
// one before sleeping, since waking a sleeping thread costs tens of microseconds.
constexpr int kSpinsBeforeSleep = 20000;

}  // namespace

WorkerPool::WorkerPool(unsigned threads) {
  for (unsigned i = 1; i < std::max(1u, threads); ++i) workers_.emplace_back([this, i] { Work(i); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void WorkerPool::For(size_t n, const std::function<void(size_t, size_t)>& fn, size_t grain) {
  const unsigned pieces = static_cast<unsigned>(std::min<size_t>(size(), std::max<size_t>(1, n / std::max<size_t>(1, grain))));
  if (pieces <= 1) {
    if (n > 0) fn(0, n);
    return;
  }
  task_ = &fn;
  n_ = n;
  pieces_ = pieces;
  pending_.store(pieces - 1, std::memory_order_relaxed);
  {
    // Under the lock, so that a worker about to sleep sees the new generation.
    std::lock_guard<std::mutex> lock(mutex_);
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
  const auto [begin, end] = Piece(n, pieces, 0);
  fn(begin, end);
  while (pending_.load(std::memory_order_acquire) != 0) Pause();
  task_ = nullptr;
}

void WorkerPool::Work(unsigned index) {
  uint64_t seen = 0;
  for (;;) {
    uint64_t now = generation_.load(std::memory_order_acquire);
    for (int spin = 0; now == seen && spin < kSpinsBeforeSleep; ++spin) {
      Pause();
      now = generation_.load(std::memory_order_acquire);
    }
    if (now == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
      now = generation_.load(std::memory_order_acquire);
    }
    seen = now;
    if (stop_) return;
    const unsigned pieces = pieces_;
    if (index < pieces) {
      const auto [begin, end] = Piece(n_, pieces, index);
      (*task_)(begin, end);
      pending_.fetch_sub(1, std::memory_order_acq_rel);
    }
  }
}

}  // namespace taxel::train
