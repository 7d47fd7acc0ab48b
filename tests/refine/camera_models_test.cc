// Camera models against closed forms, pixel <-> normalised round trips, and the auto-diff
// reprojection cost against central differences.
#include "refine/camera_models.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <random>

#include "core/check.h"
#include "refine/reprojection_error.h"
#include "test_util.h"

namespace gth::refine {
namespace {

using colmap::CameraModelId;

colmap::Camera MakeCamera(CameraModelId model, std::vector<double> params) {
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model_id = model;
  camera.width = 640;
  camera.height = 480;
  camera.params = std::move(params);
  return camera;
}

std::vector<colmap::Camera> AllSupported() {
  return {MakeCamera(CameraModelId::kSimplePinhole, {500, 320, 240}),
          MakeCamera(CameraModelId::kPinhole, {510, 490, 300, 250}),
          MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, -0.1}),
          MakeCamera(CameraModelId::kRadial, {500, 320, 240, -0.1, 0.02}),
          MakeCamera(CameraModelId::kOpenCV, {510, 490, 300, 250, -0.1, 0.02, 0.001, -0.002})};
}

TEST(CameraModels, ProjectionMatchesClosedForms) {
  // Point (0.2, -0.1, 2) in camera coordinates: u = 0.1, v = -0.05, r2 = 0.0125.
  const colmap::Rigid3d identity;
  const Eigen::Vector3d x(0.2, -0.1, 2);
  Eigen::Vector2d px;
  ASSERT_TRUE(
      ProjectPoint(MakeCamera(CameraModelId::kPinhole, {510, 490, 300, 250}), identity, x, &px));
  EXPECT_NEAR(px.x(), 510 * 0.1 + 300, 1e-12);
  EXPECT_NEAR(px.y(), 490 * -0.05 + 250, 1e-12);
  ASSERT_TRUE(ProjectPoint(MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, -0.1}),
                           identity, x, &px));
  const double radial = 1 - 0.1 * 0.0125;
  EXPECT_NEAR(px.x(), 500 * 0.1 * radial + 320, 1e-12);
  EXPECT_NEAR(px.y(), 500 * -0.05 * radial + 240, 1e-12);
  ASSERT_TRUE(ProjectPoint(
      MakeCamera(CameraModelId::kOpenCV, {510, 490, 300, 250, -0.1, 0.02, 0.001, -0.002}), identity,
      x, &px));
  const double r2 = 0.0125, uv = 0.1 * -0.05;
  const double radial2 = 1 - 0.1 * r2 + 0.02 * r2 * r2;
  const double ud = 0.1 * radial2 + 2 * 0.001 * uv + -0.002 * (r2 + 2 * 0.01);
  const double vd = -0.05 * radial2 + 2 * -0.002 * uv + 0.001 * (r2 + 2 * 0.0025);
  EXPECT_NEAR(px.x(), 510 * ud + 300, 1e-12);
  EXPECT_NEAR(px.y(), 490 * vd + 250, 1e-12);
  // Behind the camera: no projection.
  EXPECT_FALSE(ProjectPoint(MakeCamera(CameraModelId::kPinhole, {510, 490, 300, 250}), identity,
                            Eigen::Vector3d(0, 0, -1), &px));
}

TEST(CameraModels, PixelToNormalizedInvertsTheProjection) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-0.55, 0.55);
  for (const colmap::Camera& camera : AllSupported()) {
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector2d n = gth::testing::Draw2([&] { return u(rng); }, [&] { return u(rng) * 0.75; });
      Eigen::Vector2d px;
      NormalizedToPixel(camera.model_id, camera.params.data(), n.x(), n.y(), &px.x(), &px.y());
      const Eigen::Vector2d back = PixelToNormalized(camera, px);
      EXPECT_LT((back - n).norm(), 1e-10) << GetCameraModelInfo(camera.model_id).name;
    }
  }
}

TEST(CameraModels, UnsupportedOrInvalidCamerasAreUserErrors) {
  EXPECT_NO_THROW(CheckCameraSupported(AllSupported()[0]));
  EXPECT_THROW(CheckCameraSupported(MakeCamera(CameraModelId::kFOV, {500, 500, 320, 240, 0.1})),
               gth::Error);
  EXPECT_THROW(CheckCameraSupported(MakeCamera(CameraModelId::kPinhole, {500, 320, 240})),
               gth::Error);
  EXPECT_THROW(CheckCameraSupported(MakeCamera(CameraModelId::kPinhole, {-500, 500, 320, 240})),
               gth::Error);
}

TEST(ReprojectionError, AutoDiffJacobiansMatchCentralDifferences) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> n(0, 1);
  for (const colmap::Camera& camera : AllSupported()) {
    Eigen::Quaterniond q(
        Eigen::AngleAxisd(0.3, gth::testing::Draw3([&] { return n(rng); }, [&] { return n(rng); }, [&] { return n(rng); }).normalized()));
    Eigen::Vector3d t(0.1, -0.2, 0.3);
    Eigen::Vector3d x(0.3, 0.2, 3.0);
    std::vector<double> params = camera.params;
    std::unique_ptr<ceres::CostFunction> cost(
        CreateReprojectionError(camera.model_id, Eigen::Vector2d(330, 250)));
    const int np = static_cast<int>(params.size());
    ASSERT_EQ(cost->parameter_block_sizes(), (std::vector<int32_t>{4, 3, 3, np}));
    double* blocks[4] = {q.coeffs().data(), t.data(), x.data(), params.data()};
    const int sizes[4] = {4, 3, 3, np};
    double residuals[2];
    std::vector<std::vector<double>> jac(4);
    double* jac_ptrs[4];
    for (int b = 0; b < 4; ++b) {
      jac[b].resize(2 * sizes[b]);
      jac_ptrs[b] = jac[b].data();
    }
    ASSERT_TRUE(cost->Evaluate(blocks, residuals, jac_ptrs));
    // Residual itself against ProjectPoint.
    colmap::Rigid3d pose;
    pose.rotation = q;
    pose.translation = t;
    Eigen::Vector2d px;
    ASSERT_TRUE(ProjectPoint(camera, pose, x, &px));
    EXPECT_NEAR(residuals[0], px.x() - 330, 1e-9);
    EXPECT_NEAR(residuals[1], px.y() - 250, 1e-9);
    for (int b = 0; b < 4; ++b) {
      for (int k = 0; k < sizes[b]; ++k) {
        const double h = 1e-6 * std::max(1.0, std::abs(blocks[b][k]));
        double plus[2], minus[2];
        const double saved = blocks[b][k];
        blocks[b][k] = saved + h;
        ASSERT_TRUE(cost->Evaluate(blocks, plus, nullptr));
        blocks[b][k] = saved - h;
        ASSERT_TRUE(cost->Evaluate(blocks, minus, nullptr));
        blocks[b][k] = saved;
        for (int r = 0; r < 2; ++r) {
          const double numeric = (plus[r] - minus[r]) / (2 * h);
          EXPECT_NEAR(jac[b][r * sizes[b] + k], numeric, 1e-5 * std::max(1.0, std::abs(numeric)))
              << GetCameraModelInfo(camera.model_id).name << " block " << b << " param " << k;
        }
      }
    }
  }
}

TEST(ReprojectionError, PointBehindTheCameraFailsTheEvaluation) {
  std::unique_ptr<ceres::CostFunction> cost(
      CreateReprojectionError(CameraModelId::kSimplePinhole, Eigen::Vector2d(0, 0)));
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d t(0, 0, 0), x(0, 0, -2);
  std::vector<double> params = {500, 320, 240};
  double* blocks[4] = {q.coeffs().data(), t.data(), x.data(), params.data()};
  double residuals[2];
  EXPECT_FALSE(cost->Evaluate(blocks, residuals, nullptr));
}

}  // namespace
}  // namespace gth::refine
