#include "nn/conv.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "core/check.h"
#include "nn/linear_bf16.h"
#include "test_util.h"

namespace gth::nn {
namespace {

using gth::testing::RandomNormal;

// The references below are written on channel-first [C, H, W] arrays, as PyTorch defines the
// operations; the kernels under test take channels-last [H, W, C] maps.
Tensor ToHwc(const Tensor& chw) {
  const int64_t c = chw.dim(0), h = chw.dim(1), w = chw.dim(2);
  Tensor out({h, w, c});
  for (int64_t ch = 0; ch < c; ++ch)
    for (int64_t i = 0; i < h * w; ++i) out[i * c + ch] = chw[ch * h * w + i];
  return out;
}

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
                acc += static_cast<double>(x[(c * h + iy) * wd + ix]) * w[((o * ci + c) * kh + i) * kw + j];
            }
        out[(o * ho + y) * wo + xx] = static_cast<float>(acc);
      }
  return out;
}

Tensor RunConv(const Tensor& x_chw, const Tensor& w, const Tensor& b, int s, int p, ConvOptions e = {},
               const Tensor& addend_chw = Tensor()) {
  const Tensor x = ToHwc(x_chw);
  Tensor out({ConvOutputSize(x.dim(0), w.dim(2), s, p), ConvOutputSize(x.dim(1), w.dim(3), s, p), w.dim(0)});
  if (addend_chw.numel()) out = ToHwc(addend_chw);
  Conv2d(x, w, b, s, p, e, &out);
  return out;
}

TEST(Conv2d, MatchesNaiveForStridesAndPadding) {
  Tensor x = RandomNormal({3, 9, 11}, 1);
  for (auto [k, s, p] : {std::tuple{3, 1, 1}, {3, 2, 1}, {1, 1, 0}, {4, 4, 0}, {3, 2, 0}}) {
    Tensor w = RandomNormal({5, 3, k, k}, 2), b = RandomNormal({5}, 3);
    EXPECT_TRUE(testing::TensorNear(RunConv(x, w, b, s, p), ToHwc(NaiveConv(x, w, b, s, p)), 1e-5))
        << k << " " << s << " " << p;
  }
  Tensor w = RandomNormal({5, 3, 3, 3}, 4);
  EXPECT_TRUE(testing::TensorNear(RunConv(x, w, Tensor(), 1, 1), ToHwc(NaiveConv(x, w, Tensor(), 1, 1)), 1e-5));
}

// The DPT heads' channel counts (multiples of 16: oneDNN's blocked kernels) with the fused
// epilogues: out = relu(conv + b) and out = addend + conv + b, each against the reference.
TEST(Conv2d, WideChannelsAndFusedEpilogues) {
  Tensor x = RandomNormal({64, 13, 17}, 5), w = RandomNormal({48, 64, 3, 3}, 6, 0.1f), b = RandomNormal({48}, 7);
  const Tensor ref = NaiveConv(x, w, b, 1, 1);
  EXPECT_TRUE(testing::TensorNear(RunConv(x, w, b, 1, 1), ToHwc(ref), 1e-5));
  ConvOptions relu;
  relu.relu = true;
  Tensor relu_ref = ref.Clone();
  for (int64_t i = 0; i < relu_ref.numel(); ++i) relu_ref[i] = std::max(0.0f, relu_ref[i]);
  int64_t zeros = 0;
  const Tensor relu_out = RunConv(x, w, b, 1, 1, relu);
  for (int64_t i = 0; i < relu_out.numel(); ++i) zeros += relu_out[i] == 0.0f;
  EXPECT_TRUE(testing::TensorNear(relu_out, ToHwc(relu_ref), 1e-5));
  EXPECT_GT(zeros, relu_out.numel() / 4);  // the ReLU did clip
  ConvOptions acc;
  acc.accumulate = true;
  const Tensor addend = RandomNormal({48, 13, 17}, 8);
  Tensor sum_ref = ref.Clone();
  for (int64_t i = 0; i < sum_ref.numel(); ++i) sum_ref[i] += addend[i];
  EXPECT_TRUE(testing::TensorNear(RunConv(x, w, b, 1, 1, acc, addend), ToHwc(sum_ref), 1e-5));
}

// bf16 (input and weights rounded, float32 accumulation and epilogue) within 1% of the output's
// scale of the float64 definition, and not the float32 result; with the ReLU and the residual
// sum fused, as the DPT heads run it; stride 2 as the heads' resize.
TEST(Conv2d, Bf16WithinItsBound) {
  std::string why;
  if (!Bf16MatmulSupported(&why)) GTEST_SKIP() << why;
  Tensor x = RandomNormal({64, 13, 17}, 15), w = RandomNormal({48, 64, 3, 3}, 16, 0.1f), b = RandomNormal({48}, 17);
  const Tensor addend = RandomNormal({48, 13, 17}, 18);
  Tensor ref = NaiveConv(x, w, b, 1, 1);
  for (int64_t i = 0; i < ref.numel(); ++i) ref[i] = std::max(0.0f, ref[i] + addend[i]);
  ConvOptions o;
  o.accumulate = o.relu = o.bf16 = true;
  const Tensor out = RunConv(x, w, b, 1, 1, o, addend);
  EXPECT_TRUE(testing::TensorNear(out, ToHwc(ref), 1e-2));
  EXPECT_FALSE(testing::TensorNear(out, ToHwc(ref), 1e-4));
  ConvOptions strided;
  strided.bf16 = true;
  const Tensor s2 = RunConv(x, w, b, 2, 1, strided);
  EXPECT_TRUE(testing::TensorNear(s2, ToHwc(NaiveConv(x, w, b, 2, 1)), 1e-2));
}

TEST(Conv2d, RejectsWrongOutputShapeAndAliasing) {
  Tensor x({4, 5, 16}), w({16, 16, 3, 3}), out({4, 4, 16});
  EXPECT_THROW(Conv2d(x, w, Tensor(), 1, 1, {}, &out), Error);
  EXPECT_THROW(Conv2d(x, w, Tensor(), 1, 1, {}, &x), Error);
}

// A band of rows convolved alone, padded only where it meets the map's edge and given its
// neighbours' rows elsewhere, is those rows of the whole map's convolution (the DPT heads' tail).
TEST(Conv2d, BandsOfRowsMakeTheWholeMap) {
  const int64_t h = 13, wd = 11;
  Tensor x = RandomNormal({3, h, wd}, 21), w = RandomNormal({5, 3, 3, 3}, 22), b = RandomNormal({5}, 23);
  const Tensor whole = ToHwc(NaiveConv(x, w, b, 1, 1));
  const Tensor xh = ToHwc(x);
  for (auto [r0, r1] : {std::pair<int64_t, int64_t>{0, 5}, {5, 9}, {9, h}, {0, h}}) {
    const int64_t a = std::max<int64_t>(0, r0 - 1), e = std::min(h, r1 + 1);
    Tensor band({e - a, wd, 3});
    std::copy(xh.data() + a * wd * 3, xh.data() + e * wd * 3, band.data());
    Tensor out({r1 - r0, wd, 5});
    Conv2d(band, w, b, 1, ConvPadding{r0 == 0 ? 1 : 0, r1 == h ? 1 : 0, 1}, {}, &out);
    Tensor expected({r1 - r0, wd, 5});
    std::copy(whole.data() + r0 * wd * 5, whole.data() + r1 * wd * 5, expected.data());
    EXPECT_TRUE(testing::TensorNear(out, expected, 1e-5)) << r0 << ".." << r1;
  }
}

TEST(ConvTranspose2d, MatchesScatterDefinition) {
  Tensor x = RandomNormal({3, 4, 5}, 5);
  for (auto [k, s, p] : {std::tuple{4, 4, 0}, {2, 2, 0}, {3, 2, 1}}) {
    Tensor w = RandomNormal({3, 2, k, k}, 6), b = RandomNormal({2}, 7);
    const int64_t ho = (4 - 1) * s - 2 * p + k, wo = (5 - 1) * s - 2 * p + k;
    ASSERT_EQ(ConvTransposeOutputSize(4, k, s, p), ho);
    Tensor out({ho, wo, 2});
    ConvTranspose2d(ToHwc(x), w, b, s, p, &out);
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
    EXPECT_TRUE(testing::TensorNear(out, ToHwc(ref), 1e-5));
  }
}

TEST(ResizeBilinearAlignCorners, CornersExactAndLinearInBetween) {
  Tensor x({2, 2, 1});
  x[0] = 0; x[1] = 1; x[2] = 2; x[3] = 3;
  Tensor y({3, 5, 1});
  ResizeBilinearAlignCorners(x, &y);
  EXPECT_FLOAT_EQ(y[0], 0);
  EXPECT_FLOAT_EQ(y[4], 1);
  EXPECT_FLOAT_EQ(y[10], 2);
  EXPECT_FLOAT_EQ(y[14], 3);
  EXPECT_FLOAT_EQ(y[7], 1.5f);  // centre
  EXPECT_FLOAT_EQ(y[2], 0.5f);
}

// Every channel of a channels-last map is resized alone: channel c of the result is the resize
// of channel c (here channel 1 = 10 x channel 0 + 1, an affine map the resize commutes with).
TEST(ResizeBilinearAlignCorners, ChannelsIndependent) {
  Tensor x = RandomNormal({4, 6, 2}, 9);
  for (int64_t i = 0; i < 24; ++i) x[2 * i + 1] = 10 * x[2 * i] + 1;
  Tensor y({7, 11, 2});
  ResizeBilinearAlignCorners(x, &y);
  for (int64_t i = 0; i < 77; ++i) EXPECT_NEAR(y[2 * i + 1], 10 * y[2 * i] + 1, 1e-4);
}

// Rows [row0, row0 + h) of a resize to full_h rows, made alone, are those rows of the whole
// resize, bit for bit; rows outside the full map are refused.
TEST(ResizeBilinearAlignCorners, ABandOfRowsIsThoseRowsOfTheWhole) {
  Tensor x = RandomNormal({4, 6, 3}, 24);
  Tensor whole({17, 9, 3});
  ResizeBilinearAlignCorners(x, &whole);
  Tensor band({6, 9, 3});
  ResizeBilinearAlignCorners(x, &band, 17, 5);
  for (int64_t i = 0; i < band.numel(); ++i) ASSERT_EQ(band[i], whole[5 * 9 * 3 + i]) << i;
  EXPECT_THROW(ResizeBilinearAlignCorners(x, &band, 17, 12), Error);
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
