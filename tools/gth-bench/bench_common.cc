#include "bench_common.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "core/timer.h"
#include "nn/gemm.h"
#include "nn/linear_bf16.h"

namespace gth::bench {

double MeasureGemmPeak(int n, int reps) {
  std::vector<float> a(static_cast<size_t>(n) * n, 0.5f), b(a.size(), 0.25f), c(a.size());
  const double best = BestSeconds(reps, [&] {
    nn::Gemm(false, true, n, n, n, 1.0f, a.data(), n, b.data(), n, 0.0f, c.data(), n);
  });
  return 2.0 * n * n * n / best / 1e9;
}

double MeasureBf16GemmPeak(int n, int reps) {
  std::vector<float> a(static_cast<size_t>(n) * n, 0.5f), c(a.size());
  std::vector<uint16_t> ab(a.size());
  nn::ConvertToBf16(a.data(), n * static_cast<int64_t>(n), ab.data());
  const double best = BestSeconds(reps, [&] {
    nn::MatmulBf16(true, n, n, n, 1.0f, ab.data(), n, ab.data(), n, false, c.data(), n);
  });
  return 2.0 * n * n * n / best / 1e9;
}

void PrintEnvironment(int threads) {
  const char* core = std::getenv("OPENBLAS_CORETYPE");
  std::printf("threads: %d   OPENBLAS_CORETYPE: %s (GEMM is oneDNN's, which ignores it)\n", threads,
              core ? core : "(unset)");
}

std::unique_ptr<hunt::GlobalAttentionPlanner> MakePaperPlanner(int frames, int k, int sigma, int global_layers,
                                                               const nn::BlockConfig& block) {
  Eigen::MatrixXf sim(frames, frames);
  for (int i = 0; i < frames; ++i)
    for (int j = 0; j < frames; ++j) sim(i, j) = std::exp(-std::abs(i - j) / 10.0f);
  return std::make_unique<hunt::GlobalAttentionPlanner>(hunt::HuntOptions::Paper(k, sigma, 2, 9, -1, global_layers),
                                                        sim, global_layers, block);
}

}  // namespace gth::bench
