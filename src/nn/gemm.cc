#include "nn/gemm.h"

#include <dnnl.h>

#include <atomic>

#include "core/check.h"
#include "nn/dnnl_engine.h"

namespace gth::nn {

namespace {
std::atomic<int64_t> g_flops{0};
}

dnnl::engine& DnnlEngine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

int64_t FlopCount() { return g_flops.load(std::memory_order_relaxed); }
void AddFlops(int64_t flops) { g_flops.fetch_add(flops, std::memory_order_relaxed); }

void Gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
          int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    for (int64_t i = 0; i < m; ++i)
      for (int64_t j = 0; j < n; ++j) c[i * ldc + j] = beta == 0 ? 0 : beta * c[i * ldc + j];
    return;
  }
  dnnl_status_t st = dnnl_sgemm(trans_a ? 'T' : 'N', trans_b ? 'T' : 'N', m, n, k, alpha, a, lda,
                                b, ldb, beta, c, ldc);
  GTH_CHECK(st == dnnl_success) << "dnnl_sgemm failed with status " << static_cast<int>(st)
                                << " for " << m << "x" << n << "x" << k;
  AddFlops(2 * m * n * k);
}

}  // namespace gth::nn
