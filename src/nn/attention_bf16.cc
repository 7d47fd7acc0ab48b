#include "nn/attention_bf16.h"

#include <cpuid.h>
// GCC 12 reports the self-initialised `undefined` operands inside its AVX-512 intrinsics as
// maybe-uninitialized when they are compiled through a target attribute, where they are inlined:
// so for the whole file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/workspace.h"

// Only the functions marked so use AVX-512 instructions, whatever the build's -march: the rest of
// the program runs on a CPU without them, and the kernel is entered only after the check below.
#define GTH_AVX512_BF16 __attribute__((target("avx512f,avx512bw,avx512dq,avx512vl,avx512bf16")))

namespace gth::nn {

namespace {

constexpr int kRows = 8;              // queries per register tile (8 x 32 float accumulators)
constexpr int64_t kKeyBlock = 256;    // keys per online-softmax step: 256 x d bf16 of K and V stay in L1/L2
constexpr float kLog2e = 1.4426950408889634f;

bool CpuFeatures() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & (1u << 27))) return false;  // OSXSAVE
  unsigned lo = 0, hi = 0;
  __asm__("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  if ((lo & 0xe6u) != 0xe6u) return false;  // the OS saves SSE, AVX, opmask and ZMM state
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return false;
  const unsigned need = (1u << 16) | (1u << 17) | (1u << 30) | (1u << 31);  // F, DQ, BW, VL
  if ((b & need) != need || a < 1) return false;
  if (!__get_cpuid_count(7, 1, &a, &b, &c, &d)) return false;
  return (a & (1u << 5)) != 0;  // AVX512_BF16
}

GTH_AVX512_BF16 inline __m512bh AsBf16(__m512i v) { return reinterpret_cast<__m512bh&>(v); }

// A pair of bf16 values as one broadcast dword.
GTH_AVX512_BF16 inline __m512bh BroadcastPair(const uint16_t* p) {
  int32_t pair;
  std::memcpy(&pair, p, sizeof(pair));
  return AsBf16(_mm512_set1_epi32(pair));
}

// 2^x for x <= 0: Taylor series of degree 5 on [-1/2, 1/2] (relative error below 3e-6, far
// under the bf16 rounding of the weights it makes), the exponent applied by vscalefps; x below
// -150 gives 0.
GTH_AVX512_BF16 inline __m512 Exp2(__m512 x) {
  x = _mm512_max_ps(x, _mm512_set1_ps(-150.0f));
  const __m512 n = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m512 f = _mm512_sub_ps(x, n);
  __m512 p = _mm512_set1_ps(1.3333558146428443e-3f);
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(9.6181291076284772e-3f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(5.5504108664821580e-2f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(2.4022650695910071e-1f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(6.9314718055994531e-1f));
  p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(p, n);
}

// The first n of 16 lanes.
inline __mmask16 LaneMask(int64_t n) {
  return n >= 16 ? __mmask16(0xffff) : n <= 0 ? __mmask16(0) : static_cast<__mmask16>((1u << n) - 1u);
}

// scores[r][0, 16T) = q[r] . keys of T consecutive tiles, for kRows queries (bf16 rows of D); the
// rows' maxima over the first `valid` keys folded into mx.
template <int D, int T>
GTH_AVX512_BF16 inline void ScoreTiles(const uint16_t* q, const uint16_t* keys, int64_t valid, float* scores,
                                       __m512* mx) {
  __m512 acc[kRows][T];
  for (int r = 0; r < kRows; ++r)
    for (int t = 0; t < T; ++t) acc[r][t] = _mm512_setzero_ps();
  for (int p = 0; p < D / 2; ++p) {
    __m512bh k[T];
    for (int t = 0; t < T; ++t) k[t] = AsBf16(_mm512_loadu_si512(keys + t * kBf16KeyTile * D + p * 32));
    for (int r = 0; r < kRows; ++r) {
      const __m512bh a = BroadcastPair(q + r * D + 2 * p);
      for (int t = 0; t < T; ++t) acc[r][t] = _mm512_dpbf16_ps(acc[r][t], a, k[t]);
    }
  }
  for (int r = 0; r < kRows; ++r)
    for (int t = 0; t < T; ++t) {
      _mm512_store_ps(scores + r * kKeyBlock + t * 16, acc[r][t]);
      mx[r] = _mm512_mask_max_ps(mx[r], LaneMask(valid - 16 * t), mx[r], acc[r][t]);
    }
}

// o[r] = o[r] * corr[r] + weights[r] . values, for kRows rows, nk keys (a multiple of 16).
template <int D>
GTH_AVX512_BF16 inline void AccumulateValues(const uint16_t* weights, const uint16_t* values, int64_t nk,
                                             const float* corr, float* o) {
  for (int h = 0; h < D / 32; ++h) {
    __m512 acc[kRows][2];
    for (int r = 0; r < kRows; ++r) {
      const __m512 c = _mm512_set1_ps(corr[r]);
      acc[r][0] = _mm512_mul_ps(_mm512_load_ps(o + r * D + h * 32), c);
      acc[r][1] = _mm512_mul_ps(_mm512_load_ps(o + r * D + h * 32 + 16), c);
    }
    for (int64_t m = 0; m < nk / 2; ++m) {
      const uint16_t* v = values + m * 2 * D + h * 64;
      const __m512bh v0 = AsBf16(_mm512_loadu_si512(v)), v1 = AsBf16(_mm512_loadu_si512(v + 32));
      for (int r = 0; r < kRows; ++r) {
        const __m512bh a = BroadcastPair(weights + r * kKeyBlock + 2 * m);
        acc[r][0] = _mm512_dpbf16_ps(acc[r][0], a, v0);
        acc[r][1] = _mm512_dpbf16_ps(acc[r][1], a, v1);
      }
    }
    for (int r = 0; r < kRows; ++r) {
      _mm512_store_ps(o + r * D + h * 32, acc[r][0]);
      _mm512_store_ps(o + r * D + h * 32 + 16, acc[r][1]);
    }
  }
}

GTH_AVX512_BF16 inline float ReduceMax(__m512 v) {
  __m256 a = _mm256_max_ps(_mm512_castps512_ps256(v), _mm512_extractf32x8_ps(v, 1));
  __m128 b = _mm_max_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
  b = _mm_max_ps(b, _mm_movehl_ps(b, b));
  return _mm_cvtss_f32(_mm_max_ss(b, _mm_movehdup_ps(b)));
}

GTH_AVX512_BF16 inline float ReduceAdd(__m512 v) {
  __m256 a = _mm256_add_ps(_mm512_castps512_ps256(v), _mm512_extractf32x8_ps(v, 1));
  __m128 b = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
  b = _mm_add_ps(b, _mm_movehl_ps(b, b));
  return _mm_cvtss_f32(_mm_add_ss(b, _mm_movehdup_ps(b)));
}

// exp2(sl * s[j..j+16) - max), 0 for padding keys (j + lane >= valid), added into *sum.
GTH_AVX512_BF16 inline __m512 Weights(const float* s, int64_t j, int64_t valid, __m512 sl, __m512 max, __m512* sum) {
  __m512 e = Exp2(_mm512_fmsub_ps(_mm512_load_ps(s + j), sl, max));
  if (j + 16 > valid) e = _mm512_maskz_mov_ps(LaneMask(valid - j), e);
  *sum = _mm512_add_ps(*sum, e);
  return e;
}

// One step of the online softmax for kRows rows of raw scores (nk of them, `valid` real keys,
// block maxima bmax, all before the scale sl = scale * log2(e)): running max m and sum l updated,
// corr = exp2(old max - new max), weights = bf16 exp2(sl * s - max).
GTH_AVX512_BF16 inline void SoftmaxStep(const float* scores, int64_t nk, int64_t valid, const __m512* bmax, float sl,
                                        float* m, float* l, float* corr, uint16_t* weights) {
  for (int r = 0; r < kRows; ++r) {
    const float* s = scores + r * kKeyBlock;
    const float new_max = std::max(m[r], sl * ReduceMax(bmax[r]));
    corr[r] = std::exp2(m[r] - new_max);  // 0 on the first block (m = -inf)
    m[r] = new_max;
    const __m512 vmax = _mm512_set1_ps(new_max), vsl = _mm512_set1_ps(sl);
    __m512 sum = _mm512_setzero_ps();
    uint16_t* w = weights + r * kKeyBlock;
    int64_t j = 0;
    for (; j + 32 <= nk; j += 32) {
      const __m512 e0 = Weights(s, j, valid, vsl, vmax, &sum), e1 = Weights(s, j + 16, valid, vsl, vmax, &sum);
      __m512bh packed = _mm512_cvtne2ps_pbh(e1, e0);
      _mm512_storeu_si512(w + j, reinterpret_cast<__m512i&>(packed));
    }
    if (j < nk) {
      __m256bh packed = _mm512_cvtneps_pbh(Weights(s, j, valid, vsl, vmax, &sum));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(w + j), reinterpret_cast<__m256i&>(packed));
    }
    l[r] = l[r] * corr[r] + ReduceAdd(sum);
  }
}

// Rounds d floats to bf16 pairs: d / 2 dwords into dst.
template <int D>
GTH_AVX512_BF16 inline void RoundRow(const float* src, __m512i* dst) {
  for (int c = 0; c < D; c += 32) {
    __m512bh packed = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + c + 16), _mm512_loadu_ps(src + c));
    dst[c / 32] = reinterpret_cast<__m512i&>(packed);
  }
}

template <int D>
GTH_AVX512_BF16 void RunBlock(const Bf16AttentionBlock& b) {
  thread_local Workspace ws;
  const int64_t rows = (b.rows + kRows - 1) / kRows * kRows;
  auto* q = reinterpret_cast<uint16_t*>(ws.Get(0, rows * D / 2));
  float* o = ws.Get(1, rows * D);
  float* m = ws.Get(2, rows);
  float* l = ws.Get(3, rows);
  float* corr = ws.Get(4, kRows);
  float* scores = ws.Get(5, kRows * kKeyBlock);
  auto* weights = reinterpret_cast<uint16_t*>(ws.Get(6, kRows * kKeyBlock / 2));
  for (int64_t r = 0; r < b.rows; ++r) RoundRow<D>(b.q + r * b.ldq, reinterpret_cast<__m512i*>(q + r * D));
  std::fill(q + b.rows * D, q + rows * D, uint16_t{0});  // the last tile's missing queries
  std::fill(o, o + rows * D, 0.0f);
  std::fill(m, m + rows, -std::numeric_limits<float>::infinity());
  std::fill(l, l + rows, 0.0f);
  const float sl = b.scale * kLog2e;
  const int64_t padded = PaddedKeyCount(b.count);
  for (int64_t k0 = 0; k0 < padded; k0 += kKeyBlock) {
    const int64_t nk = std::min(kKeyBlock, padded - k0);
    const int64_t valid = std::min(nk, b.count - k0);
    const uint16_t* keys = b.keys + k0 * D;      // k0 / 16 tiles of 16 * D
    const uint16_t* values = b.values + k0 * D;  // k0 / 2 pairs of 2 * D
    for (int64_t r0 = 0; r0 < rows; r0 += kRows) {
      const uint16_t* qr = q + r0 * D;
      __m512 bmax[kRows];
      for (__m512& v : bmax) v = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
      int64_t t = 0;
      for (; t + 2 * kBf16KeyTile <= nk; t += 2 * kBf16KeyTile)
        ScoreTiles<D, 2>(qr, keys + t * D, valid - t, scores + t, bmax);
      if (t < nk) ScoreTiles<D, 1>(qr, keys + t * D, valid - t, scores + t, bmax);
      SoftmaxStep(scores, nk, valid, bmax, sl, m + r0, l + r0, corr, weights);
      AccumulateValues<D>(weights, values, nk, corr, o + r0 * D);
    }
  }
  for (int64_t r = 0; r < b.rows; ++r) {
    const float inv = 1.0f / l[r];  // l >= 1: the row's maximum contributes exp2(0)
    for (int64_t c = 0; c < D; ++c) b.out[r * b.ldo + c] = o[r * D + c] * inv;
  }
}

template <int D>
GTH_AVX512_BF16 void Pack(const float* k, int64_t ldk, const float* v, int64_t ldv, const int64_t* rows, int64_t n,
                          int64_t t0, int64_t t1, uint16_t* keys, uint16_t* values) {
  // Interleaves two rows' bf16 values column by column: (a[c], b[c]) for 16 columns per half.
  const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8, 39, 7, 38, 6, 37, 5,
                                      36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
  const __m512i hi = _mm512_add_epi16(lo, _mm512_set1_epi16(16));
  const __m512i pair_stride = _mm512_mullo_epi32(_mm512_set_epi32(15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0),
                                          _mm512_set1_epi32(kBf16KeyTile));
  for (int64_t t = t0; t < t1; ++t) {
    uint16_t* kt = keys + t * kBf16KeyTile * D;
    for (int64_t j0 = t * kBf16KeyTile; j0 < (t + 1) * kBf16KeyTile; j0 += 2) {
      __m512i kr[2][D / 32], vr[2][D / 32];
      for (int s = 0; s < 2; ++s) {
        if (j0 + s < n) {
          RoundRow<D>(k + rows[j0 + s] * ldk, kr[s]);
          RoundRow<D>(v + rows[j0 + s] * ldv, vr[s]);
        } else {
          for (int c = 0; c < D / 32; ++c) kr[s][c] = vr[s][c] = _mm512_setzero_si512();
        }
        // keys: pair p of key j at [p][j % 16] of the tile (dword index 16 p + lane).
        const int64_t l = (j0 + s) % kBf16KeyTile;
        for (int c = 0; c < D / 32; ++c)
          _mm512_i32scatter_epi32(reinterpret_cast<int*>(kt) + c * 16 * kBf16KeyTile + l, pair_stride, kr[s][c], 4);
      }
      // values: [pair j0 / 2][column][2].
      uint16_t* vp = values + (j0 / 2) * 2 * D;
      for (int c = 0; c < D / 32; ++c) {
        _mm512_storeu_si512(vp + c * 64, _mm512_permutex2var_epi16(vr[0][c], lo, vr[1][c]));
        _mm512_storeu_si512(vp + c * 64 + 32, _mm512_permutex2var_epi16(vr[0][c], hi, vr[1][c]));
      }
    }
  }
}

}  // namespace

void PackBf16Panels(const float* k, int64_t ldk, const float* v, int64_t ldv, const int64_t* rows, int64_t n, int d,
                    uint16_t* keys, uint16_t* values) {
  GTH_CHECK(Bf16AttentionKernelRuns(d)) << "bf16 attention kernel: head_dim " << d;
  const int64_t tiles = PaddedKeyCount(n) / kBf16KeyTile;
  ParallelFor(tiles, 8, [&](int64_t t0, int64_t t1) {
    switch (d) {
      case 32: return Pack<32>(k, ldk, v, ldv, rows, n, t0, t1, keys, values);
      case 64: return Pack<64>(k, ldk, v, ldv, rows, n, t0, t1, keys, values);
      default: return Pack<128>(k, ldk, v, ldv, rows, n, t0, t1, keys, values);
    }
  });
}

bool CpuHasAvx512Bf16() {
  static const bool cpu = CpuFeatures();
  return cpu;
}

GTH_AVX512_BF16 void ConvertToBf16Avx512(const float* src, int64_t n, uint16_t* dst) {
  int64_t i = 0;
  for (; i + 32 <= n; i += 32) {
    __m512bh packed = _mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + i + 16), _mm512_loadu_ps(src + i));
    _mm512_storeu_si512(dst + i, reinterpret_cast<__m512i&>(packed));
  }
  if (i < n) {  // the last 1 to 31 values, masked
    const __mmask16 lo = LaneMask(n - i), hi = LaneMask(n - i - 16);
    __m512bh packed = _mm512_cvtne2ps_pbh(_mm512_maskz_loadu_ps(hi, src + i + 16), _mm512_maskz_loadu_ps(lo, src + i));
    _mm512_mask_storeu_epi16(dst + i, (static_cast<__mmask32>(hi) << 16) | lo, reinterpret_cast<__m512i&>(packed));
  }
}

bool Bf16AttentionKernelRuns(int head_dim) {
  const bool cpu = CpuHasAvx512Bf16();
  return cpu && (head_dim == 32 || head_dim == 64 || head_dim == 128);
}

void RunBf16AttentionBlock(const Bf16AttentionBlock& b) {
  GTH_CHECK(b.rows >= 1 && b.rows <= kBf16QueryBlock && b.count >= 1 && b.scale > 0);
  GTH_CHECK(Bf16AttentionKernelRuns(b.head_dim)) << "bf16 attention kernel: head_dim " << b.head_dim;
  switch (b.head_dim) {
    case 32: return RunBlock<32>(b);
    case 64: return RunBlock<64>(b);
    case 128: return RunBlock<128>(b);
    default: GTH_CHECK(false) << "bf16 attention kernel: head_dim " << b.head_dim;
  }
}

}  // namespace gth::nn
