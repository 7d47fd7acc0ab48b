#include "synth/render.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/parallel.h"
#include "refine/camera_models.h"
#include "synth/hit.h"

namespace gth::synth {

namespace {

constexpr int kTile = 16;        // samples a tile side
constexpr int kSupersample = 2;  // rays a pixel side in the image (not the depth)
constexpr double kInf = std::numeric_limits<double>::infinity();

// An axis-aligned box in the camera plane (normalised coordinates); empty by default.
struct Box {
  double x0 = kInf, x1 = -kInf, y0 = kInf, y1 = -kInf;
  void Add(double x, double y) {
    x0 = std::min(x0, x), x1 = std::max(x1, x);
    y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  bool Overlaps(const Box& o) const { return x0 <= o.x1 && o.x0 <= x1 && y0 <= o.y1 && o.y0 <= y1; }
};

// A grid of cols x rows rays through the pixel positions ((c + 0.5) / scale, (r + 0.5) / scale),
// as camera-plane points, and the box of each kTile x kTile tile of them.
struct RayGrid {
  int cols = 0, rows = 0, tile_cols = 0, tile_rows = 0;
  std::vector<Eigen::Vector2d> plane;  // row-major
  std::vector<Box> tiles;              // row-major
  double max_radius2 = 0;              // the largest |plane point|^2
};

RayGrid MakeRayGrid(const colmap::Camera& camera, int cols, int rows, int scale) {
  RayGrid g;
  g.cols = cols, g.rows = rows;
  g.tile_cols = (cols + kTile - 1) / kTile, g.tile_rows = (rows + kTile - 1) / kTile;
  g.plane.resize(static_cast<size_t>(cols) * rows);
  auto pixel = [scale](int i) { return (i + 0.5) / scale; };
  if (refine::GetCameraModelInfo(camera.model_id).extra_idx.empty()) {
    // Undistorted: x depends on the column alone, y on the row alone.
    std::vector<double> xs(cols), ys(rows);
    for (int c = 0; c < cols; ++c) xs[c] = refine::PixelToNormalized(camera, {pixel(c), 0}).x();
    for (int r = 0; r < rows; ++r) ys[r] = refine::PixelToNormalized(camera, {0, pixel(r)}).y();
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) g.plane[static_cast<size_t>(r) * cols + c] = {xs[c], ys[r]};
    }
  } else {
    ParallelFor(rows, 8, [&](int64_t begin, int64_t end) {
      for (int64_t r = begin; r < end; ++r) {
        for (int c = 0; c < cols; ++c) {
          g.plane[r * cols + c] =
              refine::PixelToNormalized(camera, {pixel(c), pixel(static_cast<int>(r))});
        }
      }
    });
  }
  g.tiles.resize(static_cast<size_t>(g.tile_cols) * g.tile_rows);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const Eigen::Vector2d& n = g.plane[static_cast<size_t>(r) * cols + c];
      g.tiles[(r / kTile) * g.tile_cols + c / kTile].Add(n.x(), n.y());
      g.max_radius2 = std::max(g.max_radius2, n.squaredNorm());
    }
  }
  return g;
}

// The camera-plane box of every ray of the grid that can hit `rect`. A hit at depth z lies
// within z * sqrt(1 + max_radius2) of the camera centre, and no nearer than the rectangle's
// plane, so only the part of the rectangle at depth >= z_min = plane distance / that factor
// can be seen: that part, clipped, projects to a bounded convex polygon whose vertices give the
// box. Widened by a relative 1e-9 against rounding.
Box ReachableBox(const TexturedRectangle& rect,
                 const colmap::Rigid3d& cam_from_world,
                 double max_radius2) {
  const std::array<Eigen::Vector3d, 4> corners = {
      cam_from_world * rect.origin, cam_from_world * (rect.origin + rect.u),
      cam_from_world * (rect.origin + rect.u + rect.v), cam_from_world * (rect.origin + rect.v)};
  const Eigen::Vector3d normal = cam_from_world.rotation * rect.normal;
  const double distance = std::abs(normal.dot(corners[0]));
  Box box;
  if (distance < 1e-9) {  // the camera in its plane: no bound worth having
    box.Add(-kInf, -kInf);
    box.Add(kInf, kInf);
    return box;
  }
  const double z_min = distance / std::sqrt(1 + max_radius2) * (1 - 1e-9);
  // Sutherland-Hodgman against z >= z_min.
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d& p = corners[i];
    const Eigen::Vector3d& q = corners[(i + 1) % 4];
    if (p.z() >= z_min) box.Add(p.x() / p.z(), p.y() / p.z());
    if ((p.z() >= z_min) != (q.z() >= z_min)) {
      const Eigen::Vector3d x = p + (z_min - p.z()) / (q.z() - p.z()) * (q - p);
      box.Add(x.x() / z_min, x.y() / z_min);
    }
  }
  if (box.x0 > box.x1) return box;
  const double margin =
      1e-9 *
      (1 + std::max({std::abs(box.x0), std::abs(box.x1), std::abs(box.y0), std::abs(box.y1)}));
  box.x0 -= margin, box.x1 += margin, box.y0 -= margin, box.y1 += margin;
  return box;
}

// Casts every ray of the grid and calls on_ray(sample index, hit) (in parallel, each sample
// once); each ray tests the rectangles that can reach its tile, in scene order.
template <typename OnRay>
void CastGrid(const TexturedScene& scene,
              const RayGrid& grid,
              const colmap::Rigid3d& cam_from_world,
              OnRay on_ray) {
  std::vector<Box> reach(scene.rectangles.size());
  for (size_t i = 0; i < reach.size(); ++i) {
    reach[i] = ReachableBox(scene.rectangles[i], cam_from_world, grid.max_radius2);
  }
  const Eigen::Quaterniond world_from_cam = cam_from_world.rotation.conjugate();
  const Eigen::Vector3d center = refine::CameraCenter(cam_from_world);
  const int64_t num_tiles = static_cast<int64_t>(grid.tiles.size());
  // Small grids run on one thread: waking the others costs more than they save.
  ParallelFor(num_tiles, 64, [&](int64_t begin, int64_t end) {
    std::vector<const TexturedRectangle*> candidates;
    for (int64_t t = begin; t < end; ++t) {
      candidates.clear();
      for (size_t i = 0; i < reach.size(); ++i) {
        if (reach[i].Overlaps(grid.tiles[t])) candidates.push_back(&scene.rectangles[i]);
      }
      const int r0 = static_cast<int>(t / grid.tile_cols) * kTile;
      const int c0 = static_cast<int>(t % grid.tile_cols) * kTile;
      for (int r = r0; r < std::min(r0 + kTile, grid.rows); ++r) {
        for (int c = c0; c < std::min(c0 + kTile, grid.cols); ++c) {
          const size_t s = static_cast<size_t>(r) * grid.cols + c;
          const Eigen::Vector2d& n = grid.plane[s];
          const Eigen::Vector3d ray = world_from_cam * Eigen::Vector3d(n.x(), n.y(), 1);
          RayHit hit;
          hit.t = kInf;
          for (const TexturedRectangle* rect : candidates) {
            internal::HitIfNearer(*rect, center, ray, &hit);
          }
          on_ray(s, hit);
        }
      }
    }
  });
}

}  // namespace

RenderedView Render(const TexturedScene& scene,
                    const colmap::Camera& camera,
                    const colmap::Rigid3d& cam_from_world,
                    bool with_depth) {
  RenderedView view;
  view.width = static_cast<int>(camera.width);
  view.height = static_cast<int>(camera.height);
  GTH_CHECK(view.width > 0 && view.height > 0);
  const int big_cols = view.width * kSupersample, big_rows = view.height * kSupersample;
  std::vector<uint8_t> big(static_cast<size_t>(big_cols) * big_rows * 3);
  CastGrid(scene, MakeRayGrid(camera, big_cols, big_rows, kSupersample), cam_from_world,
           [&](size_t s, const RayHit& hit) {
             uint8_t* out = &big[3 * s];
             if (hit.rectangle) {
               internal::SampleTexture(*hit.rectangle->texture, hit.a, hit.b, out);
             } else {
               std::copy(scene.background_bgr.begin(), scene.background_bgr.end(), out);
             }
           });
  view.bgr.resize(static_cast<size_t>(view.width) * view.height * 3);
  cv::Mat out(view.height, view.width, CV_8UC3, view.bgr.data());
  cv::resize(cv::Mat(big_rows, big_cols, CV_8UC3, big.data()), out, out.size(), 0, 0,
             cv::INTER_AREA);
  GTH_CHECK(out.data == view.bgr.data());  // resized in place, not reallocated
  if (with_depth) {
    view.depth.resize(static_cast<size_t>(view.width) * view.height);
    // A ray in camera coordinates is (x, y, 1), so its parameter t is the hit's depth.
    CastGrid(scene, MakeRayGrid(camera, view.width, view.height, 1), cam_from_world,
             [&](size_t s, const RayHit& hit) {
               view.depth[s] = hit.rectangle ? static_cast<float>(hit.t) : 0.0f;
             });
  }
  return view;
}

void WritePng(const RenderedView& view, const std::string& path) {
  const cv::Mat mat(view.height, view.width, CV_8UC3, const_cast<uint8_t*>(view.bgr.data()));
  GTH_USER_CHECK(cv::imwrite(path, mat)) << path << ": cannot write the image";
}

void RenderTexturedScene(const TexturedScene& scene,
                         const colmap::Reconstruction& rec,
                         const std::string& dir) {
  std::filesystem::create_directories(dir);
  for (const auto& [id, image] : rec.images) {
    const RenderedView view =
        Render(scene, rec.cameras.at(image.camera_id), image.cam_from_world, false);
    WritePng(view, (std::filesystem::path(dir) / image.name).string());
  }
}

}  // namespace gth::synth
