// Optional bf16 path for the large matrix products (this CPU class has AVX512-BF16): weights are
// converted once to bf16, activations are rounded to bf16 per call, products accumulate in float32
// (oneDNN matmul) and the output is float32. Off by default; the float32 path is the reference and
// docs/performance.md states the measured error of this one against it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/tensor.h"

namespace gth::nn {

class LinearBf16 {
 public:
  LinearBf16() = default;
  // w [out, in], b [out] (may be undefined). The weights are held in the blocked layout oneDNN's
  // bf16 matmul chooses for them where that layout keeps every 64 output features contiguous
  // (the transformer's shapes run 1.3x as fast as from row-major weights on a Zen 5), row-major
  // otherwise.
  LinearBf16(const Tensor& w, const Tensor& b);
  bool empty() const { return weights_.empty(); }
  int64_t in() const { return in_; }
  int64_t out() const { return out_; }
  // y[rows, :] (stride ldy) = x[rows, :] (stride ldx) W^T + b, using output features
  // [out_begin, out_end) only (a sub-block of the rows of W, e.g. the k and v part of qkv); with
  // blocked weights both ends fall on multiples of 64 (or out).
  void Forward(const float* x, int64_t rows, int64_t ldx, float* y, int64_t ldy, int64_t out_begin,
               int64_t out_end) const;

 private:
  std::vector<uint16_t> weights_;  // blocked, or [out, in] row-major
  bool blocked_ = false;
  int64_t padded_in_ = 0;  // the blocked layout's input features (in, rounded up to its block)
  std::vector<float> bias_;
  int64_t in_ = 0, out_ = 0;
};

// Whether oneDNN can run this path on this CPU (it needs AVX-512: AVX512-BF16 natively, or
// AVX512-Core, where oneDNN emulates bf16). When not, *why says what the CPU lacks, in one line.
// Checked once by creating a small bf16 matmul; ONEDNN_MAX_CPU_ISA lowers what oneDNN uses.
bool Bf16MatmulSupported(std::string* why = nullptr);
// Throws gth::Error ("<what>: <why>") when Bf16MatmulSupported() is false.
void RequireBf16Matmul(const std::string& what);

// This CPU's rate for float32 and bf16 products (GFLOP/s on one thread, the best of 512 x 1024 x
// 1024 products alternating for 0.3 s after a warm-up), measured once per process on a thread of
// its own, and the bf16 product's largest
// deviation from the float32 one relative to its largest value. AVX512-BF16 is not faster
// everywhere: where a bf16 dot product instruction does no more work per cycle than two float32
// FMAs and there is no AMX, the bf16 path only adds conversions (an Intel Xeon of 2026-12-20 ran
// these products at 0.6 to 0.75x the float32 rate; Zen 4 ran the encoder's at 1.45x). Needs
// Bf16MatmulSupported().
struct Bf16Rates {
  double f32_gflops = 0, bf16_gflops = 0, max_relative_error = 0;
};
const Bf16Rates& MeasureBf16Rates();
// A one-line warning for `what` (e.g. "--bf16") when the measured bf16 rate is below the
// float32 one; empty otherwise. Needs Bf16MatmulSupported().
std::string Bf16SlowerWarning(const std::string& what);

// c[m, n] = alpha * a[m, k] op(b) + bias (+ c when accumulate): a, b bf16 row-major with leading
// dims, op(b) = b [k, n] or, trans_b, b^T with b [n, k]; bias [n] float32 or null; float32
// accumulation and output. Inside a ParallelFor it runs on the calling thread, otherwise on all
// threads (LinearBf16); oneDNN primitives cached per thread and shape.
// Needs Bf16MatmulSupported().
void MatmulBf16(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const uint16_t* a, int64_t lda,
                const uint16_t* b, int64_t ldb, bool accumulate, float* c, int64_t ldc, const float* bias = nullptr);

// Float32 -> bf16, round to nearest even (n values): on the conversion instruction where the CPU
// has AVX512-BF16 (which takes denormals as zero), in scalar code elsewhere.
void ConvertToBf16(const float* src, int64_t n, uint16_t* dst);

}  // namespace gth::nn
