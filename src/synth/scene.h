// Synthetic scenes with known geometry: textured rectangles (a ground, boxes, walls) in world
// coordinates, z up, units of metres. Two scenes are built from them: the small one of the
// refinement tests (a 5 m ground and three boxes) and the courtyard that gth-synth renders long
// sequences of (docs/synth.md). Every texture is procedural, drawn from the scene's seed.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::synth {

// Row-major 8-bit BGR texels (OpenCV's channel order, which the PNG writer takes as is).
struct Texture {
  int width = 0, height = 0;
  std::vector<uint8_t> bgr;
};

// The points origin + a u + b v for a, b in [0, 1]; texture column a * (width - 1), row
// b * (height - 1). Seen from both sides.
struct TexturedRectangle {
  Eigen::Vector3d origin, u, v;
  Eigen::Vector3d normal;  // u x v, normalised
  std::shared_ptr<const Texture> texture;
};

struct TexturedScene {
  std::vector<TexturedRectangle> rectangles;
  std::array<uint8_t, 3> background_bgr = {20, 20, 20};  // where a ray hits nothing
};

// The refinement tests' scene: a textured ground (z = 0, 5 x 5 centred on the origin) and three
// textured boxes on it.
TexturedScene MakeTexturedScene(uint64_t seed);

// The courtyard's plan (metres, centred on the origin): what the scene and the trajectories
// agree on. Objects stand within kInnerRadius of the centre and beyond kOuterRadius of it (up
// to the walls); the ring between is free for the cameras.
struct Courtyard {
  static constexpr double kHalfSize = 12;  // the ground is 24 x 24, walled on its edges
  static constexpr double kWallHeight = 5;
  static constexpr double kInnerRadius = 3.2;
  static constexpr double kOuterRadius = 8.4;
  static constexpr double kPathRadius = 6;  // the middle of the free ring
};
// Ground tiles, walls, and 8 central and 24 outer objects of varied shapes (boxes at random
// orientations, pillars, slabs, stacked boxes), lit by a fixed sun; a sky-coloured background.
TexturedScene MakeCourtyardScene(uint64_t seed);

// Nearest hit of the ray center + t ray, t > 0 (ray need not be unit): the rectangle and its
// (t, a, b); nullptr when the ray hits nothing.
struct RayHit {
  const TexturedRectangle* rectangle = nullptr;
  double t = 0, a = 0, b = 0;
};
RayHit Intersect(const TexturedScene& scene,
                 const Eigen::Vector3d& center,
                 const Eigen::Vector3d& ray);

// The first surface point hit by the ray through `pixel` (COLMAP pixel convention), if any.
bool RayCast(const TexturedScene& scene,
             const colmap::Camera& camera,
             const colmap::Rigid3d& cam_from_world,
             const Eigen::Vector2d& pixel,
             Eigen::Vector3d* point_in_world);

// Distance from `point` to the nearest surface (rectangles' u and v orthogonal, as all here).
double DistanceToSurface(const TexturedScene& scene, const Eigen::Vector3d& point);

// The texture's bilinear colour at (a, b) of `rectangle` (texel centres at integer positions).
std::array<uint8_t, 3> SurfaceColor(const TexturedRectangle& rectangle, double a, double b);

// `count` points spread uniformly over the scene's surface area, with the rectangle each lies on.
struct SurfacePoint {
  Eigen::Vector3d point;
  int rectangle = 0;  // index into scene.rectangles
  double a = 0, b = 0;
};
std::vector<SurfacePoint> SampleSurface(const TexturedScene& scene, int count, uint64_t seed);

}  // namespace gth::synth
