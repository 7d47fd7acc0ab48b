#include "refine/triangulation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/parallel.h"
#include "core/stats.h"
#include "refine/camera_models.h"

namespace gth::refine {

namespace {

struct Observation {
  image_t image_id;
  uint32_t point2D_idx;
  const colmap::Camera* camera;
  const colmap::Rigid3d* pose;
  Eigen::Vector2d pixel;
  Eigen::Vector2d normalized;
  Eigen::Vector3d center;
};

// Reprojection error in pixels (infinite behind the camera).
double ReprojectionError(const Observation& obs, const Eigen::Vector3d& point) {
  Eigen::Vector2d projected;
  if (!ProjectPoint(*obs.camera, *obs.pose, point, &projected)) {
    return std::numeric_limits<double>::infinity();
  }
  return (projected - obs.pixel).norm();
}

bool Solve(const std::vector<Observation>& obs,
           const std::vector<char>& use,
           Eigen::Vector3d* point) {
  std::vector<Eigen::Matrix<double, 3, 4>> poses;
  std::vector<Eigen::Vector2d> points;
  for (size_t i = 0; i < obs.size(); ++i) {
    if (!use[i]) continue;
    poses.push_back(obs[i].pose->ToMatrix());
    points.push_back(obs[i].normalized);
  }
  return TriangulateDlt(poses, points, point);
}

double MaxRayAngleDeg(const std::vector<Observation>& obs,
                      const std::vector<char>& use,
                      const Eigen::Vector3d& point) {
  double best_cos = 1;
  for (size_t i = 0; i < obs.size(); ++i) {
    if (!use[i]) continue;
    const Eigen::Vector3d ri = (point - obs[i].center).normalized();
    for (size_t j = i + 1; j < obs.size(); ++j) {
      if (!use[j]) continue;
      const Eigen::Vector3d rj = (point - obs[j].center).normalized();
      best_cos = std::min(best_cos, ri.dot(rj));
    }
  }
  return std::acos(std::clamp(best_cos, -1.0, 1.0)) * 180.0 / M_PI;
}

// A track's observations, those in `ignore_images` left out.
std::vector<Observation> TrackObservations(const Track& track,
                                           const colmap::Reconstruction& rec,
                                           const std::set<image_t>& ignore_images) {
  std::vector<Observation> obs;
  for (const colmap::TrackElement& el : track.elements) {
    if (ignore_images.count(el.image_id)) continue;
    auto image = rec.images.find(el.image_id);
    GTH_CHECK(image != rec.images.end()) << "track refers to unknown image " << el.image_id;
    GTH_CHECK_LT(el.point2D_idx, image->second.points2D.size());
    const colmap::Camera& camera = rec.cameras.at(image->second.camera_id);
    Observation o;
    o.image_id = el.image_id;
    o.point2D_idx = el.point2D_idx;
    o.camera = &camera;
    o.pose = &image->second.cam_from_world;
    o.pixel = image->second.points2D[el.point2D_idx].xy;
    o.normalized = PixelToNormalized(camera, o.pixel);
    o.center = CameraCenter(image->second.cam_from_world);
    obs.push_back(o);
  }
  return obs;
}

// Some observation disagrees with the all-view solution: the outlier has pulled it, so look for
// the two-view solution that most observations agree with (at most ~45 pairs). When one has the
// support of two, *point and *errors become its.
void BestTwoViewPoint(const std::vector<Observation>& obs,
                      double threshold,
                      Eigen::Vector3d* point,
                      std::vector<double>* errors) {
  const size_t n = obs.size();
  const size_t stride = std::max<size_t>(1, n / 10);
  int best_support = -1;
  double best_sum = 0;
  for (size_t i = 0; i < n; i += stride) {
    for (size_t j = i + 1; j < n; j += stride) {
      std::vector<char> two(n, 0);
      two[i] = two[j] = 1;
      Eigen::Vector3d candidate;
      if (!Solve(obs, two, &candidate)) continue;
      int support = 0;
      double sum = 0;
      for (size_t k = 0; k < n; ++k) {
        const double e = ReprojectionError(obs[k], candidate);
        if (e <= threshold) {
          ++support;
          sum += e;
        }
      }
      if (support > best_support || (support == best_support && sum < best_sum)) {
        best_support = support;
        best_sum = sum;
        *point = candidate;
      }
    }
  }
  if (best_support >= 2) {
    for (size_t k = 0; k < n; ++k) (*errors)[k] = ReprojectionError(obs[k], *point);
  }
}

// The observations within `threshold`, solved again on them until the set is stable (three
// times at most); false when too few remain or the set does not settle.
bool SolveOnInliers(const std::vector<Observation>& obs,
                    double threshold,
                    int min_track_length,
                    Eigen::Vector3d* point,
                    std::vector<double>* errors,
                    std::vector<char>* use) {
  for (int iter = 0; iter < 3; ++iter) {
    int count = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      (*use)[i] = (*errors)[i] <= threshold;
      count += (*use)[i];
    }
    if (count < std::max(2, min_track_length)) return false;
    if (!Solve(obs, *use, point)) return false;
    bool changed = false;
    for (size_t i = 0; i < obs.size(); ++i) {
      (*errors)[i] = ReprojectionError(obs[i], *point);
      if (((*errors)[i] <= threshold) != static_cast<bool>((*use)[i])) changed = true;
    }
    if (!changed) return true;
  }
  return false;
}

// One track's point from its first solution and errors.
enum Outcome : char { kNone, kAngle, kError, kOk };
struct TrackPoint {
  Outcome outcome = kNone;
  std::vector<char> kept;  // the observations it keeps
  Eigen::Vector3d point;
  double mean_error = 0;
};

TrackPoint RobustPoint(const TriangulationOptions& options,
                       const std::vector<Observation>& obs,
                       const Eigen::Vector3d& first,
                       const std::vector<double>& first_errors,
                       double threshold) {
  TrackPoint r;
  if (obs.empty() || first_errors.empty()) {
    r.outcome = obs.size() >= 2 ? kError : kNone;
    return r;
  }
  std::vector<char> use(obs.size());
  Eigen::Vector3d point = first;
  std::vector<double> errors = first_errors;
  if (*std::max_element(errors.begin(), errors.end()) > threshold && obs.size() > 2)
    BestTwoViewPoint(obs, threshold, &point, &errors);
  if (!SolveOnInliers(obs, threshold, options.min_track_length, &point, &errors, &use)) {
    r.outcome = kError;
    return r;
  }
  if (MaxRayAngleDeg(obs, use, point) < options.min_angle_deg) {
    r.outcome = kAngle;
    return r;
  }
  double sum = 0;
  int count = 0;
  for (size_t i = 0; i < obs.size(); ++i) {
    if (use[i]) {
      sum += errors[i];
      ++count;
    }
  }
  r.outcome = kOk;
  r.kept = use;
  r.point = point;
  r.mean_error = sum / count;
  return r;
}

// The points into *rec (serially: ids follow the track order), coloured from `colors` when given.
void WritePoints(const std::vector<std::vector<Observation>>& observations,
                 const std::vector<TrackPoint>& points,
                 const FeatureMap* colors,
                 colmap::Reconstruction* rec,
                 TriangulationStats* stats) {
  rec->points3D.clear();
  for (auto& [image_id, image] : rec->images) {
    for (colmap::Point2D& p : image.points2D) p.point3D_id = colmap::kInvalidPoint3DId;
  }
  colmap::point3D_t next_id = 1;
  for (size_t t = 0; t < points.size(); ++t) {
    const TrackPoint& r = points[t];
    if (r.outcome == kAngle) ++stats->num_rejected_angle;
    if (r.outcome == kError) ++stats->num_rejected_error;
    if (r.outcome != kOk) continue;
    colmap::Point3D point;
    point.xyz = r.point;
    point.error = r.mean_error;
    Eigen::Vector3d color_sum = Eigen::Vector3d::Zero();
    int color_count = 0;
    for (size_t i = 0; i < observations[t].size(); ++i) {
      if (!r.kept[i]) continue;
      const Observation& o = observations[t][i];
      point.track.push_back({o.image_id, o.point2D_idx});
      rec->images.at(o.image_id).points2D[o.point2D_idx].point3D_id = next_id;
      if (colors) {
        auto f = colors->find(o.image_id);
        if (f != colors->end() && o.point2D_idx < f->second.colors.size()) {
          color_sum += f->second.colors[o.point2D_idx].cast<double>();
          ++color_count;
        }
      }
    }
    if (color_count > 0) {
      point.color = (color_sum / color_count).array().round().cast<uint8_t>();
    }
    stats->num_observations += static_cast<int>(point.track.size());
    rec->points3D.emplace(next_id++, std::move(point));
  }
  stats->num_points = static_cast<int>(rec->points3D.size());
}

}  // namespace

bool TriangulateDlt(const std::vector<Eigen::Matrix<double, 3, 4>>& cams_from_world,
                    const std::vector<Eigen::Vector2d>& points,
                    Eigen::Vector3d* point_in_world) {
  const size_t n = points.size();
  if (n < 2 || cams_from_world.size() != n) return false;
  Eigen::MatrixXd a(2 * n, 4);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Matrix<double, 3, 4>& p = cams_from_world[i];
    a.row(2 * i) = points[i].x() * p.row(2) - p.row(0);
    a.row(2 * i + 1) = points[i].y() * p.row(2) - p.row(1);
    // Equal weight per view regardless of the homogeneous scale of the rows.
    for (int r = 0; r < 2; ++r) {
      const double norm = a.row(2 * i + r).norm();
      if (norm > 0) a.row(2 * i + r) /= norm;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);
  if (!x.allFinite() || std::abs(x[3]) < 1e-12 * x.head<3>().norm() || x[3] == 0) return false;
  *point_in_world = x.head<3>() / x[3];
  return point_in_world->allFinite();
}

void SetKeypoints(const FeatureMap& features, colmap::Reconstruction* rec) {
  rec->points3D.clear();
  for (auto& [image_id, image] : rec->images) {
    image.points2D.clear();
    auto it = features.find(image_id);
    if (it == features.end()) continue;
    image.points2D.resize(it->second.keypoints.size());
    for (size_t i = 0; i < it->second.keypoints.size(); ++i) {
      image.points2D[i].xy = it->second.keypoints[i];
    }
  }
}

TriangulationStats Triangulate(const TriangulationOptions& options,
                               const std::vector<Track>& tracks,
                               colmap::Reconstruction* rec,
                               const std::set<image_t>& ignore_images,
                               const FeatureMap* colors) {
  options.Check();
  TriangulationStats stats;
  stats.num_tracks = static_cast<int>(tracks.size());
  const int64_t num_tracks = static_cast<int64_t>(tracks.size());

  // Pass 1: gather observations, triangulate with all of them, collect the errors.
  std::vector<std::vector<Observation>> observations(tracks.size());
  std::vector<Eigen::Vector3d> first(tracks.size(), Eigen::Vector3d::Zero());
  std::vector<std::vector<double>> first_errors(tracks.size());
  ParallelFor(num_tracks, 256, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t) {
      const std::vector<Observation>& obs = observations[t] =
          TrackObservations(tracks[t], *rec, ignore_images);
      if (static_cast<int>(obs.size()) < std::max(2, options.min_track_length)) continue;
      std::vector<char> use(obs.size(), 1);
      if (!Solve(obs, use, &first[t])) continue;
      for (const Observation& o : obs) first_errors[t].push_back(ReprojectionError(o, first[t]));
    }
  });
  std::vector<double> all_errors;
  for (const auto& e : first_errors) {
    for (double v : e) {
      if (std::isfinite(v)) all_errors.push_back(v);
    }
  }
  stats.median_error_px = UpperMedian(all_errors);
  const double threshold =
      std::max(options.max_reproj_error_px, options.adaptive_factor * stats.median_error_px);
  stats.threshold_px = threshold;

  // Pass 2: keep the consistent observations, re-solve on them, check depth and angle.
  std::vector<TrackPoint> points(tracks.size());
  ParallelFor(num_tracks, 256, [&](int64_t begin, int64_t end) {
    for (int64_t t = begin; t < end; ++t)
      points[t] = RobustPoint(options, observations[t], first[t], first_errors[t], threshold);
  });
  WritePoints(observations, points, colors, rec, &stats);
  return stats;
}

}  // namespace gth::refine
