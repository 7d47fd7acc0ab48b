// Two-view verification, tracks and triangulation against known geometry.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "colmap_plugin/reconstruction.h"
#include "core/check.h"
#include "refine/camera_models.h"
#include "refine/tracks.h"
#include "refine/triangulation.h"
#include "refine/types.h"
#include "refine/verification.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace gth::refine {
namespace {

// Two cameras 1 m apart looking at points ~4 m away over a 75-degree field of view; x1/x2
// normalised coordinates.
struct TwoView {
  Eigen::Matrix3d rotation;     // cam2_from_cam1
  Eigen::Vector3d translation;  // cam2_from_cam1, unit
  std::vector<Eigen::Vector2d> x1, x2;
};

TwoView MakeTwoView(int n, double noise, double outlier_fraction, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, noise);
  TwoView tv;
  tv.rotation =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.1, 1, 0.2).normalized()).toRotationMatrix();
  tv.translation = Eigen::Vector3d(-1, 0.1, 0.2).normalized();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x = gth::testing::Draw3([&] { return 3 * u(rng); }, [&] { return 2.2 * u(rng); }, [&] { return 4 + 1.5 * u(rng); });
    const Eigen::Vector3d y = tv.rotation * x + tv.translation;
    Eigen::Vector2d a = x.hnormalized(), b = y.hnormalized();
    if (u(rng) * 0.5 + 0.5 < outlier_fraction) b = gth::testing::Draw2([&] { return 0.7 * u(rng); }, [&] { return 0.5 * u(rng); });
    tv.x1.push_back(a + gth::testing::Draw2([&] { return g(rng); }, [&] { return g(rng); }));
    tv.x2.push_back(b + gth::testing::Draw2([&] { return g(rng); }, [&] { return g(rng); }));
  }
  return tv;
}

double RotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

TEST(Verification, EssentialFromPoseSatisfiesTheEpipolarConstraint) {
  const TwoView tv = MakeTwoView(50, 0, 0, 1);
  const Eigen::Matrix3d e = EssentialFromPose(tv.rotation, tv.translation);
  for (size_t i = 0; i < tv.x1.size(); ++i) {
    EXPECT_NEAR(tv.x2[i].homogeneous().dot(e * tv.x1[i].homogeneous()), 0, 1e-12);
    EXPECT_LT(SampsonDistance(e, tv.x1[i], tv.x2[i]), 1e-12);
  }
  // Moving a point by d perpendicular to its epipolar line gives a Sampson distance of about d/2
  // split over both images; here we only check it grows linearly and is positive.
  const Eigen::Vector2d shifted = tv.x2[0] + Eigen::Vector2d(0, 1e-3);
  const double d1 = SampsonDistance(e, tv.x1[0], shifted);
  const double d2 = SampsonDistance(e, tv.x1[0], tv.x2[0] + Eigen::Vector2d(0, 2e-3));
  EXPECT_GT(d1, 1e-5);
  EXPECT_NEAR(d2 / d1, 2.0, 1e-3);
}

TEST(Verification, CheiralitySeparatesThePoseFromItsMirroredTranslation) {
  const TwoView tv = MakeTwoView(60, 0, 0, 3);
  int counted = -1;
  EXPECT_DOUBLE_EQ(FractionInFront(tv.x1, tv.x2, tv.rotation, tv.translation, 1.0, &counted), 1.0);
  EXPECT_GT(counted, 50);  // points 4 m away, 1 m baseline: nearly all rays meet at >= 1 degree
  // -t satisfies the same epipolar constraint but puts every point behind the cameras.
  EXPECT_DOUBLE_EQ(FractionInFront(tv.x1, tv.x2, tv.rotation, -tv.translation, 1.0), 0.0);
  // Without a baseline no ray pair meets at 1 degree: nothing is counted, the answer is 1.
  std::vector<Eigen::Vector2d> rotated;
  for (const Eigen::Vector2d& x : tv.x1) rotated.push_back((tv.rotation * x.homogeneous()).hnormalized());
  EXPECT_DOUBLE_EQ(FractionInFront(tv.x1, rotated, tv.rotation, Eigen::Vector3d::Zero(), 1.0, &counted), 1.0);
  EXPECT_EQ(counted, 0);
}

TEST(Verification, EightPointRecoversTheEssentialMatrixFromExactPoints) {
  const TwoView tv = MakeTwoView(20, 0, 0, 2);
  Eigen::Matrix3d e;
  ASSERT_TRUE(EssentialEightPoint(tv.x1, tv.x2, &e));
  Eigen::Matrix3d truth = EssentialFromPose(tv.rotation, tv.translation);
  truth /= truth.norm();
  e /= e.norm();
  // Same up to sign.
  EXPECT_LT(std::min((e - truth).norm(), (e + truth).norm()), 1e-9);
  EXPECT_FALSE(EssentialEightPoint({tv.x1.begin(), tv.x1.begin() + 7},
                                   {tv.x2.begin(), tv.x2.begin() + 7}, &e));
}

TEST(Verification, RansacSeparatesInliersFromOutliers) {
  const TwoView tv = MakeTwoView(300, 0.3 / 500, 0.4, 3);
  const Eigen::Matrix3d truth = EssentialFromPose(tv.rotation, tv.translation);
  const std::vector<char> mask = RansacEssential(tv.x1, tv.x2, 2.0 / 500, 0.9999, 50, 5000, 4);
  int agree = 0, inliers = 0;
  for (size_t i = 0; i < mask.size(); ++i) {
    const bool is_inlier = SampsonDistance(truth, tv.x1[i], tv.x2[i]) < 2.0 / 500;
    agree += mask[i] == is_inlier;
    inliers += mask[i];
  }
  EXPECT_GT(inliers, 150);
  EXPECT_GE(agree, static_cast<int>(mask.size()) - 6);
}

TEST(Verification, EssentialDecompositionRecoversThePose) {
  const TwoView tv = MakeTwoView(40, 0, 0, 6);
  for (const double sign : {1.0, -1.0}) {  // E is defined up to sign (and scale)
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
    ASSERT_TRUE(RelativePoseFromEssential(sign * 3 * EssentialFromPose(tv.rotation, tv.translation),
                                          tv.x1, tv.x2, &rotation, &translation));
    EXPECT_LT(RotationErrorDeg(rotation, tv.rotation), 1e-6);
    EXPECT_LT((translation - tv.translation).norm(), 1e-9);
  }
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  EXPECT_FALSE(RelativePoseFromEssential(EssentialFromPose(tv.rotation, tv.translation), {}, {},
                                         &rotation, &translation));
}

// Two images of the TwoView scene whose initial poses turn the pair by `start_error_deg`, step 2
// of the verification off so that step 3 (RANSAC, unless `ransac` is false) decides.
VerifiedPair VerifyFromTurnedStart(double start_error_deg,
                                   double max_change_deg,
                                   bool* has_pose,
                                   bool ransac = true) {
  const TwoView tv = MakeTwoView(120, 0.2 / 500, 0.2, 7);
  colmap::Reconstruction rec;
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model_id = colmap::CameraModelId::kSimplePinhole;
  camera.width = 1000;
  camera.height = 800;
  camera.params = {500, 500, 400};
  rec.cameras[1] = camera;
  const Eigen::Matrix3d start =
      Eigen::AngleAxisd(start_error_deg * M_PI / 180, Eigen::Vector3d(0.2, 1, -0.3).normalized()) *
      tv.rotation;
  for (image_t id : {1, 2}) {
    colmap::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = std::to_string(id) + ".png";
    if (id == 2) {
      image.cam_from_world.rotation = Eigen::Quaterniond(start);
      image.cam_from_world.translation = tv.translation;
    }
    rec.images[id] = image;
  }
  FeatureMap features;
  PairMatches matches;
  matches.pair.image_id1 = 1;
  matches.pair.image_id2 = 2;
  for (size_t i = 0; i < tv.x1.size(); ++i) {
    features[1].keypoints.push_back(
        Eigen::Vector2d(500 + 500 * tv.x1[i].x(), 400 + 500 * tv.x1[i].y()));
    features[2].keypoints.push_back(
        Eigen::Vector2d(500 + 500 * tv.x2[i].x(), 400 + 500 * tv.x2[i].y()));
    matches.matches.push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(i)});
  }
  VerificationOptions options;
  options.refine_initial_pose = false;
  options.ransac_max_rotation_change_deg = max_change_deg;
  options.ransac = ransac;
  const std::vector<VerifiedPair> verified = VerifyMatches(options, rec, features, {matches});
  GTH_CHECK(verified.size() == 1);
  *has_pose = verified[0].has_relative_pose &&
              RotationErrorDeg(verified[0].relative_rotation, tv.rotation) < 0.5 &&
              (verified[0].relative_translation - tv.translation).norm() < 0.02;
  return verified[0];
}

TEST(Verification, RansacPosesFarFromTheInitialOneAreRejected) {
  // 10 degrees off: RANSAC's pose (the true one) is within 20 degrees of the start and kept.
  bool has_pose = false;
  VerifiedPair v = VerifyFromTurnedStart(10, 20, &has_pose);
  EXPECT_EQ(v.method, VerificationMethod::kRansac);
  EXPECT_TRUE(has_pose);
  EXPECT_GT(v.inliers.size(), 80u);
  // 40 degrees off: the same fit would turn the pair by 40 degrees; a feed-forward model is not
  // that far off, so the fit is taken for a wrong geometry and the pair rejected.
  v = VerifyFromTurnedStart(40, 20, &has_pose);
  EXPECT_EQ(v.method, VerificationMethod::kRejected);
  EXPECT_TRUE(v.inliers.empty());
  // Unless the bound allows it.
  v = VerifyFromTurnedStart(40, 60, &has_pose);
  EXPECT_EQ(v.method, VerificationMethod::kRansac);
  EXPECT_TRUE(has_pose);
  // Without step 3 (the verifications in the adjusted geometry) the pair that only RANSAC
  // verified is rejected.
  v = VerifyFromTurnedStart(10, 20, &has_pose, false);
  EXPECT_EQ(v.method, VerificationMethod::kRejected);
  EXPECT_TRUE(v.inliers.empty());
}

TEST(Verification, RefineRelativePoseRecoversFromADegreesOffStart) {
  const TwoView tv = MakeTwoView(200, 0.3 / 500, 0.3, 5);
  const Eigen::Matrix3d start_rotation =
      Eigen::AngleAxisd(4 * M_PI / 180, Eigen::Vector3d(0.3, 0.2, 1).normalized()) * tv.rotation;
  const Eigen::Vector3d start_translation =
      (tv.translation + Eigen::Vector3d(0.1, -0.1, 0.05)).normalized();
  ASSERT_GT(RotationErrorDeg(start_rotation, tv.rotation), 3.9);
  // Without a prior: the data alone, 30% outliers, 0.3 px noise.
  Eigen::Matrix3d rotation = start_rotation;
  Eigen::Vector3d translation = start_translation;
  ASSERT_TRUE(RefineRelativePose(tv.x1, tv.x2, 500, 64, 2, 0, &rotation, &translation));
  EXPECT_LT(RotationErrorDeg(rotation, tv.rotation), 0.1);
  EXPECT_LT((translation - tv.translation).norm(), 0.01);
  // With the (default 5-degree) prior on the start: most of the way, a bias towards the start.
  rotation = start_rotation;
  translation = start_translation;
  ASSERT_TRUE(RefineRelativePose(tv.x1, tv.x2, 500, 64, 2, 5, &rotation, &translation));
  EXPECT_LT(RotationErrorDeg(rotation, tv.rotation), 1.0);
  EXPECT_LT((translation - tv.translation).norm(), 0.1);
  // Degenerate: no translation to start from.
  Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  EXPECT_FALSE(RefineRelativePose(tv.x1, tv.x2, 500, 64, 2, 5, &rotation, &zero));
}

VerifiedPair Pair(image_t a, image_t b, std::vector<std::pair<uint32_t, uint32_t>> m) {
  VerifiedPair p;
  p.pair.image_id1 = a;
  p.pair.image_id2 = b;
  p.method = VerificationMethod::kInitialPose;
  for (auto [i, j] : m) p.inliers.push_back({i, j});
  return p;
}

TEST(Tracks, UnionFindJoinsMatchesAcrossPairs) {
  // (1,0)-(2,5)-(3,7) is one track; (1,1)-(2,6) another; (2,9)-(3,9) a third.
  const std::vector<Track> tracks = BuildTracks(
      {Pair(1, 2, {{0, 5}, {1, 6}}), Pair(2, 3, {{5, 7}, {9, 9}}), Pair(1, 3, {{0, 7}})}, 2);
  ASSERT_EQ(tracks.size(), 3u);
  ASSERT_EQ(tracks[0].elements.size(), 3u);
  EXPECT_EQ(tracks[0].elements[0].image_id, 1u);
  EXPECT_EQ(tracks[0].elements[0].point2D_idx, 0u);
  EXPECT_EQ(tracks[0].elements[1].point2D_idx, 5u);
  EXPECT_EQ(tracks[0].elements[2].point2D_idx, 7u);
  EXPECT_EQ(tracks[1].elements.size(), 2u);
  EXPECT_EQ(tracks[2].elements[0].image_id, 2u);
  EXPECT_EQ(tracks[2].elements[0].point2D_idx, 9u);
  EXPECT_TRUE(BuildTracks({Pair(1, 2, {{0, 5}})}, 3).empty());
}

TEST(Tracks, ConflictsKeepOneKeypointPerImage) {
  // Keypoints 0 and 4 of image 1 both join the component through images 2 and 3; keypoint 0
  // has more edges inside it and is kept.
  TrackStats stats;
  const std::vector<Track> tracks = BuildTracks(
      {Pair(1, 2, {{0, 5}}), Pair(1, 3, {{0, 7}}), Pair(2, 3, {{5, 7}}), Pair(1, 2, {{4, 5}})}, 2,
      &stats);
  ASSERT_EQ(tracks.size(), 1u);
  EXPECT_EQ(stats.num_conflicting, 1);
  EXPECT_EQ(stats.num_dropped_elements, 1);
  ASSERT_EQ(tracks[0].elements.size(), 3u);
  EXPECT_EQ(tracks[0].elements[0].point2D_idx, 0u);
}

TEST(Triangulation, DltIsExactForExactObservations) {
  const Eigen::Vector3d x(0.3, -0.2, 4.1);
  std::vector<Eigen::Matrix<double, 3, 4>> poses;
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix<double, 3, 4> p;
    p.leftCols<3>() = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
    p.col(3) = Eigen::Vector3d(-0.5 * i, 0.1 * i, 0);
    poses.push_back(p);
    points.push_back((p.leftCols<3>() * x + p.col(3)).hnormalized());
  }
  Eigen::Vector3d y;
  ASSERT_TRUE(TriangulateDlt(poses, points, &y));
  EXPECT_LT((y - x).norm(), 1e-10);
  EXPECT_FALSE(TriangulateDlt({poses[0]}, {points[0]}, &y));
}

TEST(Triangulation, TracksFromExactPosesReproduceThePointsAndRejectBadObservations) {
  synth::RingOptions ring;
  ring.num_images = 8;
  colmap::Reconstruction gt = synth::MakeRing(ring);
  testing::AddProjectedPoints(200, 1.0, 0.0, 7, &gt);
  // Tracks from the model's own tracks; corrupt one observation of the first 20 points by 50 px.
  std::vector<Track> tracks;
  colmap::Reconstruction rec = gt;
  int corrupted = 0;
  for (const auto& [id, point] : gt.points3D) {
    Track t;
    t.elements = point.track;
    std::sort(t.elements.begin(), t.elements.end(),
              [](auto& a, auto& b) { return a.image_id < b.image_id; });
    if (corrupted < 20 && t.elements.size() >= 3) {
      rec.images.at(t.elements[0].image_id).points2D[t.elements[0].point2D_idx].xy +=
          Eigen::Vector2d(50, 0);
      ++corrupted;
    }
    tracks.push_back(t);
  }
  TriangulationOptions options;
  options.adaptive_factor = 0;
  const TriangulationStats stats = Triangulate(options, tracks, &rec);
  EXPECT_EQ(stats.num_points, static_cast<int>(gt.points3D.size()));
  EXPECT_EQ(stats.num_observations, static_cast<int>(gt.NumObservations()) - corrupted);
  EXPECT_LT(stats.median_error_px, 1e-6);
  // Every point is where it was (ids follow the track order, and every track made a point).
  auto it = gt.points3D.begin();
  for (const auto& [id, point] : rec.points3D) {
    EXPECT_LT((point.xyz - it->second.xyz).norm(), 1e-8) << "point " << id;
    ++it;
  }
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
}

TEST(Triangulation, CoLocatedCamerasGiveNoPoints) {
  synth::RingOptions ring;
  ring.num_images = 5;
  colmap::Reconstruction rec = synth::MakeRing(ring);
  for (auto& [id, image] : rec.images) {
    image.cam_from_world.translation = -(image.cam_from_world.rotation * Eigen::Vector3d(0, 0, 2));
  }
  testing::AddProjectedPoints(100, 1.0, 0.0, 8, &rec);
  std::vector<Track> tracks;
  for (const auto& [id, point] : rec.points3D) {
    Track t;
    t.elements = point.track;
    tracks.push_back(t);
  }
  ASSERT_FALSE(tracks.empty());
  const TriangulationStats stats = Triangulate(TriangulationOptions(), tracks, &rec);
  EXPECT_EQ(stats.num_points, 0);
  EXPECT_TRUE(rec.points3D.empty());
}

}  // namespace
}  // namespace gth::refine
