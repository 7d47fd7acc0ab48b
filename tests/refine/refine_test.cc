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
#include "core/geometry.h"
#include "core/timer.h"
#include "refine/camera_models.h"
#include "refine/features.h"
#include "refine/guided_matching.h"
#include "refine/matching.h"
#include "refine/pairs.h"
#include "refine/resection.h"
#include "refine/tracks.h"
#include "refine/triangulation.h"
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
    synth::RingOptions ring;
    ring.shared_camera = true;
    gt_ = new colmap::Reconstruction(synth::MakeRing(ring));
    scene_ = new synth::TexturedScene(synth::MakeTexturedScene(3));
    synth::RenderTexturedScene(*scene_, *gt_, dir_->path().string());
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete gt_;
    delete dir_;
  }
  static std::pair<int, int> TrueMatches(const std::vector<VerifiedPair>& verified,
                                         const FeatureMap& features);
  // Six neighbouring views at their true poses, with their features, selected pairs, verified
  // matches, and the points triangulated from the verified tracks.
  struct SixViews {
    colmap::Reconstruction rec;
    FeatureMap features;
    std::vector<ImagePair> pairs;
    std::vector<VerifiedPair> verified;
  };
  static SixViews MakeSixViews() {
    SixViews six;
    six.rec = *gt_;
    while (six.rec.images.size() > 6) six.rec.images.erase(std::prev(six.rec.images.end()));
    six.features = ExtractFeatures(SiftOptions(), dir_->path().string(), six.rec);
    six.pairs = SelectPairs(PairSelectionOptions(), six.rec, six.features);
    six.verified = VerifyMatches(VerificationOptions(), six.rec, six.features,
                                 MatchPairs(MatchingOptions(), six.pairs, six.features));
    SetKeypoints(six.features, &six.rec);
    Triangulate(TriangulationOptions(), BuildTracks(six.verified, 2), &six.rec);
    return six;
  }
  static TempDirectory* dir_;
  static colmap::Reconstruction* gt_;
  static synth::TexturedScene* scene_;
};
TempDirectory* RingScene::dir_ = nullptr;
colmap::Reconstruction* RingScene::gt_ = nullptr;
synth::TexturedScene* RingScene::scene_ = nullptr;

TEST_F(RingScene, RecoversPosesFromThreeDegreesAndTenPercentOfTheBaseline) {
  colmap::Reconstruction rec = *gt_;
  const double baseline = testing::MedianBaseline(*gt_);
  const double scale = synth::SceneScale(*gt_);
  synth::PerturbPoses(3.0, 0.1 * baseline, 5, &rec);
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
    EXPECT_FALSE(f.prior_held_pose);
    EXPECT_GT(f.num_observations, 100) << f.name;
    moved += f.rotation_change_deg > 1.0;
  }
  EXPECT_EQ(moved, 16);  // the priors hold the gauge: no pose is held fixed
  EXPECT_TRUE(report.warnings.empty());  // 3 degrees of change is under the global check's 10
  // Undistorted images: the radial rule adds no term; fx = fy: one focal length.
  EXPECT_EQ(report.radial_decision.rfind("not added", 0), 0u) << report.radial_decision;
  EXPECT_GT(report.initial_rms_px, 3.0);
  EXPECT_LT(report.final_rms_px, 0.7);
  EXPECT_GT(report.num_iterations, 0);
  EXPECT_GT(report.num_points, 2000);
  // The shared focal length stays within 0.5%.
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_EQ(rec.cameras.begin()->second.model_id, colmap::CameraModelId::kSimplePinhole);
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
  // Near the true geometry the point-transfer check removes few guided matches.
  std::printf("point-transfer check: %d of %d guided matches removed, %d pairs rejected\n",
              report.num_guided_matches_contradicted, report.num_guided_matches,
              report.num_pairs_guided_contradicted);
  EXPECT_EQ(j["num_guided_matches_contradicted"], report.num_guided_matches_contradicted);
  EXPECT_EQ(j["num_pairs_guided_contradicted"], report.num_pairs_guided_contradicted);
  EXPECT_LT(report.num_guided_matches_contradicted, 0.03 * report.num_guided_matches);
  const GuidedMatchingOptions guided;
  EXPECT_GE(report.num_guided_rounds, guided.min_rounds);
  EXPECT_LE(report.num_guided_rounds, guided.max_rounds);
  EXPECT_EQ(j["num_guided_rounds"], report.num_guided_rounds);
}

// Guided matching runs at least min_rounds, then goes on while a round turns a camera by more than
// min_change_deg, up to max_rounds.
TEST_F(RingScene, GuidedRoundsGoOnWhileTheCamerasTurn) {
  const double baseline = testing::MedianBaseline(*gt_);
  auto rounds = [&](int min_rounds, int max_rounds, double min_change_deg) {
    colmap::Reconstruction rec = *gt_;
    synth::PerturbPoses(3.0, 0.1 * baseline, 5, &rec);
    RefineOptions options;
    options.num_retriangulation_rounds = 1;
    options.guided_matching.min_rounds = min_rounds;
    options.guided_matching.max_rounds = max_rounds;
    options.guided_matching.min_change_deg = min_change_deg;
    return RefineReconstruction(options, dir_->path().string(), &rec).num_guided_rounds;
  };
  EXPECT_EQ(rounds(1, 2, 180), 1);  // no camera turns by 180 deg: one round is enough
  EXPECT_EQ(rounds(2, 3, 180), 2);  // but never fewer than min_rounds
  EXPECT_EQ(rounds(1, 2, 0), 2);    // every round turns the cameras by something
  RefineOptions bad;
  bad.guided_matching.max_rounds = 1;  // fewer than min_rounds (2)
  EXPECT_THROW(bad.Check(), Error);
}

// Of the accepted pairs' matches, how many are true correspondences (the keypoint cast onto the
// scene in one image projects within 3 px of its match in the other), and how many were checked.
std::pair<int, int> RingScene::TrueMatches(const std::vector<VerifiedPair>& verified,
                                           const FeatureMap& features) {
  int good = 0, total = 0;
  for (const VerifiedPair& v : verified) {
    if (v.method == VerificationMethod::kRejected) continue;
    const colmap::Image& im1 = gt_->images.at(v.pair.image_id1);
    const colmap::Image& im2 = gt_->images.at(v.pair.image_id2);
    const colmap::Camera& camera = gt_->cameras.at(1);
    for (const FeatureMatch& m : v.inliers) {
      Eigen::Vector3d x;
      if (!synth::RayCast(*scene_, camera, im1.cam_from_world,
                          features.at(v.pair.image_id1).keypoints[m.idx1], &x)) {
        continue;
      }
      Eigen::Vector2d projected;
      if (!ProjectPoint(camera, im2.cam_from_world, x, &projected)) continue;
      ++total;
      good += (projected - features.at(v.pair.image_id2).keypoints[m.idx2]).norm() < 3.0;
    }
  }
  return {good, total};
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
  int by_initial = 0;
  for (const VerifiedPair& v : verified) by_initial += v.method == VerificationMethod::kInitialPose;
  const auto [good, total] = TrueMatches(verified, features);
  EXPECT_GT(total, 2000);
  EXPECT_GT(good, 0.95 * total) << good << " of " << total;
  // With exact poses the initial-pose check verifies most pairs itself.
  EXPECT_GT(by_initial, 0);
}

TEST_F(RingScene, GuidedMatchesAgreeWithTheTrueGeometry) {
  // From the true poses and points triangulated from the verified tracks: the windows find more
  // matches than the global ratio test kept, and nearly all of them are true.
  const SixViews six = MakeSixViews();
  const colmap::Reconstruction& part = six.rec;
  const FeatureMap& features = six.features;
  ASSERT_GT(part.points3D.size(), 500u);
  const std::vector<VerifiedPair> guided =
      GuidedMatches(GuidedMatchingOptions(), 15, part, features, six.pairs);
  const auto [good, total] = TrueMatches(guided, features);
  const auto [verified_good, verified_total] = TrueMatches(six.verified, features);
  std::printf("guided matches: %d of %d true; verified matches: %d of %d true\n", good, total,
              verified_good, verified_total);
  EXPECT_GT(good, verified_good);
  EXPECT_GT(good, 0.97 * total) << good << " of " << total;
  for (const VerifiedPair& v : guided) {
    if (v.method == VerificationMethod::kRejected) continue;
    EXPECT_EQ(v.method, VerificationMethod::kGuided);
    // num_matches: found in the windows; inliers: those the point-transfer check kept.
    EXPECT_LE(static_cast<int>(v.inliers.size()), v.num_matches);
  }
}

TEST_F(RingScene, GuidedMatchesThatContradictThePointsAreDropped) {
  // The point-transfer check: from the true poses, guided matches land on the points
  // triangulated from the verified tracks and every pair keeps them. Points moved away (a tenth
  // of the scene scale, as points triangulated in a wrong geometry would be) make the matches
  // that see them contradict them: with a third of the points moved those matches go and the
  // pairs stay; with all of them moved every pair that can be checked is rejected.
  const SixViews six = MakeSixViews();
  const colmap::Reconstruction& part = six.rec;
  const FeatureMap& features = six.features;
  ASSERT_GT(part.points3D.size(), 500u);
  auto run = [&](const colmap::Reconstruction& rec, double min_ratio, int* num_pairs) {
    GuidedMatchingOptions options;
    options.transfer_min_ratio = min_ratio;
    int matches = 0;
    *num_pairs = 0;
    for (const VerifiedPair& v : GuidedMatches(options, 15, rec, features, six.pairs)) {
      if (v.method == VerificationMethod::kRejected) continue;
      ++*num_pairs;
      matches += static_cast<int>(v.inliers.size());
    }
    return matches;
  };
  int pairs_unchecked = 0, pairs_checked = 0;
  const int unchecked = run(part, 0.0, &pairs_unchecked);
  const int checked = run(part, GuidedMatchingOptions().transfer_min_ratio, &pairs_checked);
  EXPECT_EQ(pairs_checked, pairs_unchecked);
  EXPECT_GT(checked, 0.97 * unchecked) << checked << " of " << unchecked;
  const Eigen::Vector3d shift = 0.1 * synth::SceneScale(*gt_) * Eigen::Vector3d(1, 0, 0);
  colmap::Reconstruction some = part;
  int k = 0;
  for (auto& [id, point] : some.points3D) {
    if (k++ % 3 == 0) point.xyz += shift;
  }
  int pairs_some = 0;
  const int some_matches = run(some, GuidedMatchingOptions().transfer_min_ratio, &pairs_some);
  EXPECT_EQ(pairs_some, pairs_unchecked);
  EXPECT_LT(some_matches, 0.9 * checked) << some_matches << " of " << checked;
  EXPECT_GT(some_matches, 0.5 * checked) << some_matches << " of " << checked;
  colmap::Reconstruction all = part;
  for (auto& [id, point] : all.points3D) point.xyz += shift;
  int pairs_all = 0;
  EXPECT_EQ(run(all, GuidedMatchingOptions().transfer_min_ratio, &pairs_all), 0);
  EXPECT_EQ(pairs_all, 0);
}

TEST_F(RingScene, AFrameShowingAnotherViewIsHeldAtItsPriorPose) {
  // Image 5 shows what camera 13 (across the ring) sees: its tracks would pull it 180 degrees
  // round. It must come out at its prior pose, marked, and the rest refined as usual.
  TempDirectory dir("refine_wrong_view");
  for (const auto& [id, image] : gt_->images) {
    const image_t source = id == 5 ? 13 : id;
    fs::copy_file(dir_->path() / gt_->images.at(source).name, dir.path() / image.name);
  }
  colmap::Reconstruction rec = *gt_;
  synth::PerturbPoses(3.0, 0.1 * testing::MedianBaseline(*gt_), 8, &rec);
  // The global check, with its threshold under the 3 degrees every frame moves: it warns.
  RefineOptions options;
  options.acceptance.warn_rotation_change_deg = 1.0;
  const RefineReport report = RefineReconstruction(options, dir.path().string(), &rec);
  std::printf("%s", report.Summary().c_str());
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("the refined cameras differ from the initial ones by"),
            std::string::npos)
      << report.warnings[0];
  EXPECT_GT(report.median_rotation_change_deg, 2.0);
  const FrameReport& wrong = report.frames.at(4);
  ASSERT_EQ(wrong.image_id, 5u);
  EXPECT_NE(wrong.status, FrameStatus::kOk);
  EXPECT_TRUE(wrong.prior_held_pose);
  EXPECT_FALSE(wrong.reason.empty());
  // Its prior pose: the initial pose carried by the similarity of the others.
  EXPECT_LT(wrong.rotation_change_deg, 1e-9);
  EXPECT_LT(wrong.center_change, 1e-9);
  EXPECT_LT(report.alignment_rotation_deg, 1.0);  // the model did not turn (centre fit noise)
  EXPECT_EQ(report.num_frames_ok, 15);
  colmap::Reconstruction others = rec;
  others.images.erase(5);
  EXPECT_LT(testing::ComparePoses(others, *gt_).max_rotation_deg, 0.1);
  EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty());
}

// Resection from the true points: an image whose observations were removed is placed again from
// its verified matches to the others' points, from a prior 10 degrees off; with a tighter bound
// on the change, or more inliers asked than there are, it is refused and keeps the prior.
TEST_F(RingScene, ResectionPlacesAFrameFromItsMatchesToThePoints) {
  SixViews six = MakeSixViews();
  const image_t id = 3;
  const colmap::Rigid3d truth = six.rec.images.at(id).cam_from_world;
  RemoveImageObservations(id, &six.rec);
  colmap::Rigid3d prior = truth;
  prior.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d(1, 2, 3).normalized())) *
                   truth.rotation;
  prior.translation = -(prior.rotation * CameraCenter(truth));
  ResectionOptions options;
  const Resection r = ResectImage(options, id, prior, six.verified, six.features, six.rec);
  std::printf("resection: %d of %d correspondences, turned %.3f deg\n", r.num_inliers,
              r.num_correspondences, r.rotation_change_deg);
  ASSERT_TRUE(r.ok);
  EXPECT_GT(r.num_inliers, 100);
  EXPECT_GE(r.num_inliers, 0.9 * r.num_correspondences);  // true matches, true points
  EXPECT_NEAR(r.rotation_change_deg, 10, 0.05);
  EXPECT_LT(RotationAngleDeg(r.cam_from_world.rotation.toRotationMatrix() *
                             truth.rotation.toRotationMatrix().transpose()),
            0.05);
  EXPECT_LT((CameraCenter(r.cam_from_world) - CameraCenter(truth)).norm(),
            0.002 * testing::MedianBaseline(*gt_));
  options.max_rotation_change_deg = 5;
  const Resection bounded = ResectImage(options, id, prior, six.verified, six.features, six.rec);
  EXPECT_FALSE(bounded.ok);
  EXPECT_EQ(bounded.cam_from_world.rotation.coeffs(), prior.rotation.coeffs());
  options = ResectionOptions();
  options.min_inliers = r.num_correspondences + 1;
  EXPECT_FALSE(ResectImage(options, id, prior, six.verified, six.features, six.rec).ok);
  options.min_inliers = 2;
  EXPECT_THROW(ResectImage(options, id, prior, six.verified, six.features, six.rec), Error);
}

// A frame whose initial pose is far worse than the others' loses its observations to the first
// triangulation and adjustment; resected in the adjusted geometry it is refined like the others.
// Without the resection it is held at its prior pose.
TEST_F(RingScene, AFrameLeftOutByTheFirstAdjustmentIsResected) {
  colmap::Reconstruction initial = *gt_;
  synth::PerturbPoses(2.0, 0.05 * testing::MedianBaseline(*gt_), 9, &initial);
  colmap::Image& far = initial.images.at(7);
  const Eigen::Vector3d centre = CameraCenter(far.cam_from_world);
  far.cam_from_world.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d(0, 1, 0.3).normalized())) *
      far.cam_from_world.rotation;
  const Eigen::Vector3d moved = centre + testing::MedianBaseline(*gt_) * Eigen::Vector3d(0.6, 0, 0.8);
  far.cam_from_world.translation = -(far.cam_from_world.rotation * moved);
  auto run = [&](bool resection, RefineReport* report) {
    colmap::Reconstruction rec = initial;
    RefineOptions options;
    options.resection.enabled = resection;
    *report = RefineReconstruction(options, dir_->path().string(), &rec);
    std::printf("resection %s: %s", resection ? "on" : "off", report->Summary().c_str());
    return testing::ComparePoses(rec, *gt_);
  };
  RefineReport without, with;
  const testing::PoseErrors off = run(false, &without);
  const testing::PoseErrors on = run(true, &with);
  const FrameReport& held = without.frames.at(6);
  ASSERT_EQ(held.image_id, 7u);
  EXPECT_EQ(held.status, FrameStatus::kFewMatches) << held.reason;
  EXPECT_GT(off.max_rotation_deg, 5.0);
  const FrameReport& resected = with.frames.at(6);
  EXPECT_EQ(resected.status, FrameStatus::kOk) << resected.reason;
  EXPECT_TRUE(resected.resected);
  EXPECT_EQ(with.num_frames_resected, 1);
  EXPECT_EQ(with.num_frames_ok, 16);
  EXPECT_GT(resected.num_observations, 100);
  EXPECT_LT(on.max_rotation_deg, 0.1);
  EXPECT_EQ(nlohmann::json::parse(with.ToJson())["num_frames_resected"], 1);
}

TEST(RefineRadial, TheRuleAddsDistortionWhenTheImagesHaveIt) {
  // Rendered through SIMPLE_RADIAL k = -0.12; the initial model is undistorted PINHOLE, as a
  // feed-forward model's. RingScene's main test checks the other half: undistorted images get
  // no radial term.
  TempDirectory dir("refine_radial");
  synth::RingOptions ring;
  ring.num_images = 12;
  ring.width = 480;
  ring.height_px = 360;
  ring.focal = 320;
  ring.shared_camera = true;
  ring.model = colmap::CameraModelId::kSimpleRadial;
  colmap::Reconstruction gt = synth::MakeRing(ring);
  gt.cameras.at(1).params[3] = -0.12;
  synth::RenderTexturedScene(synth::MakeTexturedScene(6), gt, dir.path().string());
  colmap::Reconstruction rec = gt;
  rec.cameras.at(1).model_id = colmap::CameraModelId::kPinhole;
  rec.cameras.at(1).params = {320, 320, 240, 180};
  synth::PerturbPoses(2.0, 0.05 * testing::MedianBaseline(gt), 9, &rec);
  const RefineReport report = RefineReconstruction(RefineOptions(), dir.path().string(), &rec);
  std::printf("%s", report.Summary().c_str());
  EXPECT_EQ(report.radial_decision.rfind("added", 0), 0u) << report.radial_decision;
  ASSERT_EQ(rec.cameras.size(), 1u);
  const colmap::Camera& camera = rec.cameras.begin()->second;
  EXPECT_EQ(camera.model_id, colmap::CameraModelId::kSimpleRadial);
  EXPECT_NEAR(camera.params[3], -0.12, 0.02);
  EXPECT_NEAR(camera.params[0], 320, 3.2);
  EXPECT_LT(testing::ComparePoses(rec, gt).max_rotation_deg, 0.25);
}

// A small scene (6 cameras on a 50-degree arc, 480x360) for the degenerate cases.
struct SmallScene {
  TempDirectory dir{"refine_small"};
  colmap::Reconstruction gt;
  SmallScene() {
    synth::RingOptions ring;
    ring.num_images = 6;
    ring.arc_deg = 50;
    ring.width = 480;
    ring.height_px = 360;
    ring.focal = 320;
    gt = synth::MakeRing(ring);
    synth::RenderTexturedScene(synth::MakeTexturedScene(4), gt, dir.path().string());
  }
};

TEST(RefineDegenerate, AFrameThatMatchesNothingKeepsItsInitialPose) {
  SmallScene s;
  // Image 4 becomes a flat grey picture: no features, no matches.
  cv::imwrite((s.dir.path() / s.gt.images.at(4).name).string(),
              cv::Mat(360, 480, CV_8UC3, cv::Scalar(128, 128, 128)));
  colmap::Reconstruction rec = s.gt;
  synth::PerturbPoses(3.0, 0.1 * testing::MedianBaseline(s.gt), 6, &rec);
  const colmap::Rigid3d initial = rec.images.at(4).cam_from_world;
  const testing::PoseErrors initial_errors = testing::ComparePoses(rec, s.gt);
  const RefineReport report = RefineReconstruction(RefineOptions(), s.dir.path().string(), &rec);
  const FrameReport& bad = report.frames.at(3);
  ASSERT_EQ(bad.image_id, 4u);
  EXPECT_EQ(bad.status, FrameStatus::kUnmatched);
  EXPECT_TRUE(bad.prior_held_pose);
  EXPECT_EQ(bad.num_features, 0);
  EXPECT_EQ(bad.num_observations, 0);
  // Its prior pose: the initial pose carried into the refined model, its centre by the similarity
  // of the other frames' centres, its orientation by the rotation of their orientations.
  EXPECT_LT(bad.rotation_change_deg, 1e-9);
  EXPECT_LT(bad.center_change, 1e-9);
  EXPECT_LT(rec.images.at(4).cam_from_world.rotation.angularDistance(initial.rotation) * 180 / M_PI,
            report.alignment_orientation_rotation_deg + 1e-6);
  // So it keeps its orientation error: on the orientations' own alignment within 0.1 deg of where
  // it started. On this short arc of noisy centres the centres' similarity turns by 1.9 deg
  // against the orientations (`alignment_disagreement_deg`); carrying the orientation with it
  // took this error from 3.24 to 3.92 deg.
  const testing::PoseErrors final_errors = testing::ComparePoses(rec, s.gt);
  ASSERT_EQ(final_errors.per_image.at(3).name, s.gt.images.at(4).name);
  EXPECT_NEAR(final_errors.per_image.at(3).rotation_aligned_deg,
              initial_errors.per_image.at(3).rotation_aligned_deg, 0.1);
  std::printf(
      "held frame, orientation-aligned error %.3f -> %.3f deg; centres and orientations "
      "disagree by %.3f deg\n",
      initial_errors.per_image.at(3).rotation_aligned_deg,
      final_errors.per_image.at(3).rotation_aligned_deg, report.alignment_disagreement_deg);
  EXPECT_FALSE(bad.reason.empty());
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
  EXPECT_EQ(j["frames"][3]["prior_held_pose"], true);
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
    EXPECT_TRUE(f.prior_held_pose);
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
  synth::RingOptions ring;
  ring.num_images = 5;
  ring.width = 480;
  ring.height_px = 360;
  ring.focal = 320;
  colmap::Reconstruction rec = synth::MakeRing(ring);
  const Eigen::Vector3d center(2.8, 0, 1.8);
  int k = 0;
  for (auto& [id, image] : rec.images) {
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(Eigen::AngleAxisd((k++ - 2) * 0.12, Eigen::Vector3d::UnitY())) *
        rec.images.at(1).cam_from_world.rotation;
    image.cam_from_world.rotation = q;
    image.cam_from_world.translation = -(q * center);
  }
  synth::RenderTexturedScene(synth::MakeTexturedScene(5), rec, dir.path().string());
  const colmap::Reconstruction initial = rec;
  const RefineReport report = RefineReconstruction(RefineOptions(), dir.path().string(), &rec);
  EXPECT_EQ(report.num_points, 0);
  EXPECT_EQ(report.num_frames_ok, 0);
  for (const FrameReport& f : report.frames) {
    EXPECT_TRUE(f.prior_held_pose) << f.name;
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
  synth::RingOptions ring;
  ring.num_images = 3;
  s.gt = synth::MakeRing(ring);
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
  bad = RefineOptions();
  bad.num_retriangulation_rounds = -1;
  try {
    RefineReconstruction(bad, s.dir.path().string(), &rec);
    FAIL() << "expected gth::Error";
  } catch (const gth::Error& e) {
    EXPECT_NE(std::string(e.what()).find("num_retriangulation_rounds"), std::string::npos)
        << e.what();
  }
  // An empty model is not an error: nothing to do, said so.
  colmap::Reconstruction empty;
  const RefineReport report = RefineReconstruction(RefineOptions(), s.dir.path().string(), &empty);
  EXPECT_EQ(report.num_images, 0);
  EXPECT_FALSE(report.warnings.empty());
}

TEST(RefinePreparation, SharedIntrinsicsAndRadialUpgrade) {
  synth::RingOptions ring;
  ring.num_images = 4;
  colmap::Reconstruction rec = synth::MakeRing(ring);  // one PINHOLE camera per image
  rec.cameras.at(2).params[0] = 440;
  rec.cameras.at(2).params[1] = 440;
  // Image 4 has another EXIF camera: it keeps its own.
  const colmap::Reconstruction per_image = rec;
  colmap::Reconstruction by_exif = rec;
  EXPECT_EQ(ShareIntrinsics({{1, "Canon X"}, {2, "Canon X"}, {3, "Canon X"}, {4, "Nikon Y"}}, &by_exif), 2);
  EXPECT_EQ(by_exif.cameras.size(), 2u);
  EXPECT_EQ(by_exif.images.at(4).camera_id, 4u);
  EXPECT_EQ(by_exif.images.at(3).camera_id, 1u);
  EXPECT_EQ(ShareIntrinsics({}, &rec), 3);
  ASSERT_EQ(rec.cameras.size(), 1u);
  EXPECT_DOUBLE_EQ(rec.cameras.at(1).params[0], (3 * 420 + 440) / 4.0);
  for (const auto& [id, image] : rec.images) EXPECT_EQ(image.camera_id, 1u);
  colmap::Reconstruction distorted = rec;
  AddRadialDistortion(&distorted);
  EXPECT_EQ(distorted.cameras.at(1).model_id, colmap::CameraModelId::kOpenCV);
  EXPECT_EQ(distorted.cameras.at(1).params.size(), 8u);
  EXPECT_EQ(distorted.cameras.at(1).params[4], 0.0);
  // fx = fy: one focal; then a radial term is SIMPLE_RADIAL's k.
  EXPECT_EQ(UseSquarePixels(0.01, &rec), 1);
  EXPECT_EQ(rec.cameras.at(1).model_id, colmap::CameraModelId::kSimplePinhole);
  EXPECT_DOUBLE_EQ(rec.cameras.at(1).params[0], (3 * 420 + 440) / 4.0);
  AddRadialDistortion(&rec);
  EXPECT_EQ(rec.cameras.at(1).model_id, colmap::CameraModelId::kSimpleRadial);
  EXPECT_EQ(rec.cameras.at(1).params.size(), 4u);
  // 2% apart: not square pixels.
  colmap::Reconstruction oblong = per_image;
  oblong.cameras.at(1).params[1] = 420 * 1.02;
  EXPECT_EQ(UseSquarePixels(0.01, &oblong), 3);
  EXPECT_EQ(oblong.cameras.at(1).model_id, colmap::CameraModelId::kPinhole);
}

}  // namespace
}  // namespace gth::refine
