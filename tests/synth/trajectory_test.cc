// gth-synth's paths: the orbit circles the central objects looking at them, the loop closes, the
// walk comes back to earlier places, every path stays in the courtyard's free ring with even
// steps, and every frame sees textured surfaces (not the sky, not a wall at arm's length).
#include "synth/trajectory.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/geometry.h"
#include "refine/camera_models.h"
#include "synth/render.h"
#include "synth/scene.h"

namespace gth::synth {
namespace {

std::vector<Eigen::Vector3d> Centers(const std::vector<colmap::Rigid3d>& poses) {
  std::vector<Eigen::Vector3d> centers;
  for (const colmap::Rigid3d& p : poses) centers.push_back(refine::CameraCenter(p));
  return centers;
}

std::vector<double> Steps(const std::vector<Eigen::Vector3d>& c) {
  std::vector<double> steps;
  for (size_t i = 1; i < c.size(); ++i) steps.push_back((c[i] - c[i - 1]).head<2>().norm());
  return steps;
}

// Within the free ring, clear of the objects by half a metre.
void ExpectInsideTheFreeRing(const PathStats& stats, const std::string& what) {
  EXPECT_GE(stats.min_radius, Courtyard::kInnerRadius + 0.5) << what;
  EXPECT_LE(stats.max_radius, Courtyard::kOuterRadius - 0.5) << what;
}

TEST(Trajectory, NamesRoundTrip) {
  for (const Trajectory t : {Trajectory::kOrbit, Trajectory::kLoop, Trajectory::kWalk}) {
    EXPECT_EQ(TrajectoryFromName(TrajectoryName(t)), t);
  }
  EXPECT_FALSE(TrajectoryFromName("spiral"));
}

TEST(Trajectory, TheOrbitCirclesTheCentralObjectsLookingAtThem) {
  const std::vector<colmap::Rigid3d> poses = CourtyardTrajectory(Trajectory::kOrbit, 100, 1);
  ASSERT_EQ(poses.size(), 100u);
  for (const colmap::Rigid3d& pose : poses) {
    const Eigen::Vector3d c = refine::CameraCenter(pose);
    EXPECT_NEAR(c.head<2>().norm(), Courtyard::kPathRadius, 1e-9);
    EXPECT_GT(c.z(), 1.9);
    EXPECT_LT(c.z(), 2.7);
    // The aim wanders within a metre of the central objects' middle.
    EXPECT_LT(AngleBetweenDeg(refine::ViewingDirection(pose), Eigen::Vector3d(0, 0, 0.6) - c), 8);
  }
  // One turn, evenly: neighbouring frames 3.6 degrees apart.
  const std::vector<double> steps = Steps(Centers(poses));
  const double expected = 2 * Courtyard::kPathRadius * std::sin(M_PI / 100);
  for (double s : steps) EXPECT_NEAR(s, expected, 1e-9);
}

TEST(Trajectory, TheLoopClosesAndLooksAhead) {
  const std::vector<colmap::Rigid3d> poses = CourtyardTrajectory(Trajectory::kLoop, 200, 4);
  const std::vector<Eigen::Vector3d> c = Centers(poses);
  const std::vector<double> steps = Steps(c);
  const double mean_step = Mean(steps);
  for (double s : steps) EXPECT_NEAR(s, mean_step, 0.02 * mean_step);
  const PathStats stats = SummarizePath(poses);
  ExpectInsideTheFreeRing(stats, "loop");
  EXPECT_GT(stats.revisits, 0);  // the end comes back to the start
  // The last frame is one step from the first, turned as little as between neighbours.
  EXPECT_NEAR((c.back() - c.front()).head<2>().norm(), mean_step, 0.02 * mean_step);
  double max_turn = 0;
  for (size_t i = 1; i < poses.size(); ++i) {
    max_turn = std::max(max_turn, AngleBetweenDeg(refine::ViewingDirection(poses[i]),
                                                  refine::ViewingDirection(poses[i - 1])));
  }
  EXPECT_LE(AngleBetweenDeg(refine::ViewingDirection(poses.back()),
                            refine::ViewingDirection(poses.front())),
            max_turn + 1e-9);
  // Ahead: the horizontal view within 25 degrees of the way to the next frame (15 towards the
  // middle, a few of sway).
  for (size_t i = 0; i + 1 < poses.size(); ++i) {
    Eigen::Vector3d view = refine::ViewingDirection(poses[i]), motion = c[i + 1] - c[i];
    view.z() = motion.z() = 0;
    EXPECT_LT(AngleBetweenDeg(view, motion), 25) << "frame " << i;
  }
  // With the fewest frames too the last is a step from the first.
  const std::vector<Eigen::Vector3d> few = Centers(CourtyardTrajectory(Trajectory::kLoop, 10, 4));
  EXPECT_NEAR((few.back() - few.front()).norm(), Mean(Steps(few)), 0.15 * Mean(Steps(few)));
}

TEST(Trajectory, TheWalkComesBackToEarlierPlacesAndStaysInTheFreeRing) {
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const std::vector<colmap::Rigid3d> poses = CourtyardTrajectory(Trajectory::kWalk, 600, seed);
    const PathStats stats = SummarizePath(poses);
    const std::string what = "walk, seed " + std::to_string(seed);
    ExpectInsideTheFreeRing(stats, what);
    EXPECT_NEAR(stats.length, 120, 1) << what;
    EXPECT_GT(stats.revisits, 10) << what;
    const std::vector<double> steps = Steps(Centers(poses));
    const double mean_step = Mean(steps);
    for (double s : steps) EXPECT_NEAR(s, mean_step, 0.02 * mean_step) << what;
  }
  // Another seed, another walk.
  EXPECT_NE(refine::CameraCenter(CourtyardTrajectory(Trajectory::kWalk, 10, 1)[5]),
            refine::CameraCenter(CourtyardTrajectory(Trajectory::kWalk, 10, 2)[5]));
}

TEST(Trajectory, EveryFrameSeesTexturedSurfaces) {
  const TexturedScene scene = MakeCourtyardScene(1);
  colmap::Camera camera;
  camera.model_id = colmap::CameraModelId::kPinhole;
  camera.width = 52;
  camera.height = 39;
  camera.params = {41.6, 41.6, 26, 19.5};  // gth-synth's default field of view
  for (const Trajectory t : {Trajectory::kOrbit, Trajectory::kLoop, Trajectory::kWalk}) {
    for (const uint64_t seed : {1, 2}) {
      const std::vector<colmap::Rigid3d> poses = CourtyardTrajectory(t, 80, seed);
      double least_surface = 1, nearest = 1e9;
      for (const colmap::Rigid3d& pose : poses) {
        const RenderedView view = Render(scene, camera, pose, true);
        int surface = 0;
        for (float d : view.depth) {
          surface += d > 0;
          if (d > 0) nearest = std::min<double>(nearest, d);
        }
        least_surface = std::min(least_surface, static_cast<double>(surface) / view.depth.size());
      }
      EXPECT_GT(least_surface, 0.7) << TrajectoryName(t) << " seed " << seed;
      EXPECT_GT(nearest, 0.5) << TrajectoryName(t) << " seed " << seed;
    }
  }
}

}  // namespace
}  // namespace gth::synth
