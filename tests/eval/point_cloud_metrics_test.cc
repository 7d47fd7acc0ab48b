#include "eval/point_cloud_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/check.h"
#include "test_util.h"

namespace gth::eval {
namespace {

constexpr double kDeg = M_PI / 180.0;

// n x n lattice with spacing h in the z = 0 plane.
std::vector<Eigen::Vector3d> Lattice(int n, double h) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) pts.emplace_back(i * h, j * h, 0.0);
  }
  return pts;
}

// A bumpy, asymmetric surface (ICP has a unique answer on it).
std::vector<Eigen::Vector3d> Bumpy(int n) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = i / static_cast<double>(n), y = j / static_cast<double>(n);
      pts.emplace_back(x, y, 0.15 * std::sin(5 * x) * std::cos(3 * y) + 0.1 * x * y);
    }
  }
  return pts;
}

std::vector<Eigen::Vector3d> Apply(const Eigen::Isometry3d& t, std::vector<Eigen::Vector3d> pts) {
  for (auto& p : pts) p = t * p;
  return pts;
}

TEST(KdTreeTest, MatchesBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector3d> pts(1500), queries(300);
  for (auto& p : pts) p = gth::testing::Draw3([&] { return u(rng); }, [&] { return u(rng); }, [&] { return u(rng); });
  for (auto& q : queries) q = gth::testing::Draw3([&] { return u(rng); }, [&] { return u(rng); }, [&] { return u(rng); });
  KdTree tree(pts);
  std::vector<int> idx;
  std::vector<double> dist;
  tree.Nearest(queries, &idx, &dist);
  std::vector<std::vector<int>> knn = tree.Knn(queries, 5);
  for (size_t q = 0; q < queries.size(); ++q) {
    std::vector<std::pair<double, int>> all;
    for (size_t i = 0; i < pts.size(); ++i) all.emplace_back((pts[i] - queries[q]).norm(), i);
    std::sort(all.begin(), all.end());
    EXPECT_EQ(idx[q], all[0].second);
    EXPECT_NEAR(dist[q], all[0].first, 1e-12);
    ASSERT_EQ(knn[q].size(), 5u);
    for (int k = 0; k < 5; ++k) EXPECT_EQ(knn[q][k], all[k].second);
  }
}

TEST(PointCloudMetricsTest, CloudShiftedByDHasAccuracyAndCompletenessD) {
  // A lattice (spacing 0.1) shifted by d = 0.03 along its normal: every point's nearest
  // neighbour is its own copy at distance d (the next one is sqrt(0.1^2 + d^2) away).
  const double d = 0.03;
  std::vector<Eigen::Vector3d> gt = Lattice(20, 0.1), pred = gt;
  for (auto& p : pred) p.z() += d;
  PointCloudMetrics m = ComputePointCloudMetrics(pred, gt);
  EXPECT_NEAR(m.accuracy_mean, d, 1e-12);
  EXPECT_NEAR(m.accuracy_median, d, 1e-12);
  EXPECT_NEAR(m.completeness_mean, d, 1e-12);
  EXPECT_NEAR(m.completeness_median, d, 1e-12);
  EXPECT_NEAR(m.chamfer, d, 1e-12);
  EXPECT_NEAR(m.nc_mean, 1.0, 1e-12);
  EXPECT_NEAR(m.nc_median, 1.0, 1e-12);
  EXPECT_EQ(m.num_pred, 400);
}

TEST(PointCloudMetricsTest, AccuracyAndCompletenessAreOneSided) {
  // GT = one point at the origin; pred = it plus one at distance 2.
  // Accuracy: mean of {0, 2} = 1; Completeness: 0.
  std::vector<Eigen::Vector3d> gt = {{0, 0, 0}}, pred = {{0, 0, 0}, {2, 0, 0}};
  PointCloudMetrics m = ComputePointCloudMetrics(pred, gt, 3);
  EXPECT_NEAR(m.accuracy_mean, 1.0, 1e-12);
  EXPECT_NEAR(m.accuracy_median, 1.0, 1e-12);
  EXPECT_NEAR(m.completeness_mean, 0.0, 1e-12);
  EXPECT_NEAR(m.chamfer, 0.5, 1e-12);
}

TEST(PointCloudMetricsTest, TiltedPlaneHasNormalConsistencyCosAlpha) {
  const double alpha = 25 * kDeg;
  std::vector<Eigen::Vector3d> gt = Lattice(15, 0.1);
  Eigen::Isometry3d tilt = Eigen::Isometry3d::Identity();
  tilt.linear() = AxisAngle(Eigen::Vector3d::UnitX(), alpha);
  std::vector<Eigen::Vector3d> pred = Apply(tilt, gt);
  PointCloudMetrics m = ComputePointCloudMetrics(pred, gt);
  EXPECT_NEAR(m.nc_mean, std::cos(alpha), 1e-9);
  EXPECT_NEAR(m.nc_median, std::cos(alpha), 1e-9);
}

TEST(NormalsTest, PlaneAndSphere) {
  std::vector<Eigen::Vector3d> plane = Lattice(10, 0.2);
  for (const auto& n : EstimateNormalsPca(plane, 30)) EXPECT_NEAR(std::abs(n.z()), 1.0, 1e-12);
  std::vector<Eigen::Vector3d> sphere;
  for (int i = 1; i < 40; ++i) {
    for (int j = 0; j < 80; ++j) {
      const double th = M_PI * i / 40, ph = 2 * M_PI * j / 80;
      sphere.emplace_back(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    }
  }
  std::vector<Eigen::Vector3d> normals = EstimateNormalsPca(sphere, 30);
  for (size_t i = 0; i < sphere.size(); ++i) {
    EXPECT_GT(std::abs(normals[i].dot(sphere[i])), 0.99) << i;
  }
  // Fewer than 3 points: the fallback normal.
  std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_EQ(EstimateNormalsPca(two, 30)[0], Eigen::Vector3d::UnitZ());
}

TEST(IcpTest, RecoversASmallRigidMotion) {
  std::vector<Eigen::Vector3d> gt = Bumpy(40);
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
  motion.linear() = AxisAngle(Eigen::Vector3d(1, 2, 3), 2 * kDeg);
  motion.translation() = Eigen::Vector3d(0.02, -0.01, 0.015);
  std::vector<Eigen::Vector3d> pred = Apply(motion.inverse(), gt);
  KdTree tree(gt);
  IcpOptions options;
  options.max_iterations = 100;
  IcpResult r = IcpPointToPoint(pred, gt, tree, options);
  EXPECT_LT((r.target_from_source.matrix() - motion.matrix()).norm(), 1e-6);
  EXPECT_NEAR(r.fitness, 1.0, 1e-12);
  EXPECT_LT(r.inlier_rmse, 1e-6);
  EXPECT_TRUE(r.converged);
}

TEST(IcpTest, OneStepWhenEveryMatchIsRight) {
  // A lattice (spacing 0.1) with bumps, shifted by (0.02, 0.01, 0): every point's nearest
  // neighbour is its own copy, so the first Kabsch step is exact; the second changes nothing and
  // stops the loop (fitness and RMSE unchanged).
  std::vector<Eigen::Vector3d> gt = Lattice(12, 0.1);
  for (auto& p : gt) p.z() = 0.02 * std::sin(7 * p.x()) + 0.01 * p.y();
  Eigen::Isometry3d shift = Eigen::Isometry3d::Identity();
  shift.translation() = Eigen::Vector3d(0.02, 0.01, 0);
  std::vector<Eigen::Vector3d> pred = Apply(shift, gt);
  KdTree tree(gt);
  IcpOptions one;
  one.max_iterations = 1;
  IcpResult r1 = IcpPointToPoint(pred, gt, tree, one);
  EXPECT_EQ(r1.iterations, 1);
  EXPECT_FALSE(r1.converged);
  EXPECT_LT((r1.target_from_source.translation() + shift.translation()).norm(), 1e-12);
  IcpResult r = IcpPointToPoint(pred, gt, tree);
  EXPECT_EQ(r.iterations, 2);
  EXPECT_TRUE(r.converged);
}

TEST(IcpTest, ThresholdExcludesFarPoints) {
  // One source point 5 away from everything: fitness n / (n + 1), and it does not pull the fit.
  std::vector<Eigen::Vector3d> gt = Bumpy(10), pred = gt;
  pred.emplace_back(5, 5, 5);
  KdTree tree(gt);
  IcpResult r = IcpPointToPoint(pred, gt, tree);
  EXPECT_NEAR(r.fitness, 100.0 / 101.0, 1e-12);
  EXPECT_LT((r.target_from_source.matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-12);
  EXPECT_LT(r.inlier_rmse, 1e-12);
}

TEST(MedianNormalizationTest, ScaledAndShiftedCopyMapsOntoGt) {
  // pred = 3 gt + (0, 0, 5): subtracting each median z and scaling by gt_scale / pred_scale = 1/3
  // gives back gt minus its own median z, exactly.
  std::vector<Eigen::Vector3d> gt = Bumpy(20), pred;
  for (const auto& p : gt) pred.push_back(3 * p + Eigen::Vector3d(0, 0, 5));
  MedianNormalization n = ComputeMedianNormalization(pred, gt);
  EXPECT_NEAR(n.pred_multiplier, 1.0 / 3.0, 1e-12);
  for (size_t i = 0; i < gt.size(); ++i) {
    EXPECT_LT((n.ApplyPred(pred[i]) - n.ApplyGt(gt[i])).norm(), 1e-12);
  }
  PointCloudEvalOptions options;
  options.icp = false;
  PointCloudMetrics m = EvaluatePointClouds(pred, gt, options);
  EXPECT_LT(m.accuracy_mean, 1e-12);
  EXPECT_LT(m.completeness_mean, 1e-12);
}

TEST(MedianNormalizationTest, HandComputedMediansAndScaleClip) {
  // GT z = {1, 2, 10}: median 2. After the shift the points are (0,0,-1), (1,0,0), (0,1,8);
  // per-axis median centre (0, 0, 0); radii 1, 1, 8 -> scale 1.
  std::vector<Eigen::Vector3d> gt = {{0, 0, 1}, {1, 0, 2}, {0, 1, 10}};
  // A tiny prediction: its scale 1e-5 is clipped to 1e-3.
  std::vector<Eigen::Vector3d> pred;
  for (const auto& p : gt) pred.push_back(1e-5 * p);
  MedianNormalization n = ComputeMedianNormalization(pred, gt);
  EXPECT_NEAR(n.gt_z_shift, 2.0, 1e-15);
  EXPECT_NEAR(n.gt_scale, 1.0, 1e-15);
  EXPECT_NEAR(n.pred_scale, 1e-5, 1e-18);
  EXPECT_NEAR(n.pred_multiplier, 1e3, 1e-9);
}

TEST(PointCloudProtocolTest, DepthViewsOfAPlaneRecoverTheGeometry) {
  // Two GT views of the plane z = 2 (in camera 0), GT 8x6 at fx = fy = 4, cx = 4, cy = 3; the
  // prediction has 16x12 pixels, a different world frame and half the scale. In camera-0
  // coordinates the prediction is exactly half the GT, so after the median normalisation the
  // clouds coincide.
  std::vector<PointCloudView> views(2);
  Eigen::Isometry3d pred_from_gt = Eigen::Isometry3d::Identity();
  pred_from_gt.linear() = AxisAngle(Eigen::Vector3d(0, 1, 0), 30 * kDeg);
  pred_from_gt.translation() = Eigen::Vector3d(1, 2, 3);
  for (int v = 0; v < 2; ++v) {
    PointCloudView& view = views[v];
    view.gt_width = 8;
    view.gt_height = 6;
    view.fx = view.fy = 4;
    view.cx = 4;
    view.cy = 3;
    view.gt_world_from_cam.translation() = Eigen::Vector3d(0.1 * v, 0, 0);
    view.gt_depth.assign(48, 2.0f);
    view.gt_depth[0] = 0;  // invalid pixel
    view.pred_width = 16;
    view.pred_height = 12;
    view.pred_world_from_cam = pred_from_gt * view.gt_world_from_cam;
    for (int r = 0; r < 12; ++r) {
      for (int c = 0; c < 16; ++c) {
        // Nearest GT pixel (floor(c / 2), floor(r / 2)); intrinsics scaled by 2.
        Eigen::Vector3d cam((c - 8) * 2.0 / 8, (r - 6) * 2.0 / 8, 2.0);
        Eigen::Vector3d world = view.gt_world_from_cam * cam;
        view.pred_points.push_back(0.5 * (pred_from_gt * world));
      }
    }
    view.pred_world_from_cam.translation() *= 0.5;
  }
  PointCloudEvalOptions options;
  options.crop_size = 8;
  ProtocolClouds clouds = BuildProtocolClouds(views, options);
  // 8x8 crop per view (rows 2..9, cols 4..11): the invalid GT pixel (0,0) maps to rows 0-1,
  // cols 0-1, outside the crop, so 64 points per view.
  EXPECT_EQ(clouds.gt.size(), 128u);
  ASSERT_EQ(clouds.pred.size(), 128u);
  // GT of view 0, first crop pixel (r = 2, c = 4) at z = 2 minus the median z (2): (-1, -1, 0).
  EXPECT_LT((clouds.gt[0] - Eigen::Vector3d(-1.0, -1.0, 0.0)).norm(), 1e-12);
  EXPECT_NEAR(clouds.normalization.pred_multiplier, 2.0, 1e-9);
  PointCloudMetrics m = EvaluateDepthViews(views, options);
  EXPECT_LT(m.accuracy_mean, 1e-6);
  EXPECT_LT(m.completeness_mean, 1e-6);
  EXPECT_NEAR(m.nc_mean, 1.0, 1e-9);
}

TEST(PointCloudProtocolTest, BadInputsThrow) {
  EXPECT_THROW(ComputePointCloudMetrics({}, {{0, 0, 0}}), gth::Error);
  std::vector<PointCloudView> views(1);
  views[0].gt_width = 2;
  views[0].gt_height = 2;
  views[0].gt_depth.assign(3, 1.0f);  // wrong size
  EXPECT_THROW(BuildProtocolClouds(views), gth::Error);
  PointCloudEvalOptions bad;
  bad.icp_options.max_correspondence_distance = 0;
  EXPECT_THROW(bad.Check(), gth::Error);
}

}  // namespace
}  // namespace gth::eval
