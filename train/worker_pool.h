// Fork-join parallelism for one training step at batch 1. A range [0, n) is always cut into the
// same contiguous pieces for a given thread count, and layers give every piece its own outputs
// (never a shared sum), so a step computes the same bits on 1 thread as on 8.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace taxel::train {

class WorkerPool {
 public:
  explicit WorkerPool(unsigned threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  unsigned size() const { return static_cast<unsigned>(workers_.size()) + 1; }

  // Runs fn(begin, end) over disjoint pieces covering [0, n), the caller taking the first; returns
  // when all are done. Pieces smaller than `grain` are not made (small n runs on the caller).
  void For(size_t n, const std::function<void(size_t begin, size_t end)>& fn, size_t grain = 1);

 private:
  void Work(unsigned index);

  std::vector<std::thread> workers_;
  std::mutex mutex_;  // only for sleeping and waking; the hand-off itself is the atomics
  std::condition_variable start_;
  // Written by the caller before it bumps generation_ (release), read by workers after (acquire).
  const std::function<void(size_t, size_t)>* task_ = nullptr;
  size_t n_ = 0;
  unsigned pieces_ = 0;
  bool stop_ = false;
  std::atomic<uint64_t> generation_{0};
  std::atomic<unsigned> pending_{0};  // worker pieces still running
};

// pool->For, or fn(0, n) on the caller's thread when there is no pool.
template <class Fn>
void ParallelFor(WorkerPool* pool, size_t n, Fn&& fn, size_t grain = 1) {
  if (pool == nullptr) {
    if (n > 0) fn(size_t{0}, n);
    return;
  }
  pool->For(n, std::function<void(size_t, size_t)>(fn), grain);
}

// Piece `index` of `pieces` over [0, n): the same cut for every caller.
inline std::pair<size_t, size_t> Piece(size_t n, unsigned pieces, unsigned index) {
  return {n * index / pieces, n * (index + 1) / pieces};
}

}  // namespace taxel::train
