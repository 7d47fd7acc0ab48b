// Camera paths with known poses (cam_from_world, COLMAP's convention; world z up): the
// refinement tests' rings and arcs, and gth-synth's three paths through the courtyard of
// synth/scene.h (docs/synth.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::synth {

// A camera at `center` looking at `target`, its image x axis horizontal.
colmap::Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target);

struct RingOptions {
  int num_images = 16;
  double radius = 3.2;   // ring radius (world units)
  double height = 2.2;   // camera height above the ground plane z = 0
  double arc_deg = 360;  // < 360: cameras on an arc (a trajectory) instead of a full ring
  Eigen::Vector3d target = Eigen::Vector3d(0, 0, 0.4);
  // Each camera looks at target + a random offset of up to this size, and sits up to
  // height_jitter above or below `height`. With all optical axes through one point the focal
  // length is not observable (a critical configuration for self-calibration), so tests that
  // refine intrinsics need the jitter.
  double target_jitter = 0.6;
  double height_jitter = 0.3;
  // The jitter drawn for each camera on its own (false), or a smooth random function of the
  // angle along the ring (true: a video-like orbit).
  bool smooth_jitter = false;
  uint64_t seed = 1;
  int width = 640;
  int height_px = 480;
  double focal = 420;          // 74 degrees horizontal field of view at 640 px
  bool shared_camera = false;  // one camera for all images, else one per image
  colmap::CameraModelId model = colmap::CameraModelId::kPinhole;
};

// The cameras' poses, in ring order (the camera fields of `options` are not used).
std::vector<colmap::Rigid3d> RingPoses(const RingOptions& options);
// Cameras and images (named img_000.png, ...; ids 1..n), no points.
colmap::Reconstruction MakeRing(const RingOptions& options);

// gth-synth's paths through the courtyard (synth::Courtyard), each a fixed shape that
// `num_frames` samples evenly (so N sets the spacing, not the extent):
//  orbit: one turn of a ring of radius kPathRadius at about 2.3 m, looking at the central
//         objects, with smoothly varying height and aim;
//  loop:  a forward walk at eye height (1.6 m) once around a rounded square in the free ring,
//         back to its start (the frame after the last would be the first);
//  walk:  a forward walk of 120 m that wanders along the free ring, turning back now and then
//         (every 15 to 35 m), so that it passes the same places again, both ways.
// Deterministic from `seed`.
enum class Trajectory { kOrbit, kLoop, kWalk };
const char* TrajectoryName(Trajectory trajectory);
std::optional<Trajectory> TrajectoryFromName(const std::string& name);
std::vector<colmap::Rigid3d> CourtyardTrajectory(Trajectory trajectory,
                                                 int num_frames,
                                                 uint64_t seed);

// What a sequence of poses covers.
struct PathStats {
  double length = 0;                      // along the camera centres, metres
  double closure = 0;                     // distance from the last centre to the first
  double min_radius = 0, max_radius = 0;  // of the centres from the vertical axis x = y = 0
  // Frames whose camera comes back to an earlier frame's: centres within kRevisitDistance and
  // viewing directions within kRevisitAngleDeg, at least kRevisitSeparation further along the
  // path.
  int revisits = 0;
  static constexpr double kRevisitDistance = 0.75, kRevisitAngleDeg = 30, kRevisitSeparation = 10;
};
PathStats SummarizePath(const std::vector<colmap::Rigid3d>& poses);

}  // namespace gth::synth
