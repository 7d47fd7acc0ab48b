// What the refinement knows besides the model (KnownGeometry): given intrinsics are held exactly,
// and known poses (a COLMAP model, a TUM trajectory, positions alone as GPS gives them) put the
// refined model in their frame and scale, whatever frame the initial model was in. On a rendered
// ring with known geometry; plus the WGS84 -> ENU conversion against closed forms.
#include "refine/pose_priors.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "refine/camera_models.h"
#include "refine/refine.h"
#include "synthetic_scene.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

// The ellipsoid's radii of curvature at `p`'s latitude, raised by its altitude: along the
// meridian and across it (the prime vertical).
std::pair<double, double> Radii(const Geodetic& p) {
  const double a = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f);
  const double lat = p.latitude_deg * M_PI / 180, s2 = std::sin(lat) * std::sin(lat);
  return {a * (1 - e2) / std::pow(1 - e2 * s2, 1.5) + p.altitude_m, a / std::sqrt(1 - e2 * s2) + p.altitude_m};
}

// A point `north` metres along the meridian, `east` metres along the parallel, or `up` metres
// above `origin` (one of them non-zero).
Geodetic Offset(const Geodetic& origin, double east, double north, double up) {
  const auto [meridian, normal] = Radii(origin);
  const double lat = origin.latitude_deg * M_PI / 180;
  return {origin.latitude_deg + north / meridian * 180 / M_PI,
          origin.longitude_deg + east / (normal * std::cos(lat)) * 180 / M_PI, origin.altitude_m + up};
}

TEST(EnuFromGeodetic, MatchesTheClosedFormOfSmallOffsets) {
  for (const Geodetic origin : {Geodetic{48.8583701, 2.2944813, 35}, Geodetic{-33.86, 151.21, 4},
                                Geodetic{0, 0, 0}, Geodetic{78.2, 15.6, 120}}) {
    const auto [meridian, normal] = Radii(origin);
    const double lat = origin.latitude_deg * M_PI / 180;
    // 100 m north along the meridian is at y = 100, and the Earth's curvature drops it by
    // d^2 / 2R (0.8 mm).
    const Eigen::Vector3d north = EnuFromGeodetic(Offset(origin, 0, 100, 0), origin);
    EXPECT_NEAR(north.x(), 0, 1e-6);
    EXPECT_NEAR(north.y(), 100, 1e-5);
    EXPECT_NEAR(north.z(), -100.0 * 100 / (2 * meridian), 1e-5);
    // 30 m east along the parallel, which curves towards the pole: y = x^2 tan(lat) / 2N.
    const Eigen::Vector3d east = EnuFromGeodetic(Offset(origin, 30, 0, 0), origin);
    EXPECT_NEAR(east.x(), 30, 1e-5);
    EXPECT_NEAR(east.y(), 30.0 * 30 * std::tan(lat) / (2 * normal), 1e-5);
    EXPECT_NEAR(east.z(), -30.0 * 30 / (2 * normal), 1e-5);
    const Eigen::Vector3d up = EnuFromGeodetic(Offset(origin, 0, 0, 12.5), origin);
    EXPECT_NEAR((up - Eigen::Vector3d(0, 0, 12.5)).norm(), 0, 1e-8);
    EXPECT_NEAR(EnuFromGeodetic(origin, origin).norm(), 0, 1e-9);
  }
}

TEST(PriorFrame, RecoversASimilarityAndRefusesCollinearCentres) {
  synth::RingOptions ring;
  ring.num_images = 6;
  const colmap::Reconstruction gt = synth::MakeRing(ring);
  Sim3d sim;
  sim.scale = 0.37;
  sim.rotation = AxisAngle(Eigen::Vector3d(1, 2, 3).normalized(), 0.7);
  sim.translation = Eigen::Vector3d(4, -5, 6);
  colmap::Reconstruction moved = gt;
  TransformReconstruction(sim.Inverse(), &moved);
  PosePriors priors;
  for (const auto& [id, image] : gt.images) priors.images[id].center = CameraCenter(image.cam_from_world);
  const Sim3d found = PriorFrameFromModel(priors, moved);
  EXPECT_NEAR(found.scale, sim.scale, 1e-12);
  EXPECT_NEAR((found.rotation - sim.rotation).norm(), 0, 1e-12);
  TransformReconstruction(found, &moved);
  EXPECT_LT(PriorResidual(priors, moved), 1e-12);
  for (const auto& [id, image] : gt.images)
    EXPECT_LT(image.cam_from_world.rotation.angularDistance(moved.images.at(id).cam_from_world.rotation), 1e-12);
  // Centres on a line fix no rotation about it; two fix nothing.
  PosePriors line;
  line.source = "line.txt";
  for (colmap::image_t id = 1; id <= 4; ++id) line.images[id].center = Eigen::Vector3d(id, 2.0 * id, 0);
  colmap::Reconstruction on_line = gt;
  for (auto& [id, image] : on_line.images) image.cam_from_world.translation = -(image.cam_from_world.rotation * line.images[std::min<colmap::image_t>(id, 4)].center);
  EXPECT_THROW(PriorFrameFromModel(line, on_line), Error);
  line.images.erase(3);
  line.images.erase(4);
  try {
    PriorFrameFromModel(line, gt);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line.txt: 2 image(s) have a pose prior"), std::string::npos) << e.what();
  }
}

TEST(PosePriorFiles, ModelsByNameAndTumTrajectoriesByOrder) {
  TempDirectory dir("pose_prior_files");
  synth::RingOptions ring;
  ring.num_images = 4;
  const colmap::Reconstruction gt = synth::MakeRing(ring);
  colmap::Reconstruction partial = gt;
  partial.images.erase(2);
  colmap::WriteReconstruction((dir.path() / "model").string(), partial, colmap::Format::kText);
  fs::remove(dir.path() / "model" / "points3D.txt");  // not needed
  const std::map<colmap::image_t, std::string> names = {{7, "img_003.png"}, {8, "img_001.png"}, {9, "other.png"}};
  const auto by_name = ReadModelPosePriors((dir.path() / "model").string(), names);
  ASSERT_EQ(by_name.size(), 1u);  // img_001 is not in the model, other.png nowhere
  EXPECT_LT((by_name.at(7).center - CameraCenter(gt.images.at(4).cam_from_world)).norm(), 1e-12);
  EXPECT_LT(by_name.at(7).cam_from_world->angularDistance(gt.images.at(4).cam_from_world.rotation), 1e-12);

  std::ofstream tum(dir.path() / "traj.txt");
  tum << "# timestamp tx ty tz qx qy qz qw\n" << std::setprecision(17);
  for (const auto& [id, image] : gt.images) {
    const Eigen::Vector3d c = CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond q = image.cam_from_world.rotation.conjugate();  // world_from_cam
    tum << id * 0.1 << " " << c.x() << " " << c.y() << " " << c.z() << " " << q.x() << " " << q.y() << " " << q.z()
        << " " << q.w() << "\n";
  }
  tum.close();
  const auto by_order = ReadTumPosePriors((dir.path() / "traj.txt").string(), {11, 12, 13, 14});
  ASSERT_EQ(by_order.size(), 4u);
  for (colmap::image_t i = 1; i <= 4; ++i) {
    EXPECT_LT((by_order.at(10 + i).center - CameraCenter(gt.images.at(i).cam_from_world)).norm(), 1e-12);
    EXPECT_LT(by_order.at(10 + i).cam_from_world->angularDistance(gt.images.at(i).cam_from_world.rotation), 1e-12);
  }
  try {
    ReadTumPosePriors((dir.path() / "traj.txt").string(), {1, 2, 3});
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("traj.txt: 4 poses for 3 images"), std::string::npos) << e.what();
  }
}

TEST(KnownIntrinsics, PreparationLeavesHeldCamerasAlone) {
  synth::RingOptions ring;
  ring.num_images = 4;
  colmap::Reconstruction rec = synth::MakeRing(ring);  // four equal PINHOLE cameras
  rec.cameras.at(2).params[0] = 421;
  const colmap::Reconstruction before = rec;
  EXPECT_EQ(ShareIntrinsics({}, &rec, {1, 2}), 1);  // cameras 3 and 4 merge, 1 and 2 stay
  EXPECT_EQ(rec.cameras.size(), 3u);
  EXPECT_EQ(UseSquarePixels(0.01, &rec, {1, 2}), 1);
  AddRadialDistortion(&rec, {1, 2});
  for (colmap::camera_t id : {1, 2}) {
    EXPECT_EQ(rec.cameras.at(id).model_id, colmap::CameraModelId::kPinhole);
    EXPECT_EQ(rec.cameras.at(id).params, before.cameras.at(id).params);
  }
  EXPECT_EQ(rec.cameras.at(3).model_id, colmap::CameraModelId::kSimpleRadial);
}

// Eight views on a 140-degree arc through a distorted OPENCV camera, rendered once.
class KnownGeometryScene : public ::testing::Test {
 public:
  static void SetUpTestSuite() {
    dir_ = new TempDirectory("known_geometry");
    synth::RingOptions ring;
    ring.num_images = 8;
    ring.arc_deg = 140;
    ring.width = 480;
    ring.height_px = 360;
    ring.shared_camera = true;
    ring.model = colmap::CameraModelId::kOpenCV;
    gt_ = new colmap::Reconstruction(synth::MakeRing(ring));
    gt_->cameras.at(1).params = {322.5, 318.25, 243.1, 177.6, -0.08, 0.012, 0.0015, -0.0007};
    synth::RenderTexturedScene(synth::MakeTexturedScene(8), *gt_, dir_->path().string());
  }
  static void TearDownTestSuite() {
    delete gt_;
    delete dir_;
  }
  // Shorter than the defaults (one round in the adjusted geometry, no guided matching): the
  // rendered views need no more.
  static RefineOptions Options() {
    RefineOptions o;
    o.sift.max_num_features = 3000;
    o.num_retriangulation_rounds = 1;
    o.guided_matching.enabled = false;
    return o;
  }
  // The true model perturbed (2 degrees, 5% of the baseline) and moved into another frame (scale,
  // rotation, translation), as a network's model is: the camera given exactly.
  static colmap::Reconstruction InitialModel() {
    colmap::Reconstruction rec = *gt_;
    synth::PerturbPoses(2.0, 0.05 * testing::MedianBaseline(*gt_), 3, &rec);
    Sim3d network_from_true;
    network_from_true.scale = 0.31;
    network_from_true.rotation = AxisAngle(Eigen::Vector3d(0.3, -1, 0.2).normalized(), 2.1);
    network_from_true.translation = Eigen::Vector3d(1.5, 0.2, -3);
    TransformReconstruction(network_from_true, &rec);
    return rec;
  }
  // Centre and rotation errors against the truth, in the truth's frame (no alignment).
  static void ExpectInTheTrueFrame(const colmap::Reconstruction& rec, double max_center, double max_rotation_deg) {
    for (const auto& [id, image] : gt_->images) {
      const colmap::Rigid3d& got = rec.images.at(id).cam_from_world;
      EXPECT_LT((CameraCenter(got) - CameraCenter(image.cam_from_world)).norm(), max_center) << image.name;
      EXPECT_LT(got.rotation.angularDistance(image.cam_from_world.rotation) * 180 / M_PI, max_rotation_deg)
          << image.name;
    }
  }
  static void ExpectCameraAsGiven(const colmap::Reconstruction& rec) {
    ASSERT_EQ(rec.cameras.size(), 1u);
    EXPECT_EQ(rec.cameras.begin()->second.model_id, colmap::CameraModelId::kOpenCV);
    EXPECT_EQ(rec.cameras.begin()->second.params, gt_->cameras.at(1).params);  // bit for bit
  }
  static std::string Dir() { return dir_->path().string(); }
  static TempDirectory* dir_;
  static colmap::Reconstruction* gt_;
};
TempDirectory* KnownGeometryScene::dir_ = nullptr;
colmap::Reconstruction* KnownGeometryScene::gt_ = nullptr;

// The refinement of InitialModel with the camera given and `poses`: its report, the model in *rec.
RefineReport RefineWith(PosePriors poses, double position_sigma, colmap::Reconstruction* rec) {
  KnownGeometry known;
  known.fixed_intrinsics = {1};
  known.poses = std::move(poses);
  known.poses.position_sigma = position_sigma;
  known.poses.rotation_sigma_deg = 1;
  *rec = KnownGeometryScene::InitialModel();
  const RefineReport report =
      RefineReconstruction(KnownGeometryScene::Options(), KnownGeometryScene::Dir(), rec, nullptr, &known);
  std::printf("%s", report.Summary().c_str());
  EXPECT_TRUE(report.pose_priors);
  if (report.pose_priors) {
    EXPECT_EQ(report.pose_priors->num_images, 8);
    EXPECT_NEAR(report.pose_priors->alignment_scale, 1 / 0.31, 0.1);
    EXPECT_LT(report.pose_priors->final_rms, report.pose_priors->initial_rms);
  }
  EXPECT_EQ(report.num_frames_ok, 8);
  EXPECT_TRUE(report.cameras.at(0).held);
  return report;
}

TEST_F(KnownGeometryScene, AModelsPosesPutTheRefinedModelInTheirFrame) {
  TempDirectory dir("model_priors");
  colmap::WriteReconstruction((dir.path() / "model").string(), *gt_, colmap::Format::kBinary);
  std::map<colmap::image_t, std::string> names;
  for (const auto& [id, image] : gt_->images) names[id] = image.name;
  PosePriors priors;
  priors.source = "model";
  priors.images = ReadModelPosePriors((dir.path() / "model").string(), names);
  colmap::Reconstruction rec;
  RefineWith(priors, 0.05, &rec);
  ExpectCameraAsGiven(rec);
  ExpectInTheTrueFrame(rec, 0.005 * synth::SceneScale(*gt_), 0.2);
}

TEST_F(KnownGeometryScene, ATumTrajectoryPutsTheRefinedModelInItsFrame) {
  TempDirectory dir("tum_priors");
  const std::string path = (dir.path() / "trajectory.txt").string();
  std::ofstream tum(path);
  tum << std::setprecision(17);
  std::vector<colmap::image_t> ids;
  for (const auto& [id, image] : gt_->images) {
    const Eigen::Vector3d c = CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond q = image.cam_from_world.rotation.conjugate();  // world_from_cam
    tum << 1000 + id / 30.0 << " " << c.x() << " " << c.y() << " " << c.z() << " " << q.x() << " " << q.y()
        << " " << q.z() << " " << q.w() << "\n";
    ids.push_back(id);
  }
  tum.close();
  PosePriors priors;
  priors.source = path;
  priors.images = ReadTumPosePriors(path, ids);
  colmap::Reconstruction rec;
  RefineWith(priors, 0.05, &rec);
  ExpectCameraAsGiven(rec);
  ExpectInTheTrueFrame(rec, 0.005 * synth::SceneScale(*gt_), 0.2);
}

// Positions alone, as GPS gives them: the orientations are the initial model's (moved into the
// priors' frame), held by the usual 3-degree prior. The positions fix the frame's orientation only
// as well as their spread over their sigma does: on this arc (centres 2 units from their centroid,
// 0.3 of height jitter) a sigma of 0.05 leaves the frame tilted by 1.4 degrees towards the initial
// model's orientations, 0.005 by 0.24 at most.
TEST_F(KnownGeometryScene, PositionsAlonePutTheRefinedModelInTheirFrame) {
  PosePriors priors;
  priors.source = "positions";
  for (const auto& [id, image] : gt_->images) priors.images[id].center = CameraCenter(image.cam_from_world);
  colmap::Reconstruction rec;
  RefineWith(priors, 0.005, &rec);
  ExpectCameraAsGiven(rec);
  ExpectInTheTrueFrame(rec, 0.005 * synth::SceneScale(*gt_), 0.3);
}

}  // namespace
}  // namespace gth::refine
