// The pre-norm ViT block shared by every model (DINOv2, VGGT's frame/global blocks and camera
// trunk, Pi3's decoder, MegaLoc's backbone):
//   x = x + ls1 * proj(Attention(RoPE(qnorm(q)), RoPE(knorm(k)), v)),  q,k,v = qkv(norm1(x))
//   x = x + ls2 * fc2(GELU(fc1(norm2(x))))
// (ref: vggt/layers/block.py, vggt/layers/attention.py). Which tokens attend to which is given by
// an AttentionLayout, so frame, dense-global and GoToHunt's sparse attention are one code path.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/tensor.h"
#include "nn/attention.h"
#include "nn/linear_bf16.h"
#include "nn/rope.h"
#include "nn/workspace.h"

namespace gth::nn {

// Weights of one block. Optional parts are left undefined (numel() == 0): q/k norms (no
// qk-norm), qkv/proj/fc biases, LayerScale gammas.
struct BlockWeights {
  Tensor norm1_w, norm1_b;
  Tensor qkv_w, qkv_b;        // [3C, C], [3C]: rows q | k | v
  Tensor q_norm_w, q_norm_b;  // [head_dim]
  Tensor k_norm_w, k_norm_b;
  Tensor proj_w, proj_b;  // [C, C]
  Tensor ls1;             // [C]
  Tensor norm2_w, norm2_b;
  Tensor fc1_w, fc1_b;  // [hidden, C]
  Tensor fc2_w, fc2_b;  // [C, hidden]
  Tensor ls2;
  // Optional bf16 copies of the four large products (PrepareBf16); used instead of the float32
  // weights, which are then released (empty tensors).
  std::shared_ptr<const LinearBf16> qkv_bf16, proj_bf16, fc1_bf16, fc2_bf16;
  // Output features of qkv (3C) and fc1 (hidden), whichever copy holds them.
  int64_t qkv_out() const;
  int64_t hidden() const;
};

// Replaces a block's qkv, proj, fc1 and fc2 weights by bf16 copies: the float32 tensors are
// released (and a memory-mapped checkpoint's pages advised out), so the block holds them in bf16
// only.
void PrepareBf16(BlockWeights* w);

// y[rows, :] (stride ldy) = x W[out_begin:out_end]^T + b[out_begin:out_end], on the bf16 copy when
// there is one (w may then be empty).
void Project(const Tensor& w, const Tensor& b, const LinearBf16* bf16, const float* x, int64_t rows, int64_t ldx,
             float* y, int64_t ldy, int64_t out_begin, int64_t out_end);

struct BlockConfig {
  int heads = 16;
  float norm_eps = 1e-5f;     // norm1 / norm2
  float qk_norm_eps = 1e-5f;  // q_norm / k_norm (if present)
};

// Which keys each query token sees, in the token order of the block's input x [T, C].
struct AttentionLayout {
  // true: every group's keys are exactly its own query rows (frame attention); the block is then
  // computed group by group and `kv_tokens` is unused.
  bool local = false;
  // Tokens whose keys/values are computed, in K/V row order (non-local layouts).
  std::vector<int64_t> kv_tokens;
  // Query groups; KeyRanges index rows of the K/V arrays (kv_tokens order).
  std::vector<AttentionGroup> groups;
  // Replace attention by the plain mean of V over each group's keys (uniform weights; the
  // method's mean-pooling ablation). Non-local layouts only.
  bool mean_pool = false;
  // Keys and values given instead of computed from x: rows [n, 2C] = k | v after k-norm and
  // RoPE, e.g. other frames' cached ones (kv_tokens must then be empty; KeyRanges index them).
  const Tensor* external_kv = nullptr;
  // When set, receives the K/V rows the block computed ([kv_tokens, 2C], the external_kv form).
  Tensor* capture_kv = nullptr;
  // external_kv and capture_kv in the bf16 kernel's packed form instead ([rows padded to its tile,
  // C] floats holding a PackedKv of the block's heads; every group then sees all of them, one
  // range {0, rows}): the anchor cache under --bf16 (hunt::AnchorCachePackedHeads).
  bool kv_packed = false;

  // Each consecutive run of `tokens_per_group` tokens attends to itself.
  static AttentionLayout Local(int64_t num_tokens, int64_t tokens_per_group);
  // All tokens attend to all tokens.
  static AttentionLayout Dense(int64_t num_tokens);
  // Keys this layout computes per query token, summed over groups (for cost accounting).
  int64_t NumScorePairs() const;
};

// Applies the block in place to x [T, C]. `pos` (may be null: no RoPE) holds (y, x) per token,
// [T][2]; `rope` must be given iff pos is. Temporaries come from `workspace` (null: a local one).
void RunBlock(const BlockWeights& w, const BlockConfig& config, const AttentionLayout& layout,
              const Rope2d* rope, const int32_t* pos, Tensor* x, Workspace* workspace = nullptr);

}  // namespace gth::nn
