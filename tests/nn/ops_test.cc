#include "nn/ops.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nn/gemm.h"
#include "nn/rope.h"
#include "test_util.h"

namespace gth::nn {
namespace {

using gth::testing::RandomNormal;

TEST(Gemm, MatchesNaiveProductInAllTransposes) {
  const int m = 7, n = 5, k = 9;
  Tensor a = RandomNormal({m, k}, 1), at = Transpose2d(a), b = RandomNormal({k, n}, 2), bt = Transpose2d(b);
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      Tensor c({m, n});
      Gemm(ta, tb, m, n, k, 1.0f, ta ? at.data() : a.data(), ta ? m : k, tb ? bt.data() : b.data(),
           tb ? k : n, 0.0f, c.data(), n);
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < n; ++j) {
          double ref = 0;
          for (int p = 0; p < k; ++p) ref += a[i * k + p] * b[p * n + j];
          EXPECT_NEAR(c[i * n + j], ref, 1e-4);
        }
    }
}

TEST(Linear, AddsBias) {
  Tensor x({1, 2}), w({3, 2}), b({3});
  x[0] = 1; x[1] = 2;
  for (int i = 0; i < 6; ++i) w[i] = static_cast<float>(i);  // rows (0,1) (2,3) (4,5)
  b[0] = 10; b[1] = 20; b[2] = 30;
  Tensor y = Linear(x, w, b);
  EXPECT_EQ(y.shape(), (Shape{1, 3}));
  EXPECT_FLOAT_EQ(y[0], 12);
  EXPECT_FLOAT_EQ(y[1], 28);
  EXPECT_FLOAT_EQ(y[2], 44);
}

TEST(LayerNorm, NormalisesThenAppliesAffine) {
  Tensor x = RandomNormal({4, 64}, 3, 5.0f);
  Tensor w = Tensor::Full({64}, 2.0f), b = Tensor::Full({64}, 1.0f);
  Tensor y = LayerNorm(x, w, b, 1e-5f);
  for (int r = 0; r < 4; ++r) {
    double mean = 0, var = 0;
    for (int i = 0; i < 64; ++i) mean += y[r * 64 + i];
    mean /= 64;
    for (int i = 0; i < 64; ++i) var += (y[r * 64 + i] - mean) * (y[r * 64 + i] - mean);
    EXPECT_NEAR(mean, 1.0, 1e-5);
    EXPECT_NEAR(var / 64, 4.0 * (1 - 1e-5 / 25), 2e-3);
  }
}

TEST(Activations, KnownValues) {
  Tensor g({3});
  g[0] = 1; g[1] = -1; g[2] = 0;
  GeluInPlace(&g);
  EXPECT_NEAR(g[0], 0.8413447, 1e-6);
  EXPECT_NEAR(g[1], -0.1586553, 1e-6);
  EXPECT_EQ(g[2], 0);
  Tensor s({1});
  s[0] = 2;
  SiluInPlace(&s);
  EXPECT_NEAR(s[0], 2 / (1 + std::exp(-2.0)), 1e-6);
  Tensor r({2});
  r[0] = -3; r[1] = 3;
  ReluInPlace(&r);
  EXPECT_EQ(r[0], 0);
  EXPECT_EQ(r[1], 3);
}

TEST(Softmax, SumsToOneAndIsShiftInvariant) {
  Tensor x({2, 3});
  float v[] = {1, 2, 3, 1001, 1002, 1003};
  for (int i = 0; i < 6; ++i) x[i] = v[i];
  SoftmaxInPlace(&x);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(x[i], x[3 + i], 1e-6);
  EXPECT_NEAR(x[0] + x[1] + x[2], 1.0, 1e-6);
  EXPECT_NEAR(x[2], std::exp(3.0) / (std::exp(1.0) + std::exp(2.0) + std::exp(3.0)), 1e-6);
}

TEST(Rope2d, RotatesPairsByPositionTimesFrequency) {
  const int d = 8;  // quarter 2: frequencies 100^0 = 1 and 100^-1/2 = 0.1
  Rope2d rope(d, 100.0f);
  Tensor x = RandomNormal({1, d}, 4);
  Tensor ref = x.Clone();
  int32_t pos[2] = {3, 5};  // y = 3, x = 5
  rope.Apply(x.data(), 1, d, 1, pos);
  const double freq[2] = {1.0, 0.1};
  for (int axis = 0; axis < 2; ++axis)
    for (int j = 0; j < 2; ++j) {
      const double th = pos[axis] * freq[j];
      const int a = axis * 4 + j, b = a + 2;
      EXPECT_NEAR(x[a], ref[a] * std::cos(th) - ref[b] * std::sin(th), 1e-5);
      EXPECT_NEAR(x[b], ref[b] * std::cos(th) + ref[a] * std::sin(th), 1e-5);
    }
  int32_t zero[2] = {0, 0};
  Tensor y = ref.Clone();
  rope.Apply(y.data(), 1, d, 1, zero);
  EXPECT_TRUE(testing::TensorNear(y, ref, 0));
}

}  // namespace
}  // namespace gth::nn
