// End to end on rendered scenes with known geometry: from poses perturbed by 3 degrees and 10%
// of the baseline, RefineReconstruction must recover every rotation to < 0.1 degree and every
// centre to < 1% of the scene scale (after a similarity alignment). Plus the per-frame handling
// of degenerate input.
#include "refine/refine.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/timer.h"
#include "refine/camera_models.h"
#include "refine/features.h"
#include "refine/matching.h"
#include "refine/pairs.h"
#include "refine/verification.h"
#include "synthetic_scene.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

// The 16-camera ring (640x480, f = 420, shared PINHOLE camera) around textured boxes, rendered
// once for the suite.
class RingScene : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDirectory("refine_ring");
    testing::RingOptions ring;
    ring.shared_camera = true;
    gt_ = new colmap::Reconstruction(testing::MakeRing(ring));
    scene_ = new testing::TexturedScene(testing::MakeTexturedScene(3));
    testing::RenderTexturedScene(*scene_, *gt_, dir_->path().string());
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete gt_;
    delete dir_;
  }
  static TempDirectory* dir_;
  static colmap::Reconstruction* gt_;
  static testing::TexturedScene* scene_;
};
TempDirectory* RingScene::dir_ = nullptr;
colmap::Reconstruction* RingScene::gt_ = nullptr;
testing::TexturedScene* RingScene::scene_ = nullptr;

TEST_F(RingScene, RecoversPosesFromThreeDegreesAndTenPercentOfTheBaseline) {
  colmap::Reconstruction rec = *gt_;
  const double baseline = testing::MedianBaseline(*gt_);
  const double scale = testing::SceneScale(*gt_);
  testing::PerturbPoses(3.0, 0.1 * baseline, 5, &rec);
  const testing::PoseErrors before = testing::ComparePoses(rec, *gt_);
  ASSERT_GT(before.mean_rotation_deg, 2.0);

  Timer timer;
  const RefineReport report = RefineReconstruction(RefineOptions(), dir_->path().string(), &rec);
  const double seconds = timer.Seconds();
  const testing::PoseErrors after = testing::ComparePoses(rec, *gt_);
  std::printf(
      "ring of %d: perturbed rotation mean %.3f max %.3f deg, position max %.2f%% of scale; "
      "refined rotation mean %.4f max %.4f deg, position mean %.3f%% max %.3f%% of scale; "
      "RMS %.2f -> %.3f px, %d iterations, %.1f s\n",
      static_cast<int>(gt_->images.size()), before.mean_rotation_deg, before.max_rotation_deg,
      100 * before.max_position / scale, after.mean_rotation_deg, after.max_rotation_deg,
      100 * after.mean_position / scale, 100 * after.max_position / scale, report.initial_rms_px,
      report.final_rms_px, report.num_iterations, seconds);
  std::printf("%s", report.Summary().c_str());

  EXPECT_EQ(after.num_images, 16);
  EXPECT_LT(after.max_rotation_deg, 0.1);
  EXPECT_LT(after.max_position, 0.01 * scale);
  // The report: every frame refined, sensible counts, RMS down to sub-pixel.
  EXPECT_EQ(report.num_frames_ok, 16);
  int moved = 0;
  for (const FrameReport& f : report.frames) {
    EXPECT_EQ(f.status, FrameStatus::kOk) << f.name;
    EXPECT_FALSE(f.kept_initial_pose);
    EXPECT_GT(f.num_observations, 100) << f.name;
    moved += f.rotation_change_deg > 1.0;
  }
  EXPECT_EQ(moved, 15);  // all but the gauge's held pose
  EXPECT_GT(report.initial_rms_px, 3.0);
  EXPECT_LT(report.final_rms_px, 0.7);
  EXPECT_GT(report.num_iterations, 0);
  EXPECT_GT(report.num_points, 2000);
  // The shared focal length stays within 0.5%.
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_NEAR(rec.cameras.begin()->second.params[0], 420, 2.1);
  // The model is consistent (tracks <-> points2D) and survives a write/read round trip.
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  TempDirectory out("refine_out");
  colmap::WriteReconstruction(out.path().string(), rec, colmap::Format::kBinary);
  const colmap::Reconstruction back = colmap::ReadReconstruction(out.path().string());
  EXPECT_EQ(back.points3D.size(), rec.points3D.size());
  EXPECT_EQ(back.NumObservations(), rec.NumObservations());
  // The JSON report parses and carries the per-frame status.
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  EXPECT_EQ(j["frames"].size(), 16u);
  EXPECT_EQ(j["frames"][0]["status"], "ok");
  EXPECT_EQ(j["num_frames_ok"], 16);
}

TEST_F(RingScene, VerifiedMatchesAgreeWithTheTrueGeometry) {
  // Stages one by one from the true poses, on 6 neighbouring images of the ring: nearly every
  // verified match must be a true correspondence (its keypoint, cast onto the scene in one
  // image, projects onto the other).
  colmap::Reconstruction part = *gt_;
  while (part.images.size() > 6) part.images.erase(std::prev(part.images.end()));
  const FeatureMap features = ExtractFeatures(SiftOptions(), dir_->path().string(), part);
  const std::vector<ImagePair> pairs = SelectPairs(PairSelectionOptions(), part, features);
  const std::vector<PairMatches> matches = MatchPairs(MatchingOptions(), pairs, features);
  const std::vector<VerifiedPair> verified =
      VerifyMatches(VerificationOptions(), part, features, matches);
  int good = 0, total = 0, by_initial = 0;
  for (const VerifiedPair& v : verified) {
    if (v.method == VerificationMethod::kRejected) continue;
    by_initial += v.method == VerificationMethod::kInitialPose;
    const colmap::Image& im1 = gt_->images.at(v.pair.image_id1);
    const colmap::Image& im2 = gt_->images.at(v.pair.image_id2);
    const colmap::Camera& camera = gt_->cameras.at(1);
    for (const FeatureMatch& m : v.inliers) {
      Eigen::Vector3d x;
      if (!testing::RayCast(*scene_, camera, im1.cam_from_world,
                            features.at(v.pair.image_id1).keypoints[m.idx1], &x)) {
        continue;
      }
      Eigen::Vector2d projected;
      if (!ProjectPoint(camera, im2.cam_from_world, x, &projected)) continue;
      ++total;
      good += (projected - features.at(v.pair.image_id2).keypoints[m.idx2]).norm() < 3.0;
    }
  }
  EXPECT_GT(total, 2000);
  EXPECT_GT(good, 0.95 * total) << good << " of " << total;
  // With exact poses the initial-pose check verifies most pairs itself.
  EXPECT_GT(by_initial, 0);
}

// A small scene (6 cameras on a 50-degree arc, 480x360) for the degenerate cases.
struct SmallScene {
  TempDirectory dir{"refine_small"};
  colmap::Reconstruction gt;
  SmallScene() {
    testing::RingOptions ring;
    ring.num_images = 6;
    ring.arc_deg = 50;
    ring.width = 480;
    ring.height_px = 360;
    ring.focal = 320;
    gt = testing::MakeRing(ring);
    testing::RenderTexturedScene(testing::MakeTexturedScene(4), gt, dir.path().string());
  }
};

TEST(RefineDegenerate, AFrameThatMatchesNothingKeepsItsInitialPose) {
  SmallScene s;
  // Image 4 becomes a flat grey picture: no features, no matches.
  cv::imwrite((s.dir.path() / s.gt.images.at(4).name).string(),
              cv::Mat(360, 480, CV_8UC3, cv::Scalar(128, 128, 128)));
  colmap::Reconstruction rec = s.gt;
  testing::PerturbPoses(3.0, 0.1 * testing::MedianBaseline(s.gt), 6, &rec);
  const colmap::Rigid3d initial = rec.images.at(4).cam_from_world;
  const RefineReport report = RefineReconstruction(RefineOptions(), s.dir.path().string(), &rec);
  const FrameReport& bad = report.frames.at(3);
  ASSERT_EQ(bad.image_id, 4u);
  EXPECT_EQ(bad.status, FrameStatus::kUnmatched);
  EXPECT_TRUE(bad.kept_initial_pose);
  EXPECT_EQ(bad.num_features, 0);
  EXPECT_EQ(bad.num_observations, 0);
  EXPECT_EQ(rec.images.at(4).cam_from_world.rotation.coeffs(), initial.rotation.coeffs());
  EXPECT_EQ(rec.images.at(4).cam_from_world.translation, initial.translation);
  EXPECT_EQ(report.num_frames_ok, 5);
  // The others are refined (relative to each other: frame 4 stays out of the alignment). Five
  // small images on a 40-degree arc are a weak configuration; the bound only shows they moved
  // from the ~3 degrees of the perturbation to a fraction of a degree.
  colmap::Reconstruction others = rec;
  others.images.erase(4);
  const testing::PoseErrors errors = testing::ComparePoses(others, s.gt);
  EXPECT_LT(errors.max_rotation_deg, 1.0);
  EXPECT_LT(errors.mean_rotation_deg, 0.5);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  EXPECT_EQ(j["frames"][3]["status"], "unmatched");
  EXPECT_EQ(j["frames"][3]["kept_initial_pose"], true);
}

TEST(RefineDegenerate, TooFewMatchesAreReportedPerFrame) {
  SmallScene s;
  colmap::Reconstruction rec = s.gt;
  RefineOptions options;
  options.sift.max_num_features = 12;  // far too few to verify any pair
  const RefineReport report = RefineReconstruction(options, s.dir.path().string(), &rec);
  EXPECT_EQ(report.num_frames_ok, 0);
  for (const FrameReport& f : report.frames) {
    EXPECT_NE(f.status, FrameStatus::kOk) << f.name;
    EXPECT_TRUE(f.kept_initial_pose);
    EXPECT_EQ(rec.images.at(f.image_id).cam_from_world.translation,
              s.gt.images.at(f.image_id).cam_from_world.translation);
  }
  EXPECT_FALSE(report.warnings.empty());
  EXPECT_TRUE(rec.points3D.empty());
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
}

TEST(RefineDegenerate, AllCamerasAtOnePointTriangulateNothingAndKeepTheirPoses) {
  // A camera turning on the spot (a panorama): the images match, but no ray pair has an angle.
  TempDirectory dir("refine_spin");
  testing::RingOptions ring;
  ring.num_images = 5;
  ring.width = 480;
  ring.height_px = 360;
  ring.focal = 320;
  colmap::Reconstruction rec = testing::MakeRing(ring);
  const Eigen::Vector3d center(2.8, 0, 1.8);
  int k = 0;
  for (auto& [id, image] : rec.images) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(Eigen::AngleAxisd((k++ - 2) * 0.12, Eigen::Vector3d::UnitY())) *
        rec.images.at(1).cam_from_world.rotation;
    image.cam_from_world.rotation = q;
    image.cam_from_world.translation = -(q * center);
  }
  testing::RenderTexturedScene(testing::MakeTexturedScene(5), rec, dir.path().string());
  const colmap::Reconstruction initial = rec;
  const RefineReport report = RefineReconstruction(RefineOptions(), dir.path().string(), &rec);
  EXPECT_EQ(report.num_points, 0);
  EXPECT_EQ(report.num_frames_ok, 0);
  for (const FrameReport& f : report.frames) {
    EXPECT_TRUE(f.kept_initial_pose) << f.name;
    EXPECT_EQ(rec.images.at(f.image_id).cam_from_world.translation,
              initial.images.at(f.image_id).cam_from_world.translation);
  }
  EXPECT_GT(report.num_pairs_verified, 0);  // they did match
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
}

TEST(RefineDegenerate, BadInputIsAnErrorNamingTheProblem) {
  // Every failure here happens before any image is decoded, so placeholders will do.
  struct {
    TempDirectory dir{"refine_bad"};
    colmap::Reconstruction gt;
  } s;
  testing::RingOptions ring;
  ring.num_images = 3;
  s.gt = testing::MakeRing(ring);
  for (const auto& [id, image] : s.gt.images) {
    cv::imwrite((s.dir.path() / image.name).string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(0)));
  }
  // A missing image file: named, before any work.
  colmap::Reconstruction rec = s.gt;
  rec.images.at(2).name = "no_such_image.png";
  try {
    RefineReconstruction(RefineOptions(), s.dir.path().string(), &rec);
    FAIL() << "expected gth::Error";
  } catch (const gth::Error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_image.png: image file not found"),
              std::string::npos)
        << e.what();
  }
  // A camera model refinement does not handle.
  rec = s.gt;
  rec.cameras.at(1).model_id = colmap::CameraModelId::kOpenCVFisheye;
  rec.cameras.at(1).params.resize(8, 0.0);
  EXPECT_THROW(RefineReconstruction(RefineOptions(), s.dir.path().string(), &rec), gth::Error);
  // An invalid option names itself.
  RefineOptions bad;
  bad.matching.max_ratio = 1.5;
  rec = s.gt;
  try {
    RefineReconstruction(bad, s.dir.path().string(), &rec);
    FAIL() << "expected gth::Error";
  } catch (const gth::Error& e) {
    EXPECT_NE(std::string(e.what()).find("matching.max_ratio"), std::string::npos) << e.what();
  }
  // An empty model is not an error: nothing to do, said so.
  colmap::Reconstruction empty;
  const RefineReport report = RefineReconstruction(RefineOptions(), s.dir.path().string(), &empty);
  EXPECT_EQ(report.num_images, 0);
  EXPECT_FALSE(report.warnings.empty());
}

TEST(RefinePreparation, SharedIntrinsicsAndRadialUpgrade) {
  testing::RingOptions ring;
  ring.num_images = 4;
  colmap::Reconstruction rec = testing::MakeRing(ring);  // one PINHOLE camera per image
  rec.cameras.at(2).params[0] = 440;
  rec.cameras.at(2).params[1] = 440;
  EXPECT_EQ(ShareIntrinsics(&rec), 3);
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_DOUBLE_EQ(rec.cameras.at(1).params[0], (3 * 420 + 440) / 4.0);
  for (const auto& [id, image] : rec.images) EXPECT_EQ(image.camera_id, 1u);
  AddRadialDistortion(&rec);
  EXPECT_EQ(rec.cameras.at(1).model_id, colmap::CameraModelId::kOpenCV);
  EXPECT_EQ(rec.cameras.at(1).params.size(), 8u);
  EXPECT_EQ(rec.cameras.at(1).params[4], 0.0);
}

}  // namespace
}  // namespace gth::refine
