// The refinement's COLMAP database (refine/database.h) on a rendered scene with known cameras:
// descriptors as COLMAP's extractor scales them, verified pairs whose geometry the true cameras
// confirm, and the real colmap's mapper and point_triangulator carrying on from it without a
// matching step of their own.
#include "refine/database.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "colmap_plugin/reconstruction_io.h"
#include "colmap_test_util.h"
#include "core/fs.h"
#include "refine/refine.h"
#include "synthetic_scene.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

class RefineDatabase : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDirectory("refine_database");
    synth::RingOptions ring;
    ring.num_images = 8;
    ring.arc_deg = 120;
    ring.width = 480;
    ring.height_px = 360;
    ring.focal = 320;
    gt_ = new colmap::Reconstruction(synth::MakeRing(ring));
    synth::RenderTexturedScene(synth::MakeTexturedScene(3), *gt_, Images());
    refined_ = new colmap::Reconstruction(*gt_);
    synth::PerturbPoses(2.0, 0.05, 11, refined_);
    matches_ = new RefineMatches;
    RefineReconstruction(RefineOptions(), Images(), refined_, matches_);
    db_ = new colmap::Database(RefinementDatabase(*refined_, *matches_));
  }
  static void TearDownTestSuite() {
    delete db_;
    delete matches_;
    delete refined_;
    delete gt_;
    delete dir_;
  }
  static std::string Images() { return (dir_->path() / "images").string(); }
  static TempDirectory* dir_;
  static colmap::Reconstruction *gt_, *refined_;
  static RefineMatches* matches_;
  static colmap::Database* db_;
};
TempDirectory* RefineDatabase::dir_ = nullptr;
colmap::Reconstruction* RefineDatabase::gt_ = nullptr;
colmap::Reconstruction* RefineDatabase::refined_ = nullptr;
RefineMatches* RefineDatabase::matches_ = nullptr;
colmap::Database* RefineDatabase::db_ = nullptr;

TEST(DescriptorsToUnsignedByte, ScalesBy512RoundsAndSaturates) {
  DescriptorMatrix d = DescriptorMatrix::Zero(2, 128);
  d(0, 0) = 0.25f;      // 128
  d(0, 1) = 0.0009f;    // 0.46 -> 0
  d(0, 2) = 0.001f;     // 0.512 -> 1
  d(1, 0) = 0.6f;       // 307 -> 255
  d(1, 127) = 0.4990f;  // 255.5 -> 255 (rounded up, then saturated)
  const colmap::Descriptors u = DescriptorsToUnsignedByte(d);
  ASSERT_EQ(u.rows(), 2);
  ASSERT_EQ(u.cols(), 128);
  EXPECT_EQ(u(0, 0), 128);
  EXPECT_EQ(u(0, 1), 0);
  EXPECT_EQ(u(0, 2), 1);
  EXPECT_EQ(u(1, 0), 255);
  EXPECT_EQ(u(1, 127), 255);
  EXPECT_EQ(u(1, 5), 0);
}

TEST_F(RefineDatabase, HoldsEveryImagesFeaturesWithTheModelsIds) {
  EXPECT_TRUE(colmap::ValidateDatabase(*db_).empty());
  ASSERT_EQ(db_->images.size(), refined_->images.size());
  for (const auto& [id, image] : refined_->images) {
    ASSERT_TRUE(db_->images.count(id));
    EXPECT_EQ(db_->images.at(id).name, image.name);
    EXPECT_EQ(db_->images.at(id).camera_id, image.camera_id);
    const ImageFeatures& f = matches_->features.at(id);
    ASSERT_GT(f.keypoints.size(), 100u) << image.name;
    // Keypoint row = the refined model's point2D index: the tracks COLMAP reads refer to them.
    const colmap::Keypoints& kp = db_->keypoints.at(id);
    ASSERT_EQ(static_cast<size_t>(kp.rows()), image.points2D.size());
    ASSERT_EQ(static_cast<size_t>(kp.rows()), f.keypoints.size());
    for (Eigen::Index r = 0; r < kp.rows(); r += 97) {
      EXPECT_NEAR(kp(r, 0), image.points2D[r].xy.x(), 1e-3);
      EXPECT_NEAR(kp(r, 1), image.points2D[r].xy.y(), 1e-3);
    }
    const colmap::Descriptors& d = db_->descriptors.at(id);
    ASSERT_EQ(d.rows(), kp.rows());
    ASSERT_EQ(d.cols(), 128);
    for (Eigen::Index r = 0; r < d.rows(); r += 53)
      for (int c = 0; c < 128; ++c)
        ASSERT_EQ(d(r, c), std::min(255.0f, std::round(512.0f * f.descriptors(r, c))));
  }
}

TEST_F(RefineDatabase, VerifiedPairsAgreeWithTheTrueCameras) {
  int calibrated = 0, inliers = 0, near_true = 0;
  for (const auto& [ids, g] : db_->two_view_geometries) {
    ASSERT_TRUE(db_->matches.count(ids)) << "a geometry without raw matches";
    if (g.config != static_cast<int>(colmap::TwoViewConfig::kCalibrated)) {
      EXPECT_TRUE(g.inlier_matches.empty());
      continue;
    }
    ++calibrated;
    ASSERT_TRUE(g.F.has_value() && g.E.has_value() && g.cam2_from_cam1.has_value());
    // The inliers fit the stored F within the verification's bound (4 px of Sampson distance), and
    // the true cameras' epipolar geometry: the stored relative pose is the verified one.
    const colmap::Image& i1 = gt_->images.at(ids.first);
    const colmap::Image& i2 = gt_->images.at(ids.second);
    const Eigen::Quaterniond rel =
        i2.cam_from_world.rotation * i1.cam_from_world.rotation.conjugate();
    colmap::Rigid3d true_rel;
    true_rel.rotation = rel.normalized();
    true_rel.translation = i2.cam_from_world.translation - rel * i1.cam_from_world.translation;
    const Eigen::Matrix3d f_true =
        *colmap::CalibratedTwoViewGeometry(gt_->cameras.at(i1.camera_id),
                                           gt_->cameras.at(i2.camera_id), true_rel, {})
             .F;
    const colmap::Keypoints& k1 = db_->keypoints.at(ids.first);
    const colmap::Keypoints& k2 = db_->keypoints.at(ids.second);
    for (const colmap::FeatureMatch& m : g.inlier_matches) {
      const Eigen::Vector3d x1(k1(m.point2D_idx1, 0), k1(m.point2D_idx1, 1), 1);
      const Eigen::Vector3d x2(k2(m.point2D_idx2, 0), k2(m.point2D_idx2, 1), 1);
      auto sampson_px = [&](const Eigen::Matrix3d& f) {
        const Eigen::Vector3d l1 = f * x1, l2 = f.transpose() * x2;
        return std::abs(x2.dot(l1)) /
               std::sqrt(l1.head<2>().squaredNorm() + l2.head<2>().squaredNorm());
      };
      EXPECT_LT(sampson_px(*g.F), 4.0 * (1 + 1e-6));
      near_true += sampson_px(f_true) < 4.0;
      ++inliers;
    }
  }
  std::printf("%d of %d inliers within 4 px of the true epipolar geometry\n", near_true, inliers);
  EXPECT_GE(near_true, 0.95 * inliers);
  EXPECT_GE(calibrated, 7);  // at least the neighbours along the arc
}

TEST_F(RefineDatabase, ColmapsMapperAndTriangulatorCarryOnFromIt) {
  if (!colmap::testing::HaveColmap()) GTEST_SKIP() << "colmap is not on PATH";
  const fs::path db = dir_->path() / "database.db", mapped = dir_->path() / "mapped";
  colmap::WriteDatabase(db.string(), *db_);
  fs::create_directories(mapped);
  std::string log;
  // No feature_extractor, no matcher: the mapper reads our features and verified pairs.
  ASSERT_EQ(colmap::testing::RunColmap("mapper --database_path " + db.string() + " --image_path " +
                                           Images() + " --output_path " + mapped.string(),
                                       &log),
            0)
      << log;
  const colmap::Reconstruction rec = colmap::ReadReconstruction((mapped / "0").string());
  EXPECT_EQ(rec.images.size(), gt_->images.size());
  const testing::PoseErrors e = testing::ComparePoses(rec, *gt_);
  EXPECT_EQ(e.num_images, static_cast<int>(gt_->images.size()));
  std::printf("colmap mapper on our database: %zu of %zu images, rotation error mean %.3f deg\n",
              rec.images.size(), gt_->images.size(), e.mean_rotation_deg);
  EXPECT_LT(e.mean_rotation_deg, 0.5);  // the poses were perturbed by 2 degrees
  // point_triangulator on our refined model and database.
  const fs::path model = dir_->path() / "model", tri = dir_->path() / "triangulated";
  fs::create_directories(tri);
  colmap::WriteReconstruction(model.string(), *refined_, colmap::Format::kBinary);
  ASSERT_EQ(colmap::testing::RunColmap("point_triangulator --database_path " + db.string() +
                                           " --image_path " + Images() + " --input_path " +
                                           model.string() + " --output_path " + tri.string(),
                                       &log),
            0)
      << log;
  EXPECT_GT(colmap::ReadReconstruction(tri.string()).points3D.size(), 300u);
}

}  // namespace
}  // namespace gth::refine
