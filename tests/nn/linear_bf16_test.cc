// The bf16 rate probe behind --bf16's warning: both rates measured, the bf16 product within
// bf16's rounding of the float32 one (and not equal to it), the warning exactly when bf16 is
// slower here.
#include "nn/linear_bf16.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gth::nn {
namespace {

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
