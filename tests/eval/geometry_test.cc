#include "core/geometry.h"
#include "test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace gth::eval {
namespace {

constexpr double kDeg = M_PI / 180.0;

std::vector<Eigen::Vector3d> RandomPoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> pts(n);
  for (auto& p : pts) p = gth::testing::Draw3([&] { return u(rng); }, [&] { return u(rng); }, [&] { return u(rng); });
  return pts;
}

Sim3d KnownSim3() {
  Sim3d s;
  s.scale = 2.5;
  s.rotation = AxisAngle(Eigen::Vector3d(1, -2, 0.5), 73 * kDeg);
  s.translation = Eigen::Vector3d(0.3, -4.0, 12.0);
  return s;
}

TEST(UmeyamaTest, RecoversKnownSimilarityExactly) {
  const Sim3d truth = KnownSim3();
  std::vector<Eigen::Vector3d> src = RandomPoints(10, 1), dst;
  for (const auto& p : src) dst.push_back(truth * p);
  std::optional<Sim3d> est = EstimateSim3Umeyama(src, dst);
  ASSERT_TRUE(est.has_value());
  EXPECT_NEAR(est->scale, 2.5, 1e-12);
  EXPECT_LT((est->rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((est->translation - truth.translation).norm(), 1e-11);
  EXPECT_NEAR(est->rotation.determinant(), 1.0, 1e-12);
}

TEST(UmeyamaTest, ThreePointsSuffice) {
  const Sim3d truth = KnownSim3();
  std::vector<Eigen::Vector3d> src = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}}, dst;
  for (const auto& p : src) dst.push_back(truth * p);
  std::optional<Sim3d> est = EstimateSim3Umeyama(src, dst);
  ASSERT_TRUE(est.has_value());
  EXPECT_NEAR(est->scale, 2.5, 1e-12);
  EXPECT_LT((est->rotation - truth.rotation).norm(), 1e-12);
}

TEST(UmeyamaTest, RigidFitKeepsUnitScale) {
  Sim3d truth = KnownSim3();
  truth.scale = 1.0;
  std::vector<Eigen::Vector3d> src = RandomPoints(8, 2), dst;
  for (const auto& p : src) dst.push_back(truth * p);
  std::optional<Sim3d> est = EstimateSim3Umeyama(src, dst, /*estimate_scale=*/false);
  ASSERT_TRUE(est.has_value());
  EXPECT_EQ(est->scale, 1.0);
  EXPECT_LT((est->rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((est->translation - truth.translation).norm(), 1e-12);
}

TEST(UmeyamaTest, MirroredTargetStillGivesAProperRotation) {
  // A reflection cannot be represented: the best proper rotation is returned (det = +1).
  std::vector<Eigen::Vector3d> src = RandomPoints(20, 3), dst;
  for (const auto& p : src) dst.push_back(Eigen::Vector3d(p.x(), p.y(), -p.z()));
  std::optional<Sim3d> est = EstimateSim3Umeyama(src, dst);
  ASSERT_TRUE(est.has_value());
  EXPECT_NEAR(est->rotation.determinant(), 1.0, 1e-12);
}

TEST(NearestRotationTest, RoundsANoisyRotationAndNeverReflects) {
  const Eigen::Matrix3d r = AxisAngle(Eigen::Vector3d(0.2, 1, -0.4), 37 * kDeg);
  Eigen::Matrix3d noisy = r;
  noisy(0, 1) += 1e-3;
  noisy(2, 0) -= 2e-3;
  const Eigen::Matrix3d rounded = NearestRotation(noisy);
  EXPECT_NEAR((rounded.transpose() * rounded - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(rounded.determinant(), 1, 1e-12);
  EXPECT_LT(RotationAngleDeg(rounded.transpose() * r), 0.2);
  EXPECT_GT(RotationAngleDeg(rounded.transpose() * r), 0.0);
  // A rotation stays itself; a reflection comes back as a proper rotation.
  EXPECT_NEAR((NearestRotation(r) - r).norm(), 0, 1e-12);
  const Eigen::Matrix3d mirror = r * Eigen::Vector3d(1, 1, -1).asDiagonal();
  EXPECT_NEAR(NearestRotation(mirror).determinant(), 1, 1e-12);
  // The chordal mean of two rotations about one axis is the rotation halfway.
  const Eigen::Vector3d axis(0, 0, 1);
  const Eigen::Matrix3d mean = NearestRotation(AxisAngle(axis, 10 * kDeg) + AxisAngle(axis, 30 * kDeg));
  EXPECT_NEAR(RotationAngleDeg(mean.transpose() * AxisAngle(axis, 20 * kDeg)), 0, 1e-9);
}

TEST(UmeyamaTest, NoiseGivesResidualAtTheNoiseLevel) {
  // Gaussian noise sigma per axis on the target: the fit must stay close to the truth, and the
  // residual RMS must be close to sigma * sqrt(3) (it can be neither much smaller nor larger).
  const Sim3d truth = KnownSim3();
  const double sigma = 0.01;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Eigen::Vector3d> src = RandomPoints(4000, 4), dst;
  for (const auto& p : src)
    dst.push_back(truth * p + gth::testing::Draw3([&] { return noise(rng); }, [&] { return noise(rng); }, [&] { return noise(rng); }));
  std::optional<Sim3d> est = EstimateSim3Umeyama(src, dst);
  ASSERT_TRUE(est.has_value());
  EXPECT_NEAR(est->scale, 2.5, 1e-3);
  EXPECT_LT(RotationAngleDeg(est->rotation.transpose() * truth.rotation), 0.05);
  EXPECT_LT((est->translation - truth.translation).norm(), 2e-3);
  double sq = 0;
  for (size_t i = 0; i < src.size(); ++i) sq += (dst[i] - (*est) * src[i]).squaredNorm();
  const double rms = std::sqrt(sq / src.size());
  EXPECT_NEAR(rms, sigma * std::sqrt(3.0), 0.05 * sigma * std::sqrt(3.0));
}

TEST(UmeyamaTest, DegenerateInputsAreRejected) {
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {5, 5, 5}};
  EXPECT_FALSE(EstimateSim3Umeyama(line, line).has_value());
  std::vector<Eigen::Vector3d> same = {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}};
  EXPECT_FALSE(EstimateSim3Umeyama(same, same).has_value());
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateSim3Umeyama(two, two).has_value());
  std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_FALSE(EstimateSim3Umeyama(three, two).has_value());
}

TEST(Sim3Test, InverseAndPoseTransform) {
  const Sim3d s = KnownSim3();
  const Eigen::Vector3d x(0.4, 0.5, -0.6);
  EXPECT_LT(((s.Inverse() * (s * x)) - x).norm(), 1e-12);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = AxisAngle(Eigen::Vector3d::UnitY(), 0.3);
  pose.translation() = x;
  Eigen::Isometry3d moved = s.TransformPose(pose);
  EXPECT_LT((moved.translation() - s * x).norm(), 1e-12);
  EXPECT_LT((moved.linear() - s.rotation * pose.linear()).norm(), 1e-12);
  Eigen::Matrix4d m = s.ToMatrix();
  EXPECT_LT((m.topLeftCorner<3, 3>() * x + m.topRightCorner<3, 1>() - s * x).norm(), 1e-12);
}

TEST(RotationAngleTest, KnownAngles) {
  EXPECT_NEAR(RotationAngleDeg(AxisAngle(Eigen::Vector3d(1, 2, 3), 37 * kDeg)), 37.0, 1e-12);
  EXPECT_NEAR(RotationAngleDeg(AxisAngle(Eigen::Vector3d(0, 1, 0), 179.5 * kDeg)), 179.5, 1e-9);
  EXPECT_NEAR(RotationAngleDeg(AxisAngle(Eigen::Vector3d(0, 0, 1), 1e-7)), 1e-7 / kDeg, 1e-15);
  EXPECT_EQ(RotationAngleDeg(Eigen::Matrix3d::Identity()), 0.0);
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {0, 3, 0}), 90.0, 1e-12);
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {-2, 0, 0}), 180.0, 1e-12);
  EXPECT_NEAR(AngleBetweenDeg({1, 1, 0}, {1, 0, 0}), 45.0, 1e-12);
  EXPECT_TRUE(std::isnan(AngleBetweenDeg({0, 0, 0}, {1, 0, 0})));
}

TEST(StatisticsTest, HandValues) {
  EXPECT_EQ(Median({3, 1, 2}), 2.0);
  EXPECT_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(Mean({1, 2, 6}), 3.0);
  EXPECT_DOUBLE_EQ(Rmse({3, 4}), std::sqrt(12.5));
  EXPECT_EQ(Max({1, 7, 2}), 7.0);
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_TRUE(std::isnan(Mean({})));
  // Corners of a 2 x 2 x 2 cube about (1, 1, 1): each sqrt(3) from the centroid.
  std::vector<Eigen::Vector3d> cube;
  for (int i = 0; i < 8; ++i) cube.emplace_back(2 * (i & 1), 2 * ((i >> 1) & 1), 2 * (i >> 2));
  EXPECT_DOUBLE_EQ(RmsSpread(cube), std::sqrt(3.0));
  EXPECT_EQ(RmsSpread({}), 0.0);
}

}  // namespace
}  // namespace gth::eval
