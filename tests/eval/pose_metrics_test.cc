#include "eval/pose_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/check.h"
#include "test_util.h"

namespace gth::eval {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Isometry3d Pose(const Eigen::Matrix3d& r, const Eigen::Vector3d& c) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = r;
  p.translation() = c;
  return p;
}

// A helix of cameras with varied orientations (centres not collinear).
std::vector<Eigen::Isometry3d> Helix(int n) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < n; ++i) {
    const double a = 0.4 * i;
    Eigen::Vector3d c(2 * std::cos(a), 2 * std::sin(a), 0.3 * i);
    poses.push_back(Pose(AxisAngle(Eigen::Vector3d(0.2, 1, 0.1 * i), a), c));
  }
  return poses;
}

TEST(TrajectoryMetricsTest, SimilarityCopyHasZeroErrorAndRecoversTheTransform) {
  const std::vector<Eigen::Isometry3d> gt = Helix(12);
  Sim3d pred_from_gt;
  pred_from_gt.scale = 0.25;
  pred_from_gt.rotation = AxisAngle(Eigen::Vector3d(1, 1, 0), 120 * kDeg);
  pred_from_gt.translation = Eigen::Vector3d(5, -1, 2);
  std::vector<Eigen::Isometry3d> pred;
  for (const auto& p : gt) pred.push_back(pred_from_gt.TransformPose(p));

  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred);
  ASSERT_TRUE(m.valid) << m.invalid_reason;
  EXPECT_EQ(m.num_frames, 12);
  EXPECT_NEAR(m.gt_from_pred.scale, 4.0, 1e-12);
  EXPECT_LT((m.gt_from_pred.rotation - pred_from_gt.rotation.transpose()).norm(), 1e-12);
  EXPECT_LT(m.ate_rmse, 1e-12);
  EXPECT_LT(m.rot_max_deg, 1e-6);
  EXPECT_EQ(m.rpe_pairs, 11);
  EXPECT_LT(m.rpe_trans_rmse, 1e-12);
  EXPECT_LT(m.rpe_rot_rmse_deg, 1e-6);
}

TEST(TrajectoryMetricsTest, IncrementalRotationOffsetGivesKnownRpe) {
  // GT cameras all axis-aligned; the prediction has the same centres but camera i is turned by
  // i * theta about its z axis. Every consecutive relative rotation is then off by exactly theta,
  // and the relative translation dc of pair (i, i+1) is seen rotated by -i * theta:
  // |R_z(-i theta) dc - dc| = 2 sin(i theta / 2) |dc_xy|.
  const double theta = 3.0;  // degrees
  std::vector<Eigen::Isometry3d> gt, pred;
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d c(std::cos(0.7 * i), std::sin(0.7 * i), 0.1 * i * i);
    gt.push_back(Pose(Eigen::Matrix3d::Identity(), c));
    pred.push_back(Pose(AxisAngle(Eigen::Vector3d::UnitZ(), i * theta * kDeg), c));
  }
  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred);
  ASSERT_TRUE(m.valid);
  EXPECT_NEAR(m.gt_from_pred.scale, 1.0, 1e-12);
  EXPECT_LT(m.ate_rmse, 1e-12);
  ASSERT_EQ(m.rpe_pairs, 7);
  double sq = 0, sum = 0;
  for (int i = 0; i < 7; ++i) {
    EXPECT_NEAR(m.rpe_rot_errors_deg[i], theta, 1e-9) << i;
    const Eigen::Vector3d dc = gt[i + 1].translation() - gt[i].translation();
    const double expected = 2 * std::sin(i * theta * kDeg / 2) * dc.head<2>().norm();
    EXPECT_NEAR(m.rpe_trans_errors[i], expected, 1e-12) << i;
    sq += expected * expected;
    sum += expected;
  }
  EXPECT_NEAR(m.rpe_rot_mean_deg, theta, 1e-9);
  EXPECT_NEAR(m.rpe_rot_rmse_deg, theta, 1e-9);
  EXPECT_NEAR(m.rpe_trans_rmse, std::sqrt(sq / 7), 1e-12);
  EXPECT_NEAR(m.rpe_trans_mean, sum / 7, 1e-12);
  // Absolute rotation errors 0, 3, ..., 21 degrees.
  EXPECT_NEAR(m.rot_mean_deg, 10.5, 1e-9);
  EXPECT_NEAR(m.rot_max_deg, 21.0, 1e-9);
  EXPECT_NEAR(m.rot_median_deg, 10.5, 1e-9);
}

TEST(TrajectoryMetricsTest, RpeRotMeanAndRmseDifferAsDefined) {
  // Offsets 0, 0, 3, 3 + 4 about one axis: relative errors 0, 3, 4 -> mean 7/3, RMSE 5/sqrt(3).
  std::vector<Eigen::Isometry3d> gt, pred;
  const double offsets[] = {0, 0, 3, 7};
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector3d c(i, i * i, 0);
    gt.push_back(Pose(Eigen::Matrix3d::Identity(), c));
    pred.push_back(Pose(AxisAngle(Eigen::Vector3d::UnitZ(), offsets[i] * kDeg), c));
  }
  TrajectoryMetricsOptions o;
  o.align = false;
  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred, o);
  EXPECT_NEAR(m.rpe_rot_mean_deg, 7.0 / 3.0, 1e-9);
  EXPECT_NEAR(m.rpe_rot_rmse_deg, 5.0 / std::sqrt(3.0), 1e-9);
}

TEST(TrajectoryMetricsTest, ConstantCameraRotationOffsetHasNoRotationalDrift) {
  // Camera i turned by the same D: the relative rotations are unchanged, so RPE-rot = 0 while
  // every absolute rotation error is angle(D).
  std::vector<Eigen::Isometry3d> gt, pred;
  const Eigen::Matrix3d d = AxisAngle(Eigen::Vector3d(1, 0, 1), 5 * kDeg);
  for (int i = 0; i < 6; ++i) {
    Eigen::Vector3d c(i, std::sin(i), std::cos(2 * i));
    gt.push_back(Pose(Eigen::Matrix3d::Identity(), c));
    pred.push_back(Pose(d, c));
  }
  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred);
  EXPECT_LT(m.rpe_rot_rmse_deg, 1e-9);
  EXPECT_NEAR(m.rot_mean_deg, 5.0, 1e-9);
  EXPECT_NEAR(m.rot_max_deg, 5.0, 1e-9);
}

TEST(TrajectoryMetricsTest, UnalignedTranslationErrorsByHand) {
  // Without alignment: position errors 0, 3, 4 -> RMSE sqrt(25/3), mean 7/3, median 3, max 4.
  std::vector<Eigen::Isometry3d> gt = {Pose(Eigen::Matrix3d::Identity(), {0, 0, 0}),
                                       Pose(Eigen::Matrix3d::Identity(), {1, 0, 0}),
                                       Pose(Eigen::Matrix3d::Identity(), {0, 1, 0})};
  std::vector<Eigen::Isometry3d> pred = {Pose(Eigen::Matrix3d::Identity(), {0, 0, 0}),
                                         Pose(Eigen::Matrix3d::Identity(), {1, 3, 0}),
                                         Pose(Eigen::Matrix3d::Identity(), {0, 1, 4})};
  TrajectoryMetricsOptions o;
  o.align = false;
  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred, o);
  ASSERT_TRUE(m.valid);
  EXPECT_NEAR(m.ate_rmse, std::sqrt(25.0 / 3.0), 1e-12);
  EXPECT_NEAR(m.ate_mean, 7.0 / 3.0, 1e-12);
  EXPECT_EQ(m.ate_median, 3.0);
  EXPECT_EQ(m.ate_max, 4.0);
  // RPE-trans: pair (0,1) off by (0,3,0), pair (1,2) by (0,-3,4) -> 3 and 5.
  ASSERT_EQ(m.rpe_pairs, 2);
  EXPECT_NEAR(m.rpe_trans_errors[0], 3.0, 1e-12);
  EXPECT_NEAR(m.rpe_trans_errors[1], 5.0, 1e-12);
  EXPECT_NEAR(m.rpe_trans_rmse, std::sqrt(17.0), 1e-12);
}

TEST(TrajectoryMetricsTest, ConstantShiftIsRemovedByAlignment) {
  std::vector<Eigen::Isometry3d> gt = Helix(6), pred = gt;
  for (auto& p : pred) p.translation() += Eigen::Vector3d(0.5, 0, 0);
  TrajectoryMetricsOptions o;
  o.align = false;
  EXPECT_NEAR(ComputeTrajectoryMetrics(gt, pred, o).ate_rmse, 0.5, 1e-12);
  EXPECT_NEAR(ComputeTrajectoryMetrics(gt, pred, o).rpe_trans_rmse, 0.0, 1e-12);
  EXPECT_LT(ComputeTrajectoryMetrics(gt, pred).ate_rmse, 1e-12);
}

TEST(TrajectoryMetricsTest, NoisyCentresGiveAteNearTheNoise) {
  // Noise sigma per axis on the predicted centres of a Sim(3) copy: after alignment the ATE is
  // about sigma * sqrt(3) (slightly less: the fit absorbs 7 of the 3n degrees of freedom).
  std::vector<Eigen::Isometry3d> gt = Helix(400);
  Sim3d pred_from_gt;
  pred_from_gt.scale = 3;
  pred_from_gt.rotation = AxisAngle(Eigen::Vector3d(0, 1, 1), 40 * kDeg);
  std::mt19937 rng(11);
  const double sigma = 0.02;                             // GT units
  std::normal_distribution<double> noise(0, sigma * 3);  // in pred units
  std::vector<Eigen::Isometry3d> pred;
  for (const auto& p : gt) {
    Eigen::Isometry3d q = pred_from_gt.TransformPose(p);
    q.translation() += gth::testing::Draw3([&] { return noise(rng); }, [&] { return noise(rng); }, [&] { return noise(rng); });
    pred.push_back(q);
  }
  TrajectoryMetrics m = ComputeTrajectoryMetrics(gt, pred);
  ASSERT_TRUE(m.valid);
  EXPECT_NEAR(m.gt_from_pred.scale, 1.0 / 3.0, 1e-3);
  EXPECT_NEAR(m.ate_rmse, sigma * std::sqrt(3.0), 0.08 * sigma * std::sqrt(3.0));
  EXPECT_LT(m.rot_max_deg, 0.2);
}

TEST(TrajectoryMetricsTest, DegenerateTrajectoriesAreInvalid) {
  std::vector<Eigen::Isometry3d> two = Helix(2);
  TrajectoryMetrics m = ComputeTrajectoryMetrics(two, two);
  EXPECT_FALSE(m.valid);
  EXPECT_TRUE(std::isnan(m.ate_rmse));
  std::vector<Eigen::Isometry3d> line;
  for (int i = 0; i < 5; ++i) line.push_back(Pose(Eigen::Matrix3d::Identity(), {1.0 * i, 0, 0}));
  EXPECT_FALSE(ComputeTrajectoryMetrics(line, line).valid);
  EXPECT_THROW(ComputeTrajectoryMetrics(Helix(3), Helix(4)), gth::Error);
  TrajectoryMetricsOptions bad;
  bad.rpe_delta = 0;
  EXPECT_THROW(ComputeTrajectoryMetrics(Helix(3), Helix(3), bad), gth::Error);
}

TEST(PoseAucTest, HandMadeErrorList) {
  // tau = 30: bins 0 -> 30/30, 1 -> 29/30, 29 -> 1/30, 30.0 (last bin closed) -> 1/30, 31 -> 0,
  // NaN -> 0. Sum 61/30 over 6 errors.
  EXPECT_NEAR(PoseAuc({0.5, 1.5, 29.5, 30.0, 31.0, NAN}, 30), 61.0 / 180.0, 1e-15);
  EXPECT_NEAR(PoseAuc({0.0, 2.99, 3.0}, 3), (1.0 + 1.0 / 3 + 1.0 / 3) / 3, 1e-15);
  EXPECT_EQ(PoseAuc({0, 0, 0}, 30), 1.0);
  EXPECT_EQ(PoseAuc({180, 90}, 30), 0.0);
  EXPECT_TRUE(std::isnan(PoseAuc({}, 30)));
  EXPECT_EQ(FractionBelow({1, 5, 6, NAN}, 5), 0.25);
}

TEST(RelativePoseTest, SimilarityCopyIsPerfect) {
  const std::vector<Eigen::Isometry3d> gt = Helix(7);
  Sim3d s;
  s.scale = 7;
  s.rotation = AxisAngle(Eigen::Vector3d(3, 1, 2), 1.0);
  s.translation = Eigen::Vector3d(1, 2, 3);
  std::vector<std::optional<Eigen::Isometry3d>> pred;
  for (const auto& p : gt) pred.push_back(s.TransformPose(p));
  RelativePoseMetrics m = ComputeRelativePoseMetrics(gt, pred);
  EXPECT_EQ(m.num_pairs, 21);
  EXPECT_EQ(m.num_registered_pairs, 21);
  EXPECT_LT(m.rre_mean_deg, 1e-6);
  EXPECT_LT(m.rte_mean_deg, 1e-6);
  EXPECT_EQ(m.auc[30], 1.0);
  EXPECT_EQ(m.rra[5], 1.0);
}

TEST(RelativePoseTest, OneTurnedCameraGivesHandComputedPairErrors) {
  // Four axis-aligned GT cameras with centres in the z = 0 plane; camera 2 is predicted turned
  // by 10 degrees about its z axis. Pairs with camera 2 get RRE = 10. The direction from camera 2
  // to camera i < 2 lies in its xy plane and is turned by 10 too (RTE = 10), while the direction
  // seen from camera 3 to camera 2 is unchanged (RTE = 0).
  // Pair errors: (0,1) 0, (0,2) 10, (0,3) 0, (1,2) 10, (1,3) 0, (2,3) 10.
  std::vector<Eigen::Isometry3d> gt;
  const Eigen::Vector3d centres[] = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {3, 1, 0}};
  for (const auto& c : centres) gt.push_back(Pose(Eigen::Matrix3d::Identity(), c));
  std::vector<std::optional<Eigen::Isometry3d>> pred(gt.begin(), gt.end());
  pred[2] = Pose(AxisAngle(Eigen::Vector3d::UnitZ(), 10 * kDeg), centres[2]);
  RelativePoseMetrics m = ComputeRelativePoseMetrics(gt, pred);
  ASSERT_EQ(m.num_pairs, 6);
  const double expected_rre[] = {0, 10, 0, 10, 0, 10};
  const double expected_rte[] = {0, 10, 0, 10, 0, 0};
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(m.pairs[k].rre_deg, expected_rre[k], 1e-9) << k;
    EXPECT_NEAR(m.pairs[k].rte_deg, expected_rte[k], 1e-9) << k;
  }
  EXPECT_NEAR(m.auc[30], (3 * 1.0 + 3 * 20.0 / 30.0) / 6.0, 1e-12);
  EXPECT_NEAR(m.auc[5], 0.5, 1e-12);
  EXPECT_NEAR(m.rra[5], 0.5, 1e-12);
  EXPECT_NEAR(m.rta[5], 4.0 / 6.0, 1e-12);
  EXPECT_NEAR(m.rra[15], 1.0, 1e-12);
  EXPECT_NEAR(m.rre_mean_deg, 5.0, 1e-9);
  EXPECT_NEAR(m.rte_mean_deg, 20.0 / 6.0, 1e-9);
}

TEST(RelativePoseTest, UnregisteredFramesAreFailures) {
  const std::vector<Eigen::Isometry3d> gt = Helix(4);
  std::vector<std::optional<Eigen::Isometry3d>> pred(gt.begin(), gt.end());
  pred[3].reset();
  RelativePoseMetrics m = ComputeRelativePoseMetrics(gt, pred);
  EXPECT_EQ(m.num_pairs, 6);
  EXPECT_EQ(m.num_registered_pairs, 3);
  EXPECT_NEAR(m.auc[30], 0.5, 1e-12);
  EXPECT_NEAR(m.auc_registered[30], 1.0, 1e-12);
  EXPECT_NEAR(m.rra[30], 0.5, 1e-12);
  EXPECT_NEAR(m.rra_registered[30], 1.0, 1e-12);
}

TEST(RelativePoseTest, ZeroBaselinePairHasNoTranslationError) {
  // Cameras 0 and 1 coincide (like templeSR0001 and templeSR0011): the pair counts for RRE and
  // AUC (with its RRE alone) but not for RTE or RTA.
  std::vector<Eigen::Isometry3d> gt = {Pose(Eigen::Matrix3d::Identity(), {0, 0, 0}),
                                       Pose(Eigen::Matrix3d::Identity(), {0, 0, 0}),
                                       Pose(Eigen::Matrix3d::Identity(), {1, 0, 0})};
  std::vector<std::optional<Eigen::Isometry3d>> pred(gt.begin(), gt.end());
  pred[1] = Pose(AxisAngle(Eigen::Vector3d::UnitX(), 2 * kDeg), Eigen::Vector3d(0.01, 0, 0));
  RelativePoseMetrics m = ComputeRelativePoseMetrics(gt, pred);
  EXPECT_FALSE(m.pairs[0].has_baseline);
  EXPECT_TRUE(std::isnan(m.pairs[0].rte_deg));
  EXPECT_NEAR(m.pairs[0].error_deg, 2.0, 1e-9);
  EXPECT_TRUE(m.pairs[1].has_baseline);
  EXPECT_NEAR(m.rta[5], 1.0, 1e-12);  // over the 2 pairs with a baseline
}

}  // namespace
}  // namespace gth::eval
