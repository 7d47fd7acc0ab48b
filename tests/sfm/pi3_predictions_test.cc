// Pi3 outputs -> FramePredictions on a synthetic scene with known cameras: the local points are
// exact pinhole back-projections of a depth map through known intrinsics, the world points go
// through known camera-to-world poses, so every recovered quantity has a closed-form truth.
#include "sfm/pi3_predictions.h"

#include <gtest/gtest.h>

#include <random>

#include "core/check.h"
#include "test_util.h"

namespace gth::sfm {
namespace {

constexpr int kW = 98, kH = 70, kS = 3;

struct TrueCamera {
  double fx, fy, cx, cy;
  Eigen::Matrix3d r;  // world_from_cam
  Eigen::Vector3d t;
};

struct Scene {
  std::vector<TrueCamera> cams;
  Tensor local{kS, kH, kW, 3}, points{kS, kH, kW, 3}, conf{kS, kH, kW, 1}, poses{kS, 4, 4};

  // centred: principal point at the pixel-index centre ((W-1)/2, (H-1)/2); noise: pixels of
  // Gaussian noise on (x/z, y/z) as seen through the camera.
  explicit Scene(bool centred, double noise_px = 0, uint64_t seed = 7) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> gauss(0, 1);
    for (int f = 0; f < kS; ++f) {
      TrueCamera c;
      c.fx = 80 + 7 * f;
      c.fy = 78 + 5 * f;
      c.cx = centred ? (kW - 1) / 2.0 : 45.0 + 2 * f;
      c.cy = centred ? (kH - 1) / 2.0 : 37.5 - f;
      c.r = Eigen::AngleAxisd(0.3 * f - 0.2, Eigen::Vector3d(0.2, 1, 0.1).normalized())
                .toRotationMatrix();
      c.t = Eigen::Vector3d(0.5 * f, -0.2, 0.1 * f * f);
      cams.push_back(c);
      float* pm = poses.data() + 16 * f;
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) pm[4 * i + j] = static_cast<float>(c.r(i, j));
        pm[4 * i + 3] = static_cast<float>(c.t(i));
      }
      pm[15] = 1;
      for (int v = 0; v < kH; ++v)
        for (int u = 0; u < kW; ++u) {
          const int64_t px = (static_cast<int64_t>(f) * kH + v) * kW + u;
          const double z = 2.0 + 0.01 * u + 0.3 * std::sin(0.1 * v + f);
          const double a = (u - c.cx + noise_px * gauss(rng)) / c.fx,
                       b = (v - c.cy + noise_px * gauss(rng)) / c.fy;
          const Eigen::Vector3d pc(a * z, b * z, z);
          const Eigen::Vector3d pw = c.r * pc + c.t;
          for (int k = 0; k < 3; ++k) {
            local[3 * px + k] = static_cast<float>(pc(k));
            points[3 * px + k] = static_cast<float>(pw(k));
          }
          conf[px] = static_cast<float>(-3.0 + 0.07 * ((u * 7 + v * 3 + f) % 100));
        }
    }
  }
};

TEST(Pi3Predictions, CentredModelRecoversTheIntrinsicsExactly) {
  Scene sc(/*centred=*/true);
  std::vector<Notice> warnings;
  std::vector<Pi3IntrinsicsFit> fits;
  const FramePredictions fp = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses,
                                                    Pi3ConversionOptions(), &warnings, &fits);
  EXPECT_TRUE(warnings.empty());
  ASSERT_EQ(fp.cameras.size(), static_cast<size_t>(kS));
  ASSERT_EQ(fits.size(), static_cast<size_t>(kS));
  EXPECT_EQ(fp.width, kW);
  EXPECT_EQ(fp.height, kH);
  for (int f = 0; f < kS; ++f) {
    const NetworkCamera& c = fp.cameras[f];
    EXPECT_NEAR(c.fx, sc.cams[f].fx, 1e-4 * sc.cams[f].fx) << f;
    EXPECT_NEAR(c.fy, sc.cams[f].fy, 1e-4 * sc.cams[f].fy) << f;
    EXPECT_DOUBLE_EQ(c.cx, (kW - 1) / 2.0);
    EXPECT_DOUBLE_EQ(c.cy, (kH - 1) / 2.0);
    EXPECT_EQ(fits[f].pixels, kW * kH);
    EXPECT_LT(fits[f].rms_px, 1e-3);
    EXPECT_FALSE(fits[f].clamped);
  }
}

TEST(Pi3Predictions, FreeModelRecoversAnOffCentrePrincipalPoint) {
  Scene sc(/*centred=*/false);
  Pi3ConversionOptions o;
  o.intrinsics = Pi3IntrinsicsModel::kFreePrincipalPoint;
  const FramePredictions free_fp = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o);
  const FramePredictions centred_fp =
      Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, Pi3ConversionOptions());
  for (int f = 0; f < kS; ++f) {
    const NetworkCamera& c = free_fp.cameras[f];
    EXPECT_NEAR(c.fx, sc.cams[f].fx, 1e-4 * sc.cams[f].fx);
    EXPECT_NEAR(c.fy, sc.cams[f].fy, 1e-4 * sc.cams[f].fy);
    EXPECT_NEAR(c.cx, sc.cams[f].cx, 1e-3);
    EXPECT_NEAR(c.cy, sc.cams[f].cy, 1e-3);
    // The centred model cannot represent this camera: its focal length is biased.
    EXPECT_GT(std::abs(centred_fp.cameras[f].fx - sc.cams[f].fx), 0.01);
  }
}

TEST(Pi3Predictions, LeastSquaresAveragesNoiseOut) {
  Scene sc(/*centred=*/true, /*noise_px=*/0.5);
  std::vector<Pi3IntrinsicsFit> fits;
  const FramePredictions fp = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses,
                                                    Pi3ConversionOptions(), nullptr, &fits);
  for (int f = 0; f < kS; ++f) {
    // 6860 pixels with 0.5 px noise: the focal estimate is within a small fraction of a percent.
    EXPECT_NEAR(fp.cameras[f].fx, sc.cams[f].fx, 2e-3 * sc.cams[f].fx);
    EXPECT_NEAR(fp.cameras[f].fy, sc.cams[f].fy, 2e-3 * sc.cams[f].fy);
    EXPECT_NEAR(fits[f].rms_px, 0.5 * std::sqrt(2.0), 0.05);
  }
}

TEST(Pi3Predictions, PosesAreInvertedAndDepthAndPointsAgree) {
  Scene sc(/*centred=*/true);
  const FramePredictions fp =
      Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, Pi3ConversionOptions());
  for (int f = 0; f < kS; ++f) {
    const NetworkCamera& c = fp.cameras[f];
    // cam_from_world = (R^T, -R^T t).
    EXPECT_TRUE(
        c.cam_from_world.rotation.toRotationMatrix().isApprox(sc.cams[f].r.transpose(), 1e-6));
    EXPECT_TRUE(
        c.cam_from_world.translation.isApprox(-sc.cams[f].r.transpose() * sc.cams[f].t, 1e-6));
    for (int v = 0; v < kH; v += 13)
      for (int u = 0; u < kW; u += 11) {
        const int64_t px = (static_cast<int64_t>(f) * kH + v) * kW + u;
        const Eigen::Vector3d pw(sc.points[3 * px], sc.points[3 * px + 1], sc.points[3 * px + 2]);
        const Eigen::Vector3d pc(sc.local[3 * px], sc.local[3 * px + 1], sc.local[3 * px + 2]);
        // The world point seen from the camera is the local point.
        EXPECT_LT((c.cam_from_world * pw - pc).norm(), 1e-5);
        // depth = z, and the SfM unprojection of (u, v, depth) through the fitted camera lands on
        // the world point (the depth path of the model builder agrees with the point-map path).
        EXPECT_FLOAT_EQ(fp.depth[px], sc.local[3 * px + 2]);
        EXPECT_LT((UnprojectPixel(c, u, v, fp.depth[px]) - pw).norm(), 1e-4);
        // world_points are Pi3's; confidence = sigmoid(logit) for both maps.
        EXPECT_EQ(fp.world_points[3 * px], sc.points[3 * px]);
        EXPECT_NEAR(fp.depth_conf[px], 1.0 / (1.0 + std::exp(-sc.conf[px])), 1e-7);
        EXPECT_EQ(fp.points_conf[px], fp.depth_conf[px]);
      }
  }
  EXPECT_TRUE(fp.track_candidates.empty());
}

TEST(Pi3Predictions, ConfidenceGateKeepsOutliersOutOfTheFit) {
  Scene sc(/*centred=*/true);
  // Wreck the local points of the low-confidence pixels (logit < 0, sigmoid < 0.5).
  for (int64_t px = 0; px < kS * kH * kW; ++px)
    if (sc.conf[px] < 0) sc.local[3 * px] *= 3.0f;
  Pi3ConversionOptions o;
  const FramePredictions all = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o);
  o.fit_min_confidence = 0.5;
  std::vector<Pi3IntrinsicsFit> fits;
  const FramePredictions gated =
      Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o, nullptr, &fits);
  for (int f = 0; f < kS; ++f) {
    EXPECT_GT(std::abs(all.cameras[f].fx - sc.cams[f].fx), 1.0);
    EXPECT_NEAR(gated.cameras[f].fx, sc.cams[f].fx, 1e-4 * sc.cams[f].fx);
    EXPECT_LT(fits[f].pixels, kW * kH);
    EXPECT_GT(fits[f].pixels, kW * kH / 4);
  }
}

// Pad mode: the white padding is not the scene, and Pi3's local points there follow no camera.
// With the content geometry given, the fit uses only the image's own pixels.
TEST(Pi3Predictions, PaddingStaysOutOfTheIntrinsicsFit) {
  Scene sc(/*centred=*/true);
  image::ImageGeometry g;
  g.pad_left = 10;
  g.resized_width = kW - 20;  // 10 white columns each side
  g.pad_top = 0;
  g.visible_height = kH;
  for (int f = 0; f < kS; ++f)
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u)
        if (!g.Contains(u + 0.5, v + 0.5)) sc.local[3 * ((static_cast<int64_t>(f) * kH + v) * kW + u)] *= 4.0f;
  Pi3ConversionOptions o;
  const FramePredictions all = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o);
  o.content.assign(kS, g);
  std::vector<Pi3IntrinsicsFit> fits;
  const FramePredictions masked = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o, nullptr, &fits);
  for (int f = 0; f < kS; ++f) {
    EXPECT_GT(std::abs(all.cameras[f].fx - sc.cams[f].fx), 1.0);
    EXPECT_NEAR(masked.cameras[f].fx, sc.cams[f].fx, 1e-4 * sc.cams[f].fx);
    EXPECT_NEAR(masked.cameras[f].fy, sc.cams[f].fy, 1e-4 * sc.cams[f].fy);
    EXPECT_EQ(fits[f].pixels, (kW - 20) * kH);
  }
  o.content.resize(1);
  EXPECT_THROW(Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, o), Error);
}

TEST(Pi3Predictions, DegenerateFocalIsClampedWithAWarning) {
  Scene sc(/*centred=*/true);
  for (int64_t px = 0; px < kH * kW; ++px)
    sc.local[3 * px] = -sc.local[3 * px];  // frame 0 mirrored: fx < 0
  std::vector<Notice> warnings;
  std::vector<Pi3IntrinsicsFit> fits;
  const FramePredictions fp = Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses,
                                                    Pi3ConversionOptions(), &warnings, &fits);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].subject, "frame 0");
  EXPECT_NE(warnings[0].text.find("frame 0: "), std::string::npos) << warnings[0].text;
  EXPECT_TRUE(fits[0].clamped);
  EXPECT_GT(fp.cameras[0].fx, 0);
  EXPECT_NEAR(fp.cameras[1].fx, sc.cams[1].fx, 1e-4 * sc.cams[1].fx);
}

TEST(Pi3Predictions, BuildsAModelWhosePointsReprojectOntoTheirPixels) {
  Scene sc(/*centred=*/true);
  const FramePredictions fp =
      Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, Pi3ConversionOptions());
  image::ImageGeometry g;
  g.original_width = g.resized_width = g.tensor_width = kW;
  g.original_height = g.resized_height = g.tensor_height = g.visible_height = kH;
  for (PointSource source : {PointSource::kDepth, PointSource::kPointMap}) {
    BuildModelOptions o;
    o.points = source;
    o.conf_percentile = 0;
    o.max_points = 0;
    o.max_track_views = 0;
    o.min_track_length = 1;
    BuildModelStats st;
    const colmap::Reconstruction rec = BuildReconstruction(
        o, fp, std::vector<image::ImageGeometry>(kS, g), {"a", "b", "c"}, &st);
    EXPECT_EQ(st.points, kS * kH * kW);
    ASSERT_EQ(rec.cameras.size(), static_cast<size_t>(kS));
    // PINHOLE in COLMAP's convention: principal point + 0.5.
    EXPECT_NEAR(rec.cameras.at(1).params[0], sc.cams[0].fx, 1e-2);
    EXPECT_NEAR(rec.cameras.at(1).params[2], (kW - 1) / 2.0 + 0.5, 1e-9);
    double worst = 0;
    for (const auto& [id, p] : rec.points3D) worst = std::max(worst, p.error);
    EXPECT_LT(worst, 1e-2) << (source == PointSource::kDepth ? "depth" : "point map");
  }
}

TEST(Pi3Predictions, BadShapesAreNamed) {
  Scene sc(true);
  auto error = [&](const Tensor& local, const Tensor& pts, const Tensor& conf,
                   const Tensor& poses) {
    try {
      Pi3ToFramePredictions(local, pts, conf, poses, Pi3ConversionOptions());
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error(sc.local.Reshape({kS, kH * kW, 3}), sc.points, sc.conf, sc.poses)
                .find("local_points must be [S, H, W, 3]"),
            std::string::npos);
  EXPECT_NE(error(sc.local, sc.points, sc.conf, Tensor({kS, 3, 4}))
                .find("camera_poses have shape [3, 3, 4]"),
            std::string::npos);
  EXPECT_NE(
      error(sc.local, sc.points, Tensor({kS, kH, kW, 2}), sc.poses).find("Pi3 conf has shape"),
      std::string::npos);
  Pi3ConversionOptions bad;
  bad.fit_min_confidence = 1.5;
  EXPECT_THROW(Pi3ToFramePredictions(sc.local, sc.points, sc.conf, sc.poses, bad), Error);
  models::Pi3Outputs empty;
  EXPECT_THROW(Pi3ToFramePredictions(empty, Pi3ConversionOptions()), Error);
}

}  // namespace
}  // namespace gth::sfm
