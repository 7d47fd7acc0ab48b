// Multi-head scaled-dot-product attention that never materialises more than one block of the
// score matrix: queries are processed in blocks of kQueryBlock rows against keys in blocks of
// kKeyBlock rows with an online (running max / running sum) softmax, so memory is
// O(block * block) per thread, not O(queries * keys). The keys and values are first copied per
// head into contiguous panels (a few heads at a time, within a fixed budget): the products then
// stream unit-stride rows instead of one 256-byte piece per 8 KB row.
//
// Queries are split into groups; every query of a group attends to the union of the group's key
// ranges (rows of the K/V arrays). Frame attention is one group per frame; dense global attention
// one group with all keys; GoToHunt's sparse attention one group whose keys are the anchor
// frames' tokens, gathered once per layer.
#pragma once

#include <cstdint>
#include <vector>

namespace gth::nn {

struct KeyRange {
  int64_t begin = 0;  // first row in K/V
  int64_t count = 0;
};

struct AttentionGroup {
  int64_t q_begin = 0;  // query rows [q_begin, q_end)
  int64_t q_end = 0;
  std::vector<KeyRange> keys;
};

// Keys and values of `rows` rows in the bf16 kernel's per-head layout (nn/attention_bf16.h), packed
// once and attended by many queries: the anchor cache under --bf16, half the bytes of float32.
// A view: `data` points into storage the owner keeps (floats() floats of it).
struct PackedKv {
  int heads = 0, head_dim = 0;
  int64_t rows = 0, padded = 0;  // keys, and keys padded to the kernel's tile
  uint16_t* data = nullptr;      // [heads][keys: padded * head_dim | values: padded * head_dim]
  uint16_t* keys(int h) const { return data + 2 * static_cast<int64_t>(h) * padded * head_dim; }
  uint16_t* values(int h) const { return keys(h) + padded * head_dim; }
  int64_t floats() const;
};

// The PackedKv of `rows` rows held in `storage` (PackedKvFloats() floats).
PackedKv PackedKvView(float* storage, int64_t rows, int heads, int head_dim);
// Packs K|V rows [rows, 2C] (after k-norm and RoPE, the AttentionLayout::external_kv form) into
// `storage` (PackedKvFloats() floats).
PackedKv PackKv(const float* kv, int64_t rows, int heads, int head_dim, float* storage);
int64_t PackedKvFloats(int64_t rows, int heads, int head_dim);
// Whether AttentionArgs::bf16 runs the bf16 kernel for this head width on this CPU (AVX512-BF16;
// head_dim 32, 64 or 128). Where not, the attention stays float32.
bool Bf16AttentionRuns(int head_dim);

// Row-major operands: head h uses columns [h*head_dim, (h+1)*head_dim) of each row.
struct AttentionArgs {
  const float* q = nullptr;
  int64_t ldq = 0;
  const float* k = nullptr;
  int64_t ldk = 0;
  const float* v = nullptr;
  int64_t ldv = 0;
  float* out = nullptr;
  int64_t ldo = 0;
  int heads = 1;
  int head_dim = 64;
  float scale = 0.125f;  // usually 1/sqrt(head_dim)
  // Both products in bf16 (q, k, v and the softmax weights rounded to bf16) with float32
  // accumulation and softmax, where Bf16AttentionRuns(head_dim); float32 elsewhere.
  bool bf16 = false;
  // Keys and values already packed (instead of k and v; bf16 only, Bf16AttentionRuns): every
  // group then attends to all of them, as one range {0, packed->rows}.
  const PackedKv* packed = nullptr;
  // Bytes of packed K/V panels held at once: heads are packed and run this many bytes at a time
  // (never fewer heads than keep every thread busy).
  int64_t panel_budget_bytes = int64_t{64} << 20;
};

// out[i] = softmax(scale * q[i] k[J]^T) v[J] per head, J = the keys of i's group.
// Groups with no keys produce zeros.
void MultiHeadAttention(const AttentionArgs& args, const std::vector<AttentionGroup>& groups);

}  // namespace gth::nn
