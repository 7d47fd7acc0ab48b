#include "nn/attention.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <utility>

#include "nn/linear_bf16.h"
#include "nn/transformer.h"
#include "test_util.h"

namespace gth::nn {
namespace {

using gth::testing::RandomNormal;

// softmax(scale q k^T) v computed directly, per head, over the given key rows.
Tensor NaiveAttention(const Tensor& q, const Tensor& k, const Tensor& v, int heads,
                      const std::vector<int64_t>& key_rows) {
  const int64_t nq = q.dim(0), c = q.dim(1), d = c / heads;
  Tensor out({nq, c});
  for (int h = 0; h < heads; ++h)
    for (int64_t i = 0; i < nq; ++i) {
      std::vector<double> s;
      double mx = -1e300;
      for (int64_t j : key_rows) {
        double dot = 0;
        for (int64_t e = 0; e < d; ++e) dot += q[i * c + h * d + e] * k[j * c + h * d + e];
        s.push_back(dot / std::sqrt(static_cast<double>(d)));
        mx = std::max(mx, s.back());
      }
      double sum = 0;
      for (double& x : s) sum += (x = std::exp(x - mx));
      for (int64_t e = 0; e < d; ++e) {
        double acc = 0;
        for (size_t j = 0; j < key_rows.size(); ++j) acc += s[j] / sum * v[key_rows[j] * c + h * d + e];
        out[i * c + h * d + e] = static_cast<float>(acc);
      }
    }
  return out;
}

TEST(MultiHeadAttention, MatchesNaiveAcrossManyKeyBlocks) {
  // 1300 keys spans three key blocks and 300 queries three query blocks.
  const int heads = 2, d = 16, c = heads * d, nq = 300, nk = 1300;
  Tensor q = RandomNormal({nq, c}, 1, 2.0f), k = RandomNormal({nk, c}, 2), v = RandomNormal({nk, c}, 3);
  Tensor out({nq, c});
  AttentionArgs a;
  a.q = q.data(); a.k = k.data(); a.v = v.data(); a.out = out.data();
  a.ldq = a.ldk = a.ldv = a.ldo = c;
  a.heads = heads; a.head_dim = d; a.scale = 1.0f / std::sqrt(16.0f);
  MultiHeadAttention(a, {{0, nq, {{0, nk}}}});
  std::vector<int64_t> all(nk);
  for (int i = 0; i < nk; ++i) all[i] = i;
  EXPECT_TRUE(testing::TensorNear(out, NaiveAttention(q, k, v, heads, all), 1e-5));
}

// The k and v halves of rows [n, 2C] = k | v.
std::pair<Tensor, Tensor> SplitKv(const Tensor& kv) {
  const int64_t n = kv.dim(0), c = kv.dim(1) / 2;
  Tensor k({n, c}), v({n, c});
  for (int64_t j = 0; j < n; ++j)
    for (int64_t e = 0; e < c; ++e) k[j * c + e] = kv[j * 2 * c + e], v[j * c + e] = kv[j * 2 * c + c + e];
  return {k, v};
}

AttentionArgs Args(const Tensor& q, const Tensor& kv, Tensor* out, int heads) {
  const int64_t c = q.dim(1);
  AttentionArgs a;
  a.q = q.data();
  a.k = kv.data();
  a.v = kv.data() + c;
  a.out = out->data();
  a.ldq = a.ldo = c;
  a.ldk = a.ldv = 2 * c;
  a.heads = heads;
  a.head_dim = static_cast<int>(c / heads);
  a.scale = 1.0f / std::sqrt(static_cast<float>(a.head_dim));
  return a;
}

// Heads packed one at a time (a budget too small for two) give the same bits as all at once, for
// groups whose keys start at an offset, and groups without keys (none, or an empty range) get zeros.
TEST(MultiHeadAttention, PanelChunksDoNotChangeResults) {
  const int heads = 4, c = 4 * 64, nq = 1100, nk = 1500;
  Tensor q = RandomNormal({nq, c}, 11), kv = RandomNormal({nk, 2 * c}, 12);
  const std::vector<AttentionGroup> groups{
      {0, 600, {{500, 700}}}, {600, 1000, {{900, 600}, {0, 100}}}, {1000, 1050, {}}, {1050, 1100, {{7, 0}}}};
  Tensor whole = Tensor::Full({nq, c}, 7.0f), chunked({nq, c});  // stale values must be overwritten
  MultiHeadAttention(Args(q, kv, &whole, heads), groups);
  AttentionArgs a = Args(q, kv, &chunked, heads);
  a.panel_budget_bytes = 1;
  MultiHeadAttention(a, groups);
  for (int64_t i = 0; i < whole.numel(); ++i) ASSERT_EQ(whole[i], chunked[i]) << i;
  for (int64_t i = 1000 * c; i < nq * c; ++i) ASSERT_EQ(whole[i], 0.0f);
  // A call in which no group sees a key.
  Tensor none = Tensor::Full({nq, c}, 7.0f);
  MultiHeadAttention(Args(q, kv, &none, heads), {{0, 10, {{3, 0}}}});
  for (int64_t i = 0; i < 10 * c; ++i) ASSERT_EQ(none[i], 0.0f);
  // Spot-check the first group against the definition (head layout: k | v per row).
  const auto [k, v] = SplitKv(kv);
  std::vector<int64_t> rows;
  for (int64_t j = 500; j < 1200; ++j) rows.push_back(j);
  Tensor q_head = Tensor::Empty({8, c});
  std::copy(q.data(), q.data() + 8 * c, q_head.data());
  const Tensor ref = NaiveAttention(q_head, k, v, heads, rows);
  Tensor first = Tensor::Empty({8, c});
  std::copy(whole.data(), whole.data() + 8 * c, first.data());
  EXPECT_TRUE(testing::TensorNear(first, ref, 1e-5));
}

// The bf16 kernel (q, k, v and the softmax weights in bf16, float32 accumulation and softmax)
// against the float64 definition: within 1% of the output's scale, and not the float32 result
// (it did round). Every head width the kernel takes; key counts off its 16-key tile and its
// 256-key block, query counts off its 8-row tile.
TEST(MultiHeadAttention, Bf16WithinItsBound) {
  if (!Bf16AttentionRuns(64)) GTEST_SKIP() << "this CPU lacks AVX512-BF16: the bf16 attention kernel does not run";
  for (const int d : {32, 64, 128}) {
    SCOPED_TRACE("head_dim " + std::to_string(d));
    const int heads = 2, c = 2 * d, nq = 203, nk = 1300;
    Tensor q = RandomNormal({nq, c}, 13), kv = RandomNormal({nk, 2 * c}, 14);
    Tensor f32({nq, c}), bf16({nq, c});
    const std::vector<AttentionGroup> groups{{0, nq, {{0, nk}}}};
    MultiHeadAttention(Args(q, kv, &f32, heads), groups);
    AttentionArgs a = Args(q, kv, &bf16, heads);
    a.bf16 = true;
    MultiHeadAttention(a, groups);
    const auto [k, v] = SplitKv(kv);
    std::vector<int64_t> all(nk);
    for (int i = 0; i < nk; ++i) all[i] = i;
    const Tensor ref = NaiveAttention(q, k, v, heads, all);
    EXPECT_TRUE(testing::TensorNear(f32, ref, 1e-5));
    EXPECT_TRUE(testing::TensorNear(bf16, ref, 1e-2));
    EXPECT_FALSE(testing::TensorNear(bf16, ref, 1e-4));
  }
}

// The bf16 kernel on groups with several ranges, offsets, empty groups and a head chunk at a
// time: within its bound of the float32 path, the chunking bit for bit; and the keys packed once
// (the anchor cache's form) give the same bits as packed per call.
TEST(MultiHeadAttention, Bf16GroupsChunksAndPackedKeys) {
  if (!Bf16AttentionRuns(64)) GTEST_SKIP() << "this CPU lacks AVX512-BF16: the bf16 attention kernel does not run";
  const int heads = 4, c = 4 * 64, nq = 1100, nk = 1500;
  Tensor q = RandomNormal({nq, c}, 21), kv = RandomNormal({nk, 2 * c}, 22);
  const std::vector<AttentionGroup> groups{
      {0, 600, {{500, 700}}}, {600, 1000, {{900, 600}, {0, 100}}}, {1000, 1050, {}}, {1050, 1100, {{7, 3}}}};
  Tensor f32({nq, c}), whole = Tensor::Full({nq, c}, 7.0f), chunked({nq, c});
  MultiHeadAttention(Args(q, kv, &f32, heads), groups);
  AttentionArgs a = Args(q, kv, &whole, heads);
  a.bf16 = true;
  MultiHeadAttention(a, groups);
  a.out = chunked.data();
  a.panel_budget_bytes = 1;
  MultiHeadAttention(a, groups);
  for (int64_t i = 0; i < whole.numel(); ++i) ASSERT_EQ(whole[i], chunked[i]) << i;
  for (int64_t i = 1000 * c; i < 1050 * c; ++i) ASSERT_EQ(whole[i], 0.0f);
  EXPECT_TRUE(testing::TensorNear(whole, f32, 1e-2));
  EXPECT_FALSE(testing::TensorNear(whole, f32, 1e-4));

  Tensor storage = Tensor::Empty({PackedKvFloats(nk, heads, 64)});
  const PackedKv packed = PackKv(kv.data(), nk, heads, 64, storage.data());
  Tensor from_packed({nq, c}), per_call({nq, c});
  AttentionArgs p = Args(q, kv, &from_packed, heads);
  p.bf16 = true;
  p.packed = &packed;
  MultiHeadAttention(p, {{0, nq, {{0, nk}}}});
  a.out = per_call.data();
  a.panel_budget_bytes = AttentionArgs().panel_budget_bytes;
  MultiHeadAttention(a, {{0, nq, {{0, nk}}}});
  for (int64_t i = 0; i < per_call.numel(); ++i) ASSERT_EQ(from_packed[i], per_call[i]) << i;
}

// Scores far below zero for every key, with padding keys (score 0) in the last tile: the padding
// must not enter the softmax (it would take the maximum, and every real weight would underflow).
// Queries and keys are exact in bf16, so the scores are those of float32.
TEST(MultiHeadAttention, Bf16PaddingKeysDoNotEnterTheSoftmax) {
  if (!Bf16AttentionRuns(64)) GTEST_SKIP() << "this CPU lacks AVX512-BF16: the bf16 attention kernel does not run";
  const int heads = 1, c = 64, nq = 9, nk = 21;
  Tensor q = Tensor::Full({nq, c}, 4.0f), kv = RandomNormal({nk, 2 * c}, 23);
  for (int64_t j = 0; j < nk; ++j)
    for (int64_t e = 0; e < c; ++e) kv[j * 2 * c + e] = -4.0f - 0.125f * static_cast<float>(j % 8);  // -128 - 4 (j % 8)
  Tensor f32({nq, c}), bf16({nq, c});
  MultiHeadAttention(Args(q, kv, &f32, heads), {{0, nq, {{0, nk}}}});
  AttentionArgs a = Args(q, kv, &bf16, heads);
  a.bf16 = true;
  MultiHeadAttention(a, {{0, nq, {{0, nk}}}});
  EXPECT_TRUE(testing::TensorNear(bf16, f32, 2e-2));
}

TEST(MultiHeadAttention, GroupsSeeOnlyTheirKeyRanges) {
  const int heads = 1, d = 8, c = 8, nq = 10, nk = 30;
  Tensor q = RandomNormal({nq, c}, 4), k = RandomNormal({nk, c}, 5), v = RandomNormal({nk, c}, 6);
  Tensor out({nq, c});
  AttentionArgs a;
  a.q = q.data(); a.k = k.data(); a.v = v.data(); a.out = out.data();
  a.ldq = a.ldk = a.ldv = a.ldo = c;
  a.heads = heads; a.head_dim = d; a.scale = 1.0f / std::sqrt(8.0f);
  // Queries 0..4 see keys 0..9 and 20..24; queries 5..9 see keys 10..19.
  MultiHeadAttention(a, {{0, 5, {{0, 10}, {20, 5}}}, {5, 10, {{10, 10}}}});
  std::vector<int64_t> k1, k2;
  for (int i = 0; i < 10; ++i) k1.push_back(i);
  for (int i = 20; i < 25; ++i) k1.push_back(i);
  for (int i = 10; i < 20; ++i) k2.push_back(i);
  Tensor ref1 = NaiveAttention(q, k, v, heads, k1), ref2 = NaiveAttention(q, k, v, heads, k2);
  for (int i = 0; i < nq; ++i)
    for (int e = 0; e < c; ++e)
      EXPECT_NEAR(out[i * c + e], (i < 5 ? ref1 : ref2)[i * c + e], 1e-5);
}

// Mean pooling replaces attention by uniform weights: the same block with the q projection and
// q_norm zeroed (all scores 0, so softmax is uniform) must give the same output, whatever q was.
TEST(RunBlock, MeanPoolEqualsAttentionWithZeroQueries) {
  const int64_t c = 16, t = 12, hidden = 32;
  const int heads = 2;
  BlockWeights w;
  w.norm1_w = RandomNormal({c}, 1, 0.1f);
  w.norm1_b = RandomNormal({c}, 2, 0.1f);
  w.qkv_w = RandomNormal({3 * c, c}, 3, 0.3f);
  w.qkv_b = RandomNormal({3 * c}, 4, 0.1f);
  w.q_norm_w = RandomNormal({c / heads}, 5);
  w.q_norm_b = RandomNormal({c / heads}, 6);
  w.k_norm_w = RandomNormal({c / heads}, 7);
  w.k_norm_b = RandomNormal({c / heads}, 8);
  w.proj_w = RandomNormal({c, c}, 9, 0.3f);
  w.proj_b = RandomNormal({c}, 10, 0.1f);
  w.norm2_w = RandomNormal({c}, 11, 0.1f);
  w.norm2_b = RandomNormal({c}, 12, 0.1f);
  w.fc1_w = RandomNormal({hidden, c}, 13, 0.3f);
  w.fc1_b = RandomNormal({hidden}, 14, 0.1f);
  w.fc2_w = RandomNormal({c, hidden}, 15, 0.3f);
  w.fc2_b = RandomNormal({c}, 16, 0.1f);
  AttentionLayout layout;
  layout.kv_tokens = {0, 1, 2, 6, 7};  // two "anchors" of 3 and 2 tokens
  layout.groups = {{0, 6, {{0, 3}}}, {6, 12, {{0, 5}}}};
  AttentionLayout pooled = layout;
  pooled.mean_pool = true;

  BlockWeights zero_q = w;
  zero_q.qkv_w = w.qkv_w.Clone();
  zero_q.qkv_b = w.qkv_b.Clone();
  for (int64_t i = 0; i < c * c; ++i) zero_q.qkv_w[i] = 0.0f;
  for (int64_t i = 0; i < c; ++i) zero_q.qkv_b[i] = 0.0f;
  zero_q.q_norm_w = Tensor::Full({c / heads}, 0.0f);
  zero_q.q_norm_b = Tensor::Full({c / heads}, 0.0f);

  const Tensor x = RandomNormal({t, c}, 17);
  Tensor a = x.Clone(), b = x.Clone();
  const BlockConfig config{heads, 1e-5f, 1e-5f};
  RunBlock(w, config, pooled, nullptr, nullptr, &a);
  RunBlock(zero_q, config, layout, nullptr, nullptr, &b);
  EXPECT_TRUE(gth::testing::TensorNear(a, b, 1e-5));
  // And it is not the identity: the block changed x.
  EXPECT_FALSE(gth::testing::TensorNear(a, x, 1e-3));
}

TEST(AttentionLayout, ScorePairCounts) {
  EXPECT_EQ(AttentionLayout::Dense(10).NumScorePairs(), 100);
  EXPECT_EQ(AttentionLayout::Local(10, 5).NumScorePairs(), 50);
}

}  // namespace
}  // namespace gth::nn
