// Dense and sparse products for training static models, cut into tiles whose size does not
// depend on the thread count: each tile is one Eigen product of fixed shape, so a step computes
// the same bits on 1 thread as on 8 (threads only change who computes a tile).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ir/model.h"
#include "train/worker_pool.h"

namespace taxel::train {

using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatrixMap = Eigen::Map<RowMajor>;
using ConstMatrixMap = Eigen::Map<const RowMajor>;
using StridedMap = Eigen::Map<RowMajor, 0, Eigen::OuterStride<>>;
using ConstStridedMap = Eigen::Map<const RowMajor, 0, Eigen::OuterStride<>>;

inline constexpr uint32_t kProductTile = 64;

// C[m x n] (+)= A[m x k] * B^T, B is [n x k]: tiles over the columns of C.
void ProductABt(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t m, uint32_t k, uint32_t n,
                bool accumulate);
// C[m x n] (+)= A[m x k] * B, B is [k x n]: tiles over the columns of C.
void ProductAB(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t m, uint32_t k, uint32_t n,
               bool accumulate);
// C[m x n] += A^T * B, A is [k x m], B is [k x n]: tiles over the rows of C (the sum over k,
// the batch, runs whole inside each tile).
void AccumulateAtB(WorkerPool* pool, const float* a, const float* b, float* c, uint32_t k, uint32_t m, uint32_t n);

}  // namespace taxel::train
