#include "nn/attention.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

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

TEST(AttentionLayout, ScorePairCounts) {
  EXPECT_EQ(AttentionLayout::Dense(10).NumScorePairs(), 100);
  EXPECT_EQ(AttentionLayout::Local(10, 5).NumScorePairs(), 50);
}

}  // namespace
}  // namespace gth::nn
