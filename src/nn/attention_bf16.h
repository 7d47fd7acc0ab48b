// The bf16 attention kernel (AttentionArgs::bf16): one block of queries of one head against one
// group's keys, both products on AVX512-BF16 dot-product instructions with float32 accumulation
// and the online softmax fused between them, so a block's scores and weights never leave the
// core's caches and no library call sits in the inner loop (oneDNN's matmul on 128 x 512 x 64
// pieces ran at half the bf16 rate). Keys and values are read from panels packed once per head:
//   keys   [tiles][d/2][16][2]: tile t, pair p, lane l = (k[16t+l][2p], k[16t+l][2p+1])
//   values [pairs][d][2]:       pair m, column c    = (v[2m][c],      v[2m+1][c])
// the key count padded with zero keys to a multiple of 16 (masked out of the softmax).
#pragma once

#include <cstdint>

namespace gth::nn {

constexpr int64_t kBf16KeyTile = 16;
// Queries per call at most.
constexpr int64_t kBf16QueryBlock = 128;

inline int64_t PaddedKeyCount(int64_t keys) { return (keys + kBf16KeyTile - 1) / kBf16KeyTile * kBf16KeyTile; }

// Whether the CPU has AVX512-BF16 (CPUID) and the OS saves AVX-512 state.
bool CpuHasAvx512Bf16();

// Float32 -> bf16 on the conversion instruction (round to nearest even; denormals to zero, as the
// instruction does): n values. Needs CpuHasAvx512Bf16().
void ConvertToBf16Avx512(const float* src, int64_t n, uint16_t* dst);

// Whether the kernel runs here: the CPU has AVX512-BF16 (and the OS saves AVX-512 state), and
// head_dim is 32, 64 (every model's transformer) or 128 (VGGT's camera trunk). Otherwise the
// attention stays float32 under --bf16.
bool Bf16AttentionKernelRuns(int head_dim);

// Packs the keys and values of rows[0, n) (k + rows[j] * ldk: one head's d columns, float32)
// into the layouts above (PaddedKeyCount(n) * d bf16 each). Needs Bf16AttentionKernelRuns(d).
void PackBf16Panels(const float* k, int64_t ldk, const float* v, int64_t ldv, const int64_t* rows, int64_t n, int d,
                    uint16_t* keys, uint16_t* values);

struct Bf16AttentionBlock {
  const float* q = nullptr;  // rows x head_dim, stride ldq (rounded to bf16 here)
  int64_t ldq = 0;
  int64_t rows = 0;                  // 1 .. kBf16QueryBlock
  const uint16_t* keys = nullptr;    // packed as above
  const uint16_t* values = nullptr;  // packed as above
  int64_t count = 0;                 // keys (before padding), >= 1
  float scale = 0.125f;  // > 0
  float* out = nullptr;  // rows x head_dim, stride ldo
  int64_t ldo = 0;
  int head_dim = 64;
};

// out = softmax(scale * q k^T) v. Needs Bf16AttentionKernelRuns(head_dim). Thread-safe (scratch
// is per thread).
void RunBf16AttentionBlock(const Bf16AttentionBlock& block);

}  // namespace gth::nn
