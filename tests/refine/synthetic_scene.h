// Synthetic scenes with known geometry for the refinement tests: cameras on a ring (or a
// trajectory) looking at the origin, either exact projected points or textured boxes rendered
// with OpenCV; pose perturbation; and a private Sim(3) alignment for measuring pose errors.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::refine::testing {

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
  uint64_t seed = 1;
  int width = 640;
  int height_px = 480;
  double focal = 420;          // 74 degrees horizontal field of view at 640 px
  bool shared_camera = false;  // one camera for all images, else one per image
  colmap::CameraModelId model = colmap::CameraModelId::kPinhole;
};

// Cameras and images (named img_000.png, ...; ids 1..n), no points.
colmap::Reconstruction MakeRing(const RingOptions& options);

// Adds `num_points` points uniformly in the box [-extent, extent]^2 x [0, 2 extent] with an
// observation in every image that sees them (inside the image, in front); observations get
// Gaussian pixel noise of `noise_px`. Points seen by fewer than 2 images are dropped.
void AddProjectedPoints(
    int num_points, double extent, double noise_px, uint64_t seed, colmap::Reconstruction* rec);

// A textured ground plane (z = 0, 5 x 5 centred on the origin) and three textured boxes on it.
struct TexturedRectangle {
  Eigen::Vector3d origin, u, v;  // the points origin + a u + b v, a, b in [0, 1]
  Eigen::Vector3d normal;
  std::shared_ptr<void> texture;  // cv::Mat (kept opaque here)
};
struct TexturedScene {
  std::vector<TexturedRectangle> rectangles;
};
TexturedScene MakeTexturedScene(uint64_t seed);

// The first surface point hit by the ray through `pixel` (COLMAP pixel convention), if any.
bool RayCast(const TexturedScene& scene,
             const colmap::Camera& camera,
             const colmap::Rigid3d& cam_from_world,
             const Eigen::Vector2d& pixel,
             Eigen::Vector3d* point_in_world);

// Renders the images of `rec` (at their camera size) into `dir` as PNG, ray-casting every pixel
// (2x2 supersampled) with depth ordering.
void RenderTexturedScene(const TexturedScene& scene,
                         const colmap::Reconstruction& rec,
                         const std::string& dir);

// Median over cameras of the distance to the nearest other camera (centres at the same point
// excluded when possible).
double MedianBaseline(const colmap::Reconstruction& rec);
// RMS distance of the camera centres from their centroid.
double SceneScale(const colmap::Reconstruction& rec);

// Rotates every camera by exactly `rotation_deg` about a random axis and moves its centre by
// exactly `translation` in a random direction (cam_from_world updated accordingly).
void PerturbPoses(double rotation_deg,
                  double translation,
                  uint64_t seed,
                  colmap::Reconstruction* rec);

// The real scenes with ground truth: $GTH_SHARED_DATA, else ../shared/data beside the sources.
std::string SharedDataDir();
// The words of environment variable `name` (whitespace-separated), or of `fallback` when unset.
std::vector<std::string> EnvWords(const char* name, const char* fallback);

struct PoseErrors {
  int num_images = 0;  // matched by name
  double scale = 1;    // of the fitted Sim(3) est -> gt
  double max_rotation_deg = 0, mean_rotation_deg = 0;
  double max_position = 0, mean_position = 0;  // gt units
  double ate_rmse = 0;
  struct PerImage {
    std::string name;
    double rotation_deg = 0, position = 0;
    double rotation_aligned_deg = 0;  // after the best rotation of the orientations alone
  };
  double mean_rotation_aligned_deg = 0, max_rotation_aligned_deg = 0;
  double mean_relative_rotation_deg = 0;  // over all pairs: gauge-free
  std::vector<PerImage> per_image;
};
// Umeyama Sim(3) of the camera centres est -> gt (images matched by name), then per-image
// rotation and centre errors in gt's frame and units.
// `align_on`: the names whose centres fit the Sim(3) and whose orientations fit the rotation of
// `rotation_aligned_deg` (empty: all).
PoseErrors ComparePoses(const colmap::Reconstruction& est,
                        const colmap::Reconstruction& gt,
                        const std::set<std::string>& align_on = {});

}  // namespace gth::refine::testing
