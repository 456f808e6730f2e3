#include "train/worker_pool.h"

#include <algorithm>

namespace taxel::train {

WorkerPool::WorkerPool(unsigned threads) {
  for (unsigned i = 1; i < std::max(1u, threads); ++i) workers_.emplace_back([this, i] { Work(i); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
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
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = &fn;
    n_ = n;
    pieces_ = pieces;
    pending_ = pieces - 1;
    ++generation_;
  }
  start_.notify_all();
  const auto [begin, end] = Piece(n, pieces, 0);
  fn(begin, end);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_ == 0; });
  task_ = nullptr;
}

void WorkerPool::Work(unsigned index) {
  uint64_t seen = 0;
  for (;;) {
    const std::function<void(size_t, size_t)>* task;
    size_t n;
    unsigned pieces;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      task = task_, n = n_, pieces = pieces_;
    }
    if (index < pieces) {
      const auto [begin, end] = Piece(n, pieces, index);
      (*task)(begin, end);
    }
    std::lock_guard<std::mutex> lock(mutex_);
    if (index < pieces && --pending_ == 0) done_.notify_one();
  }
}

}  // namespace taxel::train
