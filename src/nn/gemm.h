// Matrix products on oneDNN's sgemm (README "Dependencies" says why oneDNN): row-major,
//   C[m, n] = alpha * op(A)[m, k] * op(B)[k, n] + beta * C,   op(X) = X or X^T.
// Called from inside a ParallelFor it runs on the calling thread; otherwise it uses all threads.
//
// Every call adds 2*m*n*k to a process-wide FLOP counter, which the benchmark reads per stage.
#pragma once

#include <cstdint>

namespace gth::nn {

void Gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
          int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc);

// FLOPs executed by Gemm (and reported by other kernels through AddFlops) since start.
int64_t FlopCount();
void AddFlops(int64_t flops);

}  // namespace gth::nn
