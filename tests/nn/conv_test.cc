#include "nn/conv.h"

#include <gtest/gtest.h>

#include <random>

#include "test_util.h"

namespace gth::nn {
namespace {

using gth::testing::RandomNormal;

Tensor NaiveConv(const Tensor& x, const Tensor& w, const Tensor& b, int s, int p) {
  const int64_t ci = x.dim(0), h = x.dim(1), wd = x.dim(2), co = w.dim(0), kh = w.dim(2), kw = w.dim(3);
  const int64_t ho = (h + 2 * p - kh) / s + 1, wo = (wd + 2 * p - kw) / s + 1;
  Tensor out({co, ho, wo});
  for (int64_t o = 0; o < co; ++o)
    for (int64_t y = 0; y < ho; ++y)
      for (int64_t xx = 0; xx < wo; ++xx) {
        double acc = b.numel() ? b[o] : 0;
        for (int64_t c = 0; c < ci; ++c)
          for (int64_t i = 0; i < kh; ++i)
            for (int64_t j = 0; j < kw; ++j) {
              const int64_t iy = y * s - p + i, ix = xx * s - p + j;
              if (iy >= 0 && iy < h && ix >= 0 && ix < wd)
                acc += x[(c * h + iy) * wd + ix] * w[((o * ci + c) * kh + i) * kw + j];
            }
        out[(o * ho + y) * wo + xx] = static_cast<float>(acc);
      }
  return out;
}

TEST(Conv2d, MatchesNaiveForStridesAndPadding) {
  Tensor x = RandomNormal({3, 9, 11}, 1);
  for (auto [k, s, p] : {std::tuple{3, 1, 1}, {3, 2, 1}, {1, 1, 0}, {4, 4, 0}}) {
    Tensor w = RandomNormal({5, 3, k, k}, 2), b = RandomNormal({5}, 3);
    EXPECT_TRUE(testing::TensorNear(Conv2d(x, w, b, s, p), NaiveConv(x, w, b, s, p), 1e-5))
        << k << " " << s << " " << p;
  }
  Tensor w = RandomNormal({5, 3, 3, 3}, 4);
  EXPECT_TRUE(testing::TensorNear(Conv2d(x, w, Tensor(), 1, 1), NaiveConv(x, w, Tensor(), 1, 1), 1e-5));
}

TEST(ConvTranspose2d, MatchesScatterDefinition) {
  Tensor x = RandomNormal({3, 4, 5}, 5);
  for (auto [k, s, p] : {std::tuple{4, 4, 0}, {2, 2, 0}, {3, 2, 1}}) {
    Tensor w = RandomNormal({3, 2, k, k}, 6), b = RandomNormal({2}, 7);
    Tensor out = ConvTranspose2d(x, w, b, s, p);
    const int64_t ho = (4 - 1) * s - 2 * p + k, wo = (5 - 1) * s - 2 * p + k;
    ASSERT_EQ(out.shape(), (Shape{2, ho, wo}));
    Tensor ref({2, ho, wo});
    for (int o = 0; o < 2; ++o)
      for (int64_t i = 0; i < ho * wo; ++i) ref[o * ho * wo + i] = b[o];
    for (int c = 0; c < 3; ++c)
      for (int o = 0; o < 2; ++o)
        for (int y = 0; y < 4; ++y)
          for (int xx = 0; xx < 5; ++xx)
            for (int i = 0; i < k; ++i)
              for (int j = 0; j < k; ++j) {
                const int oy = y * s - p + i, ox = xx * s - p + j;
                if (oy >= 0 && oy < ho && ox >= 0 && ox < wo)
                  ref[(o * ho + oy) * wo + ox] += x[(c * 4 + y) * 5 + xx] * w[((c * 2 + o) * k + i) * k + j];
              }
    EXPECT_TRUE(testing::TensorNear(out, ref, 1e-5));
  }
}

TEST(ResizeBilinearAlignCorners, CornersExactAndLinearInBetween) {
  Tensor x({1, 2, 2});
  x[0] = 0; x[1] = 1; x[2] = 2; x[3] = 3;
  Tensor y = ResizeBilinearAlignCorners(x, 3, 5);
  EXPECT_FLOAT_EQ(y[0], 0);
  EXPECT_FLOAT_EQ(y[4], 1);
  EXPECT_FLOAT_EQ(y[10], 2);
  EXPECT_FLOAT_EQ(y[14], 3);
  EXPECT_FLOAT_EQ(y[7], 1.5f);  // centre
  EXPECT_FLOAT_EQ(y[2], 0.5f);
}

TEST(ResizeBicubicAntialias, IdentityAtSameSizeAndConstantPreserved) {
  Tensor x = RandomNormal({2, 6, 7}, 8);
  EXPECT_TRUE(testing::TensorNear(ResizeBicubicAntialias(x, 6, 7), x, 1e-6));
  Tensor c = Tensor::Full({1, 37, 37}, 0.25f);
  Tensor d = ResizeBicubicAntialias(c, 5, 7);
  for (int64_t i = 0; i < d.numel(); ++i) EXPECT_NEAR(d[i], 0.25f, 1e-6);
}

TEST(ResizeBicubicAntialias, TwoToOneAveragesWithCubicWeights) {
  // 4 -> 2 (scale 2): output 0 has centre 1.0, support 4, taps 0..2 (3 is clipped at in=4? no:
  // floor(1 + 4 + 0.5) = 5 -> min(5, 4) = 4, taps 0..3) with weights cubic((j - 0.5) / 2).
  Tensor x({1, 1, 4});
  for (int i = 0; i < 4; ++i) x[i] = static_cast<float>(i);
  Tensor y = ResizeBicubicAntialias(x, 1, 2);
  auto cubic = [](double t) {
    t = std::fabs(t);
    const double a = -0.5;
    if (t < 1) return ((a + 2) * t - (a + 3)) * t * t + 1;
    if (t < 2) return (((t - 5) * t + 8) * t - 4) * a;
    return 0.0;
  };
  double num = 0, den = 0;
  for (int j = 0; j < 4; ++j) {
    double w = cubic((j - 1.0 + 0.5) / 2);
    num += w * j;
    den += w;
  }
  EXPECT_NEAR(y[0], num / den, 1e-6);
}

}  // namespace
}  // namespace gth::nn
