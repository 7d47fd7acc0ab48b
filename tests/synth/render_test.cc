// The renderer against the brute-force ray cast: its culling loses no hit (every pixel's depth is
// the nearest hit of all rectangles, bit for bit, through pinhole and distorted cameras), the
// depth back-projects onto the surfaces, and the output does not depend on the thread count.
#include "synth/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/parallel.h"
#include "refine/camera_models.h"
#include "synth/scene.h"
#include "synth/trajectory.h"

namespace gth::synth {
namespace {

colmap::Camera MakeCamera(colmap::CameraModelId model, int width, int height, double focal) {
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model_id = model;
  camera.width = width;
  camera.height = height;
  if (model == colmap::CameraModelId::kSimpleRadial) {
    camera.params = {focal, width / 2.0, height / 2.0, -0.12};
  } else {
    camera.params = {focal, focal, width / 2.0, height / 2.0};
  }
  return camera;
}

// Every pixel centre's depth equals the brute-force ray cast's, and it hits nothing exactly where
// the ray cast hits nothing. Returns the fraction of pixels that hit a surface.
double ExpectDepthEqualsRayCast(const TexturedScene& scene,
                                const colmap::Camera& camera,
                                const colmap::Rigid3d& pose) {
  const RenderedView view = Render(scene, camera, pose, true);
  int hits = 0, mismatches = 0;
  const Eigen::Vector3d center = refine::CameraCenter(pose);
  for (int r = 0; r < view.height; ++r) {
    for (int c = 0; c < view.width; ++c) {
      const Eigen::Vector2d n = refine::PixelToNormalized(camera, {c + 0.5, r + 0.5});
      const Eigen::Vector3d ray = pose.rotation.conjugate() * Eigen::Vector3d(n.x(), n.y(), 1);
      const RayHit hit = Intersect(scene, center, ray);
      const float expected = hit.rectangle ? static_cast<float>(hit.t) : 0.0f;
      const float got = view.depth[static_cast<size_t>(r) * view.width + c];
      mismatches += got != expected;
      hits += hit.rectangle != nullptr;
    }
  }
  EXPECT_EQ(mismatches, 0);
  return static_cast<double>(hits) / (view.width * view.height);
}

class CourtyardTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { scene_ = new TexturedScene(MakeCourtyardScene(1)); }
  static void TearDownTestSuite() { delete scene_; }
  static TexturedScene* scene_;
};
TexturedScene* CourtyardTest::scene_ = nullptr;

TEST(Render, TheTestSceneEqualsTheRayCastThroughPinholeAndDistortedCameras) {
  const TexturedScene scene = MakeTexturedScene(3);
  RingOptions ring;
  ring.num_images = 4;
  for (const colmap::CameraModelId model :
       {colmap::CameraModelId::kPinhole, colmap::CameraModelId::kSimpleRadial}) {
    const colmap::Camera camera = MakeCamera(model, 80, 60, 52);
    for (const colmap::Rigid3d& pose : RingPoses(ring)) {
      EXPECT_GT(ExpectDepthEqualsRayCast(scene, camera, pose), 0.5);
    }
  }
}

TEST_F(CourtyardTest, EqualsTheRayCastAlongEveryPath) {
  const colmap::Camera camera = MakeCamera(colmap::CameraModelId::kPinhole, 64, 48, 51.2);
  for (const Trajectory t : {Trajectory::kOrbit, Trajectory::kLoop, Trajectory::kWalk}) {
    for (const colmap::Rigid3d& pose : CourtyardTrajectory(t, 5, 1)) {
      // Under the sky's strip the view is all surface.
      EXPECT_GT(ExpectDepthEqualsRayCast(*scene_, camera, pose), 0.6) << TrajectoryName(t);
    }
  }
  // A camera above the courtyard looking down on it, and one standing on a box's top face,
  // looking down (a plane through the camera, and rectangles reaching behind it).
  const Eigen::Vector3d above(0, 0, 15);
  EXPECT_GT(ExpectDepthEqualsRayCast(*scene_, camera, LookAt(above, Eigen::Vector3d(0.1, 0, 0))),
            0.99);
  const RayHit top = Intersect(*scene_, above, Eigen::Vector3d(0, 0, -1));
  ASSERT_NE(top.rectangle, nullptr);
  const Eigen::Vector3d on_top(0, 0, above.z() - top.t);
  ExpectDepthEqualsRayCast(*scene_, camera, LookAt(on_top, on_top + Eigen::Vector3d(0.3, 0, -1)));
}

TEST_F(CourtyardTest, DepthBackProjectsOntoTheSurfaces) {
  const colmap::Camera camera = MakeCamera(colmap::CameraModelId::kPinhole, 96, 72, 76.8);
  double worst = 0;
  for (const colmap::Rigid3d& pose : CourtyardTrajectory(Trajectory::kWalk, 3, 2)) {
    const RenderedView view = Render(*scene_, camera, pose, true);
    const colmap::Rigid3d world_from_cam = pose.Inverse();
    for (int r = 0; r < view.height; ++r) {
      for (int c = 0; c < view.width; ++c) {
        const float d = view.depth[static_cast<size_t>(r) * view.width + c];
        if (d == 0) continue;
        const Eigen::Vector2d n = refine::PixelToNormalized(camera, {c + 0.5, r + 0.5});
        const Eigen::Vector3d x = world_from_cam * (d * Eigen::Vector3d(n.x(), n.y(), 1));
        worst = std::max(worst, DistanceToSurface(*scene_, x) / d);
      }
    }
  }
  // float32 depth: a relative 6e-8.
  EXPECT_LT(worst, 1e-6);
}

TEST_F(CourtyardTest, TheSameBytesWithOneThreadOrTwo) {
  const colmap::Camera camera = MakeCamera(colmap::CameraModelId::kPinhole, 80, 60, 64);
  const colmap::Rigid3d pose = CourtyardTrajectory(Trajectory::kLoop, 10, 1)[3];
  SetNumThreads(1);
  const RenderedView one = Render(*scene_, camera, pose, true);
  SetNumThreads(2);
  const RenderedView two = Render(*scene_, camera, pose, true);
  EXPECT_EQ(one.bgr, two.bgr);
  EXPECT_EQ(one.depth, two.depth);
}

TEST_F(CourtyardTest, HasGroundWallsAndThirtyTwoObjects) {
  // 64 ground tiles, 32 wall panels, 32 objects of 5 faces (10 for stacked boxes).
  EXPECT_GE(scene_->rectangles.size(), 64u + 32 + 32 * 5);
  double area = 0;
  for (const TexturedRectangle& r : scene_->rectangles) area += r.u.cross(r.v).norm();
  const double ground = 4 * Courtyard::kHalfSize * Courtyard::kHalfSize;
  const double walls = 8 * Courtyard::kHalfSize * Courtyard::kWallHeight;
  EXPECT_GT(area, ground + walls + 30);  // the objects' faces
  // Sampled surface points lie on their rectangles.
  for (const SurfacePoint& p : SampleSurface(*scene_, 200, 3)) {
    const TexturedRectangle& r = scene_->rectangles.at(p.rectangle);
    EXPECT_LT((r.origin + p.a * r.u + p.b * r.v - p.point).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace gth::synth
