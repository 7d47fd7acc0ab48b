#include "refine/guided_matching.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/parallel.h"
#include "core/stats.h"
#include "refine/camera_models.h"

namespace gth::refine {

namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

// One image as the search needs it: pose, undistorted normalised keypoints in a grid, the depth
// range of the scene in its camera.
struct View {
  Eigen::Matrix3d rotation;
  Vec3 translation, center;
  double focal = 1;
  std::vector<Vec2> points;  // normalised keypoints
  Vec2 lo, hi;               // bounding box of `points`
  double cell = 1;           // grid cell size (normalised units)
  int cols = 0, rows = 0;
  std::vector<std::vector<uint32_t>> grid;  // keypoint indices per cell, row-major
  double min_depth = 0, max_depth = 0;      // 0, 0: no point in front
  const ImageFeatures* features = nullptr;

  int CellOf(const Vec2& p, int* cx, int* cy) const {
    *cx = static_cast<int>(std::floor((p.x() - lo.x()) / cell));
    *cy = static_cast<int>(std::floor((p.y() - lo.y()) / cell));
    return *cy * cols + *cx;
  }
};

View MakeView(const GuidedMatchingOptions& options, const colmap::Reconstruction& rec,
              image_t id, const ImageFeatures& f) {
  const colmap::Image& image = rec.images.at(id);
  const colmap::Camera& camera = rec.cameras.at(image.camera_id);
  View v;
  v.rotation = image.cam_from_world.rotation.normalized().toRotationMatrix();
  v.translation = image.cam_from_world.translation;
  v.center = CameraCenter(image.cam_from_world);
  v.focal = MeanFocalLength(camera);
  v.features = &f;
  v.points.reserve(f.keypoints.size());
  v.lo = Vec2::Constant(std::numeric_limits<double>::max());
  v.hi = -v.lo;
  for (const Vec2& kp : f.keypoints) {
    v.points.push_back(PixelToNormalized(camera, kp));
    v.lo = v.lo.cwiseMin(v.points.back());
    v.hi = v.hi.cwiseMax(v.points.back());
  }
  // Cells as wide as the band, so that the 3 x 3 cells around a point on the line cover it.
  v.cell = options.max_epipolar_px / v.focal;
  if (!v.points.empty()) {
    v.cols = static_cast<int>((v.hi.x() - v.lo.x()) / v.cell) + 1;
    v.rows = static_cast<int>((v.hi.y() - v.lo.y()) / v.cell) + 1;
    v.grid.resize(static_cast<size_t>(v.cols) * v.rows);
    int cx, cy;
    for (size_t i = 0; i < v.points.size(); ++i) {
      v.grid[v.CellOf(v.points[i], &cx, &cy)].push_back(static_cast<uint32_t>(i));
    }
  }
  // Depths of the points this image observes (all points when it observes none).
  std::vector<double> depths;
  auto add = [&](const Vec3& xyz) {
    const double z = (v.rotation * xyz + v.translation).z();
    if (z > 0) depths.push_back(z);
  };
  for (const colmap::Point2D& p : image.points2D) {
    if (p.point3D_id != colmap::kInvalidPoint3DId && rec.points3D.count(p.point3D_id)) {
      add(rec.points3D.at(p.point3D_id).xyz);
    }
  }
  if (depths.empty()) {
    for (const auto& [pid, point] : rec.points3D) add(point.xyz);
  }
  if (!depths.empty()) {
    const auto [mn, mx] = std::minmax_element(depths.begin(), depths.end());
    v.min_depth = *mn / options.depth_margin;
    v.max_depth = *mx * options.depth_margin;
  }
  return v;
}

// Clips the segment p0-p1 to the box [lo, hi] (Liang-Barsky); false when nothing is left.
bool ClipSegment(const Vec2& lo, const Vec2& hi, Vec2* p0, Vec2* p1) {
  const Vec2 d = *p1 - *p0;
  double t0 = 0, t1 = 1;
  for (int axis = 0; axis < 2; ++axis) {
    for (const auto& [q, p] : {std::pair<double, double>{(*p0)[axis] - lo[axis], -d[axis]},
                               std::pair<double, double>{hi[axis] - (*p0)[axis], d[axis]}}) {
      if (p == 0) {
        if (q < 0) return false;
        continue;
      }
      const double r = q / p;
      if (p < 0) {
        t0 = std::max(t0, r);
      } else {
        t1 = std::min(t1, r);
      }
    }
  }
  if (t0 > t1) return false;
  const Vec2 start = *p0 + t0 * d;
  *p1 = *p0 + t1 * d;
  *p0 = start;
  return true;
}

double SegmentDistance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).norm();
}

// For every keypoint of `from`, the keypoint of `to` that passes the ratio test inside its
// window (-1: none).
std::vector<int> SearchWindows(const GuidedMatchingOptions& options, const View& from,
                               const View& to) {
  std::vector<int> best(from.points.size(), -1);
  if (to.points.empty() || from.max_depth <= 0) return best;
  // Camera `to` sees X(d) = C_from + d R_from^T (u, v, 1) at A + d B.
  const Vec3 a = to.rotation * from.center + to.translation;
  const Eigen::Matrix3d r = to.rotation * from.rotation.transpose();
  const double band = options.max_epipolar_px / to.focal;
  const double ratio2 = options.max_ratio * options.max_ratio;
  std::vector<uint32_t> stamp(to.points.size(), std::numeric_limits<uint32_t>::max());
  for (size_t i = 0; i < from.points.size(); ++i) {
    const Vec3 b = r * Vec3(from.points[i].x(), from.points[i].y(), 1);
    double d0 = from.min_depth, d1 = from.max_depth;
    // In front of `to`: a.z + d b.z > eps.
    constexpr double kEps = 1e-6;
    if (b.z() > 0) {
      d0 = std::max(d0, (kEps - a.z()) / b.z());
    } else if (b.z() < 0) {
      d1 = std::min(d1, (kEps - a.z()) / b.z());
    } else if (a.z() <= kEps) {
      continue;
    }
    if (!(d0 < d1)) continue;
    const Vec3 q0 = a + d0 * b, q1 = a + d1 * b;
    Vec2 p0 = q0.head<2>() / q0.z(), p1 = q1.head<2>() / q1.z();
    if (!ClipSegment(to.lo - Vec2::Constant(band), to.hi + Vec2::Constant(band), &p0, &p1)) {
      continue;
    }
    const int steps = static_cast<int>((p1 - p0).norm() / to.cell) + 1;
    double best1 = std::numeric_limits<double>::max(), best2 = best1;
    int best_index = -1;
    const auto query = from.features->descriptors.row(static_cast<Eigen::Index>(i));
    for (int s = 0; s <= steps; ++s) {
      const Vec2 p = p0 + (p1 - p0) * (static_cast<double>(s) / steps);
      int cx, cy;
      to.CellOf(p, &cx, &cy);
      for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, to.rows - 1); ++y) {
        for (int x = std::max(cx - 1, 0); x <= std::min(cx + 1, to.cols - 1); ++x) {
          for (uint32_t k : to.grid[static_cast<size_t>(y) * to.cols + x]) {
            if (stamp[k] == i) continue;
            stamp[k] = static_cast<uint32_t>(i);
            if (SegmentDistance(to.points[k], p0, p1) > band) continue;
            const double dist =
                (query - to.features->descriptors.row(static_cast<Eigen::Index>(k)))
                    .squaredNorm();
            if (dist < best1) {
              best2 = best1;
              best1 = dist;
              best_index = static_cast<int>(k);
            } else if (dist < best2) {
              best2 = dist;
            }
          }
        }
      }
    }
    if (best_index >= 0 && best1 <= ratio2 * best2) best[i] = best_index;
  }
  return best;
}

// The point-transfer check (GuidedMatchingOptions::transfer_*): drops the matches that
// contradict a 3D point; false when the pair as a whole does.
bool TransferCheck(const GuidedMatchingOptions& options,
                   const colmap::Reconstruction& rec,
                   const ImagePair& pair,
                   std::vector<FeatureMatch>* matches) {
  const colmap::Image& image1 = rec.images.at(pair.image_id1);
  const colmap::Image& image2 = rec.images.at(pair.image_id2);
  const colmap::Camera& camera1 = rec.cameras.at(image1.camera_id);
  const colmap::Camera& camera2 = rec.cameras.at(image2.camera_id);
  // -1: no point to check against, 0: contradicts, 1: lands.
  auto lands = [&](const colmap::Image& from, uint32_t index, const colmap::Image& to,
                   const colmap::Camera& to_camera, uint32_t to_index) {
    if (index >= from.points2D.size() || to_index >= to.points2D.size()) return -1;
    const auto point = rec.points3D.find(from.points2D[index].point3D_id);
    if (point == rec.points3D.end()) return -1;
    Vec2 pixel;
    if (!ProjectPoint(to_camera, to.cam_from_world, point->second.xyz, &pixel)) return 0;
    return (pixel - to.points2D[to_index].xy).norm() <= options.transfer_max_px ? 1 : 0;
  };
  std::vector<FeatureMatch> kept;
  int checked = 0, landed = 0;
  for (const FeatureMatch& m : *matches) {
    const int a = lands(image1, m.idx1, image2, camera2, m.idx2);
    const int b = lands(image2, m.idx2, image1, camera1, m.idx1);
    if (a < 0 && b < 0) {
      kept.push_back(m);
      continue;
    }
    ++checked;
    if (a == 1 || b == 1) {
      ++landed;
      kept.push_back(m);
    }
  }
  if (checked < options.transfer_min_checked || landed < options.transfer_min_ratio * checked) {
    return false;
  }
  *matches = std::move(kept);
  return true;
}

}  // namespace

std::vector<VerifiedPair> GuidedMatches(const GuidedMatchingOptions& options,
                                        int min_num_matches,
                                        const colmap::Reconstruction& rec,
                                        const FeatureMap& features,
                                        const std::vector<ImagePair>& pairs) {
  options.Check();
  std::map<image_t, View> views;
  for (const ImagePair& p : pairs) {
    for (image_t id : {p.image_id1, p.image_id2}) {
      if (!views.count(id) && features.count(id)) {
        views.emplace(id, MakeView(options, rec, id, features.at(id)));
      }
    }
  }
  std::vector<VerifiedPair> out(pairs.size());
  ParallelFor(static_cast<int64_t>(pairs.size()), 1, [&](int64_t begin, int64_t end) {
    for (int64_t n = begin; n < end; ++n) {
      VerifiedPair& v = out[n];
      v.pair = pairs[n];
      auto i1 = views.find(v.pair.image_id1), i2 = views.find(v.pair.image_id2);
      if (i1 == views.end() || i2 == views.end()) continue;
      const View& a = i1->second;
      const View& b = i2->second;
      const std::vector<int> forward = SearchWindows(options, a, b);
      const std::vector<int> backward = SearchWindows(options, b, a);
      for (size_t k = 0; k < forward.size(); ++k) {
        if (forward[k] >= 0 && backward[forward[k]] == static_cast<int>(k)) {
          v.inliers.push_back({static_cast<uint32_t>(k), static_cast<uint32_t>(forward[k])});
        }
      }
      v.num_matches = static_cast<int>(v.inliers.size());
      if (!TransferCheck(options, rec, v.pair, &v.inliers)) v.inliers.clear();
      if (static_cast<int>(v.inliers.size()) < std::max(min_num_matches, 1)) {
        v.inliers.clear();
        continue;
      }
      v.method = VerificationMethod::kGuided;
      v.has_relative_pose = true;
      v.relative_rotation = b.rotation * a.rotation.transpose();
      const Vec3 t = b.translation - v.relative_rotation * a.translation;
      v.relative_translation = t.norm() > 0 ? Vec3(t.normalized()) : t;
    }
  });
  return out;
}

}  // namespace gth::refine
