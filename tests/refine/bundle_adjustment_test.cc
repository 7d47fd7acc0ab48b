// Bundle adjustment on exact projected points (known geometry): recovery from perturbed poses,
// problem bookkeeping (residuals, effective parameters with the gauge fixed), constant blocks,
// outlier rounds, intrinsics, and degenerate inputs.
#include "refine/bundle_adjustment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <unordered_set>

#include "colmap_plugin/reconstruction.h"
#include "core/check.h"
#include "refine/camera_models.h"
#include "refine/reprojection_error.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace gth::refine {
namespace {

using synth::MakeRing;
using synth::RingOptions;
using testing::ComparePoses;
using synth::PerturbPoses;

// Perturbs every point by Gaussian noise of `sigma` (world units).
void PerturbPoints(double sigma, uint64_t seed, colmap::Reconstruction* rec) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, sigma);
  for (auto& [id, point] : rec->points3D) point.xyz += gth::testing::Draw3([&] { return n(rng); }, [&] { return n(rng); }, [&] { return n(rng); });
}

// Poses perturbed as in the issue (3 degrees, 10% of the baseline), points by 2 cm; exact
// observations, so the optimum is the truth up to a similarity.
TEST(BundleAdjust, RecoversPosesFromThreeDegreePerturbationWithExactPoints) {
  RingOptions ring;
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(400, 1.0, 0.0, 1, &gt);
  colmap::Reconstruction rec = gt;
  const double baseline = testing::MedianBaseline(gt);
  PerturbPoses(3.0, 0.1 * baseline, 2, &rec);
  PerturbPoints(0.02, 3, &rec);

  BundleAdjustmentOptions options;
  options.refine_focal_length = false;
  const BundleAdjustmentSummary summary = BundleAdjust(options, &rec);
  ASSERT_TRUE(summary.usable);
  EXPECT_GT(summary.initial_rms_px, 5.0);
  EXPECT_LT(summary.final_rms_px, 1e-4);
  const testing::PoseErrors errors = ComparePoses(rec, gt);
  EXPECT_EQ(errors.num_images, ring.num_images);
  EXPECT_LT(errors.max_rotation_deg, 1e-4);
  EXPECT_LT(errors.max_position, 1e-5 * synth::SceneScale(gt));
  // Nothing is an outlier in exact data.
  EXPECT_EQ(summary.num_observations, static_cast<int>(gt.NumObservations()));
  // Far under the thinning threshold: every point in the solve.
  for (const BundleAdjustmentRound& r : summary.rounds) EXPECT_EQ(r.num_points_refitted, 0);
}

// The greedy rule, checked from its definition: every image keeps min(K, its own) observations,
// and a point left out was not needed, because each of its images already had K from points
// taken before it (longer tracks, or as long with a smaller id).
TEST(ChooseSolvePoints, EveryImageKeepsItsShareAndLongerTracksComeFirst) {
  RingOptions ring;
  colmap::Reconstruction rec = MakeRing(ring);
  testing::AddProjectedPoints(600, 1.5, 0.0, 21, &rec);
  std::map<colmap::image_t, int> own;
  for (const auto& [id, point] : rec.points3D)
    for (const auto& el : point.track) ++own[el.image_id];
  const int k = 40;
  const std::unordered_set<colmap::point3D_t> chosen = ChooseSolvePoints(rec, k);
  ASSERT_GT(chosen.size(), 0u);
  ASSERT_LT(chosen.size(), rec.points3D.size() / 2);
  std::map<colmap::image_t, int> kept;
  for (colmap::point3D_t id : chosen)
    for (const auto& el : rec.points3D.at(id).track) ++kept[el.image_id];
  for (const auto& [image, n] : own) EXPECT_GE(kept[image], std::min(k, n)) << image;
  auto before = [&](colmap::point3D_t a, colmap::point3D_t b) {  // a is considered before b
    const size_t la = rec.points3D.at(a).track.size(), lb = rec.points3D.at(b).track.size();
    return la != lb ? la > lb : a < b;
  };
  for (const auto& [id, point] : rec.points3D) {
    if (chosen.count(id)) continue;
    for (const auto& el : point.track) {
      int earlier = 0;
      for (colmap::point3D_t c : chosen) {
        if (!before(c, id)) continue;
        for (const auto& e : rec.points3D.at(c).track) earlier += e.image_id == el.image_id;
      }
      EXPECT_GE(earlier, k) << "point " << id << " image " << el.image_id;
    }
  }
  EXPECT_EQ(ChooseSolvePoints(rec, 1 << 30).size(), rec.points3D.size());
}

// Thinned solves on exact observations: the optimum is still the truth, for the poses and for
// every point, the ones re-fitted with the poses held as well as the adjusted ones.
TEST(BundleAdjust, ThinnedSolvesRecoverThePosesAndReFitEveryOtherPoint) {
  RingOptions ring;
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(800, 1.0, 0.0, 22, &gt);
  colmap::Reconstruction rec = gt;
  PerturbPoses(3.0, 0.1 * testing::MedianBaseline(gt), 23, &rec);
  PerturbPoints(0.02, 24, &rec);
  BundleAdjustmentOptions options;
  options.refine_focal_length = false;
  options.thin_observations_per_image = 50;
  options.thin_above_observations = 0;
  const BundleAdjustmentSummary summary = BundleAdjust(options, &rec);
  ASSERT_TRUE(summary.usable);
  ASSERT_FALSE(summary.rounds.empty());
  const int adjusted = static_cast<int>(ChooseSolvePoints(gt, 50).size());
  EXPECT_EQ(summary.rounds[0].num_points_refitted, static_cast<int>(gt.points3D.size()) - adjusted);
  EXPECT_GT(summary.rounds[0].num_points_refitted, static_cast<int>(gt.points3D.size()) / 2);
  EXPECT_LT(summary.final_rms_px, 1e-4);  // over every observation of every point
  EXPECT_EQ(summary.num_observations, static_cast<int>(gt.NumObservations()));
  const testing::PoseErrors errors = ComparePoses(rec, gt);
  EXPECT_LT(errors.max_rotation_deg, 1e-4);
  EXPECT_LT(errors.max_position, 1e-5 * synth::SceneScale(gt));
}

TEST(BundleAdjust, NoisyObservationsGiveSubTenthDegreeErrors) {
  RingOptions ring;
  ring.shared_camera = true;  // focal refined, one for all (per-image focals are weaker)
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(400, 1.0, 0.5, 4, &gt);
  colmap::Reconstruction rec = gt;
  PerturbPoses(3.0, 0.1 * testing::MedianBaseline(gt), 5, &rec);
  PerturbPoints(0.02, 6, &rec);
  const BundleAdjustmentSummary summary = BundleAdjust(BundleAdjustmentOptions(), &rec);
  ASSERT_TRUE(summary.usable);
  // 0.5 px Gaussian noise in 2D: RMS of the residual norm close to 0.5 * sqrt(2) (less the
  // fitted degrees of freedom).
  EXPECT_GT(summary.final_rms_px, 0.4);
  EXPECT_LT(summary.final_rms_px, 0.75);
  const testing::PoseErrors errors = ComparePoses(rec, gt);
  EXPECT_LT(errors.max_rotation_deg, 0.1);
  EXPECT_LT(errors.max_position, 0.01 * synth::SceneScale(gt));
  EXPECT_NEAR(rec.cameras.at(1).params[0], ring.focal, 0.005 * ring.focal);
}

// The default ring with one shared camera and 400 points observed with 0.5 px noise.
colmap::Reconstruction SharedRingWithNoisyPoints(uint64_t seed) {
  RingOptions ring;
  ring.shared_camera = true;
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(400, 1.0, 0.5, seed, &gt);
  return gt;
}

AdjustmentPriors PriorsOf(const colmap::Reconstruction& rec, double scale) {
  AdjustmentPriors priors;
  for (const auto& [id, image] : rec.images) priors.cam_from_world[id] = image.cam_from_world;
  for (const auto& [id, camera] : rec.cameras) priors.focal[id] = MeanFocalLength(camera);
  priors.position_sigma = 0.05 * scale;
  return priors;
}

TEST(PriorResiduals, AreTheAngleAndCentreOffsetInSigmas) {
  // A pose 6 degrees about z and 0.2 along x away from its prior, sigmas 3 degrees and 0.1:
  // residuals (0, 0, 2) and (2, 0, 0).
  const Eigen::Quaterniond prior(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Vector3d prior_center(1, -2, 0.5);
  std::unique_ptr<ceres::CostFunction> cost(
      PosePriorError::Create(prior, prior_center, 3 * M_PI / 180, 0.1));
  const Eigen::Quaterniond q =
      (Eigen::Quaterniond(Eigen::AngleAxisd(6 * M_PI / 180, Eigen::Vector3d::UnitZ())) * prior);
  const Eigen::Vector3d t = -(q * (prior_center + Eigen::Vector3d(0.2, 0, 0)));
  const double* blocks[2] = {q.coeffs().data(), t.data()};
  double r[6];
  ASSERT_TRUE(cost->Evaluate(blocks, r, nullptr));
  const double expected[6] = {0, 0, 2, 2, 0, 0};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(r[i], expected[i], 1e-9) << i;
  // The focal prior is relative: 10% above with sigma 5% is log(1.1) / 0.05, and its derivative
  // 1 / (0.05 f) sits at the focal's index.
  FocalPriorError focal(4, 0, 1000, 0.05);
  const double params[4] = {1100, 0.5, 0.5, 0};
  const double* pblock[1] = {params};
  double jacobian[4];
  double* jacobians[1] = {jacobian};
  ASSERT_TRUE(focal.Evaluate(pblock, r, jacobians));
  EXPECT_NEAR(r[0], std::log(1.1) / 0.05, 1e-12);
  EXPECT_NEAR(jacobian[0], 1 / (0.05 * 1100), 1e-12);
  EXPECT_EQ(jacobian[1], 0);
}

TEST(BundleAdjust, PriorsHoldTheGaugeWithoutBiasingWellObservedPoses) {
  // Without priors one pose is held: the model sits in that (perturbed) camera's frame, 3
  // degrees off the truth. With priors the model stays where the perturbed poses are on
  // average (close to the truth without any alignment), and the aligned errors are as small.
  const RingOptions ring;
  const colmap::Reconstruction gt = SharedRingWithNoisyPoints(4);
  colmap::Reconstruction initial = gt;
  PerturbPoses(3.0, 0.1 * testing::MedianBaseline(gt), 5, &initial);
  PerturbPoints(0.02, 6, &initial);
  const AdjustmentPriors priors = PriorsOf(initial, synth::SceneScale(initial));
  auto raw_rotation_error = [&](const colmap::Reconstruction& rec) {
    double mean = 0;
    for (const auto& [id, image] : rec.images) {
      mean += image.cam_from_world.rotation.angularDistance(gt.images.at(id).cam_from_world.rotation) *
              180 / M_PI / rec.images.size();
    }
    return mean;
  };
  colmap::Reconstruction with = initial, without = initial;
  const BundleAdjustmentSummary summary = BundleAdjust(BundleAdjustmentOptions(), &with, {}, &priors);
  BundleAdjust(BundleAdjustmentOptions(), &without);
  ASSERT_TRUE(summary.usable);
  EXPECT_TRUE(summary.gauge.empty());  // nothing held
  EXPECT_LT(ComparePoses(with, gt).max_rotation_deg, 0.1);
  EXPECT_LT(ComparePoses(with, gt).max_position, 0.01 * synth::SceneScale(gt));
  EXPECT_LT(raw_rotation_error(with), 1.5);
  EXPECT_GT(raw_rotation_error(without), 2.5);
  EXPECT_NEAR(with.cameras.at(1).params[0], ring.focal, 0.005 * ring.focal);
}

TEST(BundleAdjust, APriorHoldsAPoseTheObservationsLeaveFree) {
  // Image 2 keeps 3 observations: its pose is not determined by them (6 unknowns, 6 equations
  // with noise). The prior keeps it within the prior's sigma; the others are unaffected.
  const RingOptions ring;
  const colmap::Reconstruction gt = SharedRingWithNoisyPoints(7);
  colmap::Reconstruction rec = gt;
  PerturbPoses(2.0, 0.05 * testing::MedianBaseline(gt), 8, &rec);
  int kept = 0;
  std::vector<colmap::point3D_t> drop;
  for (auto& [pid, point] : rec.points3D) {
    for (const colmap::TrackElement& el : point.track) {
      if (el.image_id == 2 && ++kept > 3) drop.push_back(pid);
    }
  }
  for (colmap::point3D_t pid : drop) {
    auto& track = rec.points3D.at(pid).track;
    for (const auto& el : track) {
      if (el.image_id == 2) rec.images.at(2).points2D.at(el.point2D_idx).point3D_id = colmap::kInvalidPoint3DId;
    }
    track.erase(std::remove_if(track.begin(), track.end(),
                               [](const colmap::TrackElement& el) { return el.image_id == 2; }),
                track.end());
  }
  const colmap::Rigid3d initial = rec.images.at(2).cam_from_world;
  const AdjustmentPriors priors = PriorsOf(rec, synth::SceneScale(rec));
  BundleAdjustmentOptions options;
  options.refine_focal_length = false;
  BundleAdjust(options, &rec, {}, &priors);
  const double moved = rec.images.at(2).cam_from_world.rotation.angularDistance(initial.rotation) * 180 / M_PI;
  EXPECT_LT(moved, 3 * priors.rotation_sigma_deg);
  colmap::Reconstruction others = rec, gt_others = gt;
  others.images.erase(2);
  EXPECT_LT(ComparePoses(others, gt).max_rotation_deg, 0.1);
}

TEST(BundleAdjust, TheFocalPriorIsSoftWhereTheGeometryDeterminesTheFocal) {
  // Started 5% high (a sigma of the prior), the shared focal comes back to the truth: the prior
  // only decides where the observations do not.
  const RingOptions ring;
  const colmap::Reconstruction gt = SharedRingWithNoisyPoints(9);
  colmap::Reconstruction rec = gt;
  rec.cameras.at(1).params[0] *= 1.05;
  rec.cameras.at(1).params[1] *= 1.05;
  PerturbPoses(2.0, 0.05 * testing::MedianBaseline(gt), 10, &rec);
  const AdjustmentPriors priors = PriorsOf(rec, synth::SceneScale(rec));
  BundleAdjust(BundleAdjustmentOptions(), &rec, {}, &priors);
  EXPECT_NEAR(rec.cameras.at(1).params[0], ring.focal, 0.005 * ring.focal);
}

TEST(BundleAdjust, CountsResidualsAndEffectiveParametersWithTheGaugeFixed) {
  RingOptions ring;
  ring.num_images = 6;
  ring.shared_camera = true;
  colmap::Reconstruction rec = MakeRing(ring);
  testing::AddProjectedPoints(50, 1.0, 0.0, 7, &rec);
  const int num_points = static_cast<int>(rec.points3D.size());
  const int num_observations = static_cast<int>(rec.NumObservations());
  BundleAdjustmentOptions options;
  options.refine_focal_length = true;  // PINHOLE: fx and fy
  const BundleAdjustmentSummary summary = BundleAdjust(options, &rec);
  EXPECT_EQ(summary.num_residuals, 2 * num_observations);
  // Points 3 each; poses 6 each except the fixed anchor (0) and the scale image (3 + 2);
  // one shared camera with 2 focal parameters.
  EXPECT_EQ(summary.num_effective_parameters, 3 * num_points + 6 * (6 - 2) + 5 + 2);
  ASSERT_EQ(summary.gauge.size(), 1u);
  EXPECT_NE(summary.gauge[0].first, summary.gauge[0].second);
  EXPECT_NE(summary.gauge[0].second, 0u);
}

TEST(BundleAdjust, ConstantPosesDoNotMoveAndCountTowardsTheGauge) {
  RingOptions ring;
  ring.num_images = 6;
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(120, 1.0, 0.0, 8, &gt);
  colmap::Reconstruction rec = gt;
  PerturbPoses(1.0, 0.05, 9, &rec);
  // Two images held at their true poses fix the gauge, scale included.
  for (colmap::image_t id : {1u, 4u})
    rec.images.at(id).cam_from_world = gt.images.at(id).cam_from_world;
  BundleAdjustmentOptions options;
  options.refine_focal_length = false;
  const BundleAdjustmentSummary summary = BundleAdjust(options, &rec, {1, 4});
  ASSERT_TRUE(summary.usable);
  for (colmap::image_t id : {1u, 4u}) {
    EXPECT_EQ(rec.images.at(id).cam_from_world.translation,
              gt.images.at(id).cam_from_world.translation);
    EXPECT_EQ(rec.images.at(id).cam_from_world.rotation.coeffs(),
              gt.images.at(id).cam_from_world.rotation.coeffs());
  }
  // With the true gauge, the other images come back in the true frame without any alignment.
  for (const auto& [id, image] : rec.images) {
    EXPECT_LT(
        (CameraCenter(image.cam_from_world) - CameraCenter(gt.images.at(id).cam_from_world)).norm(),
        1e-6)
        << "image " << id;
  }
  EXPECT_EQ(summary.num_effective_parameters, 3 * static_cast<int>(rec.points3D.size()) + 6 * 4);
}

TEST(BundleAdjust, OutlierRoundsRemoveGrossOutliersAndKeepTracksConsistent) {
  RingOptions ring;
  colmap::Reconstruction gt = MakeRing(ring);
  testing::AddProjectedPoints(300, 1.0, 0.3, 10, &gt);
  colmap::Reconstruction rec = gt;
  // Corrupt 5% of the observations by 30-80 px.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  int corrupted = 0;
  for (auto& [id, image] : rec.images) {
    for (colmap::Point2D& p : image.points2D) {
      if (u(rng) < 0.05) {
        const double angle = 2 * M_PI * u(rng), length = 30 + 50 * u(rng);
        p.xy += length * Eigen::Vector2d(std::cos(angle), std::sin(angle));
        ++corrupted;
      }
    }
  }
  ASSERT_GT(corrupted, 50);
  PerturbPoses(2.0, 0.05, 12, &rec);
  const BundleAdjustmentSummary summary = BundleAdjust(BundleAdjustmentOptions(), &rec);
  ASSERT_TRUE(summary.usable);
  ASSERT_GE(summary.rounds.size(), 2u);
  int removed = 0;
  for (const auto& r : summary.rounds) removed += r.num_observations_removed;
  EXPECT_GE(removed, corrupted * 9 / 10);
  EXPECT_LT(summary.final_rms_px, 0.6);
  EXPECT_LT(ComparePoses(rec, gt).max_rotation_deg, 0.1);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
}

TEST(BundleAdjust, RecoversASharedFocalLengthAndRadialDistortion) {
  RingOptions ring;
  ring.shared_camera = true;
  ring.model = colmap::CameraModelId::kSimpleRadial;
  colmap::Reconstruction gt = MakeRing(ring);
  gt.cameras.at(1).params[3] = -0.08;  // barrel distortion
  testing::AddProjectedPoints(500, 1.0, 0.0, 13, &gt);
  colmap::Reconstruction rec = gt;
  rec.cameras.at(1).params[0] *= 1.05;
  rec.cameras.at(1).params[3] = 0;
  PerturbPoses(1.0, 0.05, 14, &rec);
  BundleAdjustmentOptions options;
  options.refine_radial_distortion = true;
  const BundleAdjustmentSummary summary = BundleAdjust(options, &rec);
  ASSERT_TRUE(summary.usable);
  EXPECT_LT(summary.final_rms_px, 1e-4);
  EXPECT_NEAR(rec.cameras.at(1).params[0], ring.focal, 1e-3 * ring.focal);
  EXPECT_NEAR(rec.cameras.at(1).params[3], -0.08, 1e-4);
  // The principal point was not refined.
  EXPECT_EQ(rec.cameras.at(1).params[1], ring.width / 2.0);
}

TEST(BundleAdjust, DegenerateInputsAreReportedNotThrown) {
  RingOptions ring;
  ring.num_images = 4;
  // No points at all.
  colmap::Reconstruction empty = MakeRing(ring);
  BundleAdjustmentSummary summary = BundleAdjust(BundleAdjustmentOptions(), &empty);
  EXPECT_FALSE(summary.usable);
  EXPECT_EQ(summary.num_observations, 0);
  // One image with single-observation points (what a feed-forward model may hold).
  colmap::Reconstruction single = MakeRing(ring);
  testing::AddProjectedPoints(50, 1.0, 0.0, 15, &single);
  colmap::Reconstruction one;
  one.cameras = single.cameras;
  one.images[1] = single.images.at(1);
  for (colmap::Point2D& p : one.images[1].points2D) p.point3D_id = colmap::kInvalidPoint3DId;
  summary = BundleAdjust(BundleAdjustmentOptions(), &one);
  EXPECT_FALSE(summary.usable);
  // All cameras at one point: every ray angle is zero, the points are removed, nothing breaks.
  colmap::Reconstruction same = MakeRing(ring);
  for (auto& [id, image] : same.images) {
    image.cam_from_world.translation =
        -(image.cam_from_world.rotation * Eigen::Vector3d(0, 0, 1.5));
  }
  testing::AddProjectedPoints(80, 1.0, 0.3, 16, &same);
  summary = BundleAdjust(BundleAdjustmentOptions(), &same);
  EXPECT_EQ(summary.num_points, 0);
  EXPECT_TRUE(colmap::ValidateReconstruction(same).empty());
}

TEST(BundleAdjust, RejectsInvalidOptionsAndUnsupportedCameras) {
  colmap::Reconstruction rec = MakeRing(RingOptions());
  testing::AddProjectedPoints(50, 1.0, 0.0, 17, &rec);
  BundleAdjustmentOptions bad;
  bad.num_rounds = 0;
  EXPECT_THROW(BundleAdjust(bad, &rec), gth::Error);
  rec.cameras.at(1).model_id = colmap::CameraModelId::kFOV;
  rec.cameras.at(1).params.push_back(0.1);
  try {
    BundleAdjust(BundleAdjustmentOptions(), &rec);
    FAIL() << "expected gth::Error";
  } catch (const gth::Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera 1: model FOV"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gth::refine
