// The bf16 rate probe behind --bf16's warning: both rates measured, the bf16 product within
// bf16's rounding of the float32 one (and not equal to it), the warning exactly when bf16 is
// slower here.
#include "nn/linear_bf16.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

namespace gth::nn {
namespace {

// bf16 of a finite float or infinity by its definition: of the two bf16 values around it (the
// float truncated to its upper 16 bits, and the next one away from zero), the nearer in exact
// arithmetic, the one with an even last bit on a tie; past the largest, infinity.
uint16_t Bf16Reference(float x) {
  uint32_t u;
  std::memcpy(&u, &x, 4);
  const uint16_t down = static_cast<uint16_t>(u >> 16);
  if (std::isinf(x) || (u & 0xffffu) == 0) return down;
  const uint16_t up = static_cast<uint16_t>(down + 1);
  // IEEE rounding takes infinity as 2^128 (the next power of two) when it decides an overflow.
  auto value = [](uint16_t b) {
    const uint32_t w = static_cast<uint32_t>(b) << 16;
    float f;
    std::memcpy(&f, &w, 4);
    return std::isinf(f) ? std::copysign(std::ldexp(1.0, 128), f) : static_cast<double>(f);
  };
  const double dd = std::fabs(static_cast<double>(x) - value(down));
  const double du = std::fabs(value(up) - static_cast<double>(x));
  if (dd != du) return dd < du ? down : up;
  return (down & 1u) ? up : down;
}

// ConvertToBf16 (the conversion instruction where the CPU has it, scalar code elsewhere) rounds
// to nearest even, ties both ways, at every length (the vector tails), with infinities kept and
// the largest floats overflowing to infinity.
TEST(ConvertToBf16, RoundsToNearestEvenAtEveryLength) {
  std::vector<float> x;
  for (uint32_t top : {0x3f80u, 0x3f81u, 0xbf80u, 0x4049u, 0x7f7fu})
    for (uint32_t lower : {0x0000u, 0x0001u, 0x7fffu, 0x8000u, 0x8001u, 0xffffu}) {
      const uint32_t u = (top << 16) | lower;
      float f;
      std::memcpy(&f, &u, 4);
      x.push_back(f);
    }
  x.push_back(INFINITY);
  x.push_back(-INFINITY);
  x.push_back(0.0f);
  x.push_back(-0.0f);
  for (size_t n = 1; n <= x.size(); ++n) {
    std::vector<uint16_t> got(n + 1, 0xabcd);
    ConvertToBf16(x.data(), static_cast<int64_t>(n), got.data());
    for (size_t i = 0; i < n; ++i) ASSERT_EQ(got[i], Bf16Reference(x[i])) << "n " << n << " value " << i;
    ASSERT_EQ(got[n], 0xabcd) << "wrote past n = " << n;
  }
}

TEST(Bf16Rates, MeasuredAndWithinRounding) {
  std::string why;
  if (!Bf16MatmulSupported(&why)) GTEST_SKIP() << why;
  const Bf16Rates& r = MeasureBf16Rates();
  EXPECT_TRUE(std::isfinite(r.f32_gflops) && r.f32_gflops > 0.1) << r.f32_gflops;
  EXPECT_TRUE(std::isfinite(r.bf16_gflops) && r.bf16_gflops > 0.1) << r.bf16_gflops;
  // Inputs rounded to 8 significant bits, 1024 terms of both signs, float32 accumulation.
  EXPECT_GT(r.max_relative_error, 1e-5);
  EXPECT_LT(r.max_relative_error, 2e-2);
  std::printf("float32 %.1f GFLOP/s, bf16 %.1f GFLOP/s, bf16 max error %.2e of the scale\n",
              r.f32_gflops, r.bf16_gflops, r.max_relative_error);
  EXPECT_EQ(&MeasureBf16Rates(), &r);  // measured once per process
}

TEST(Bf16Rates, WarningOnlyWhenBf16IsSlower) {
  std::string why;
  if (!Bf16MatmulSupported(&why)) GTEST_SKIP() << why;
  const Bf16Rates& r = MeasureBf16Rates();
  const std::string warning = Bf16SlowerWarning("--bf16");
  EXPECT_EQ(warning.empty(), r.bf16_gflops >= r.f32_gflops) << warning;
  if (!warning.empty()) {
    EXPECT_EQ(warning.rfind("--bf16: ", 0), 0u) << warning;
    EXPECT_NE(warning.find(" GFLOP/s against "), std::string::npos) << warning;
    EXPECT_EQ(warning.find('\n'), std::string::npos);
  }
}

}  // namespace
}  // namespace gth::nn
