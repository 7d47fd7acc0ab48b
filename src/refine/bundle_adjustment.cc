#include "refine/bundle_adjustment.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/stats.h"
#include "core/timer.h"
#include "refine/camera_models.h"
#include "refine/reprojection_error.h"
#include "refine/triangulation.h"

namespace gth::refine {

using colmap::camera_t;
using colmap::image_t;
using colmap::point3D_t;

namespace {

// Error of one observation, infinite when the point is behind the camera.
double ObservationError(const colmap::Reconstruction& rec,
                        const colmap::Point3D& point,
                        const colmap::TrackElement& el) {
  const colmap::Image& image = rec.images.at(el.image_id);
  const colmap::Camera& camera = rec.cameras.at(image.camera_id);
  Eigen::Vector2d projected;
  if (!ProjectPoint(camera, image.cam_from_world, point.xyz, &projected)) {
    return std::numeric_limits<double>::infinity();
  }
  const double error = (projected - image.points2D.at(el.point2D_idx).xy).norm();
  return std::isfinite(error) ? error : std::numeric_limits<double>::infinity();
}

std::vector<double> AllErrors(const colmap::Reconstruction& rec) {
  std::vector<double> errors;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 2) continue;
    for (const colmap::TrackElement& el : point.track) {
      errors.push_back(ObservationError(rec, point, el));
    }
  }
  return errors;
}

double Rms(const std::vector<double>& errors) {
  double sum = 0;
  int n = 0;
  for (double e : errors) {
    if (!std::isfinite(e)) continue;
    sum += e * e;
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0;
}

double MaxRayAngleDeg(const colmap::Reconstruction& rec, const colmap::Point3D& point) {
  double best_cos = 1;
  std::vector<Eigen::Vector3d> rays;
  for (const colmap::TrackElement& el : point.track) {
    rays.push_back(
        (point.xyz - CameraCenter(rec.images.at(el.image_id).cam_from_world)).normalized());
  }
  for (size_t i = 0; i < rays.size(); ++i) {
    for (size_t j = i + 1; j < rays.size(); ++j)
      best_cos = std::min(best_cos, rays[i].dot(rays[j]));
  }
  return std::acos(std::clamp(best_cos, -1.0, 1.0)) * 180.0 / M_PI;
}

// Removes observations with error > threshold (or behind the camera), then points with fewer
// than two observations or (if min_angle_deg > 0) too small a ray angle.
void FilterObservations(double threshold,
                        double min_angle_deg,
                        colmap::Reconstruction* rec,
                        int* observations_removed,
                        int* points_removed) {
  std::vector<point3D_t> to_delete;
  for (auto& [id, point] : rec->points3D) {
    std::vector<colmap::TrackElement> kept;
    for (const colmap::TrackElement& el : point.track) {
      if (ObservationError(*rec, point, el) <= threshold) {
        kept.push_back(el);
      } else {
        rec->images.at(el.image_id).points2D.at(el.point2D_idx).point3D_id =
            colmap::kInvalidPoint3DId;
        ++*observations_removed;
      }
    }
    point.track = std::move(kept);
    if (point.track.size() < 2 ||
        (min_angle_deg > 0 && MaxRayAngleDeg(*rec, point) < min_angle_deg)) {
      to_delete.push_back(id);
    }
  }
  for (point3D_t id : to_delete) {
    *observations_removed += static_cast<int>(rec->points3D.at(id).track.size());
    DeletePoint(id, rec);
    ++*points_removed;
  }
}

// Images connected through shared points (union-find over images), as lists of image ids.
std::vector<std::vector<image_t>> ImageComponents(const colmap::Reconstruction& rec,
                                                  const std::set<image_t>& images) {
  std::map<image_t, image_t> parent;
  for (image_t id : images) parent[id] = id;
  std::function<image_t(image_t)> find = [&](image_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 2) continue;
    const image_t first = find(point.track[0].image_id);
    for (size_t i = 1; i < point.track.size(); ++i) {
      const image_t other = find(point.track[i].image_id);
      if (other != first) parent[other] = first;
    }
  }
  std::map<image_t, std::vector<image_t>> groups;
  for (image_t id : images) groups[find(id)].push_back(id);
  std::vector<std::vector<image_t>> result;
  for (auto& [root, members] : groups) result.push_back(std::move(members));
  return result;
}

struct GaugeChoice {
  image_t anchor = 0;
  image_t scale_image = 0;
  int scale_coordinate = -1;
};

// Anchor: a constant image if the component has one, else the image with most observations.
// Scale: the non-constant image sharing most points with the anchor (ties: larger baseline),
// holding the translation coordinate that moves most when the scene is scaled about the anchor.
GaugeChoice ChooseGauge(const colmap::Reconstruction& rec,
                        const std::vector<image_t>& component,
                        const std::set<image_t>& constant_poses,
                        const std::map<image_t, int>& observations) {
  GaugeChoice gauge;
  int num_constant = 0;
  for (image_t id : component) num_constant += constant_poses.count(id) ? 1 : 0;
  if (num_constant > 0) {
    for (image_t id : component) {
      if (constant_poses.count(id)) {
        gauge.anchor = id;
        break;
      }
    }
  } else {
    int best = -1;
    for (image_t id : component) {
      const int n = observations.count(id) ? observations.at(id) : 0;
      if (n > best) {
        best = n;
        gauge.anchor = id;
      }
    }
  }
  if (num_constant >= 2 || component.size() < 2) return gauge;

  std::map<image_t, int> shared;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 2) continue;
    bool has_anchor = false;
    for (const auto& el : point.track) has_anchor |= el.image_id == gauge.anchor;
    if (!has_anchor) continue;
    for (const auto& el : point.track) {
      if (el.image_id != gauge.anchor) ++shared[el.image_id];
    }
  }
  const Eigen::Vector3d anchor_center = CameraCenter(rec.images.at(gauge.anchor).cam_from_world);
  // A camera next to the anchor (a repeated shot from the same spot) shares the most points but
  // holds the scale only through its tiny baseline: the scale is then nearly free, and it drifts
  // during the solve. Candidates are scored down in proportion when their baseline is shorter
  // than the median baseline to the anchor.
  std::vector<double> lengths;
  for (image_t id : component) {
    if (id == gauge.anchor || constant_poses.count(id)) continue;
    lengths.push_back((CameraCenter(rec.images.at(id).cam_from_world) - anchor_center).norm());
  }
  const double median_length = UpperMedian(lengths);
  double best_score = -1;
  for (image_t id : component) {
    if (id == gauge.anchor || constant_poses.count(id)) continue;
    const colmap::Rigid3d& pose = rec.images.at(id).cam_from_world;
    const Eigen::Vector3d baseline_in_cam = pose.rotation * (CameraCenter(pose) - anchor_center);
    const double length = baseline_in_cam.norm();
    if (!(length > 0)) continue;
    const double weight = median_length > 0 ? std::min(1.0, length / median_length) : 1.0;
    const double score = weight * (shared.count(id) ? shared.at(id) : 0) + 1e-9 * length;
    if (score > best_score) {
      best_score = score;
      gauge.scale_image = id;
      baseline_in_cam.cwiseAbs().maxCoeff(&gauge.scale_coordinate);
    }
  }
  return gauge;
}

ceres::LossFunction* MakeLoss(LossType type, double scale) {
  switch (type) {
    case LossType::kHuber:
      return new ceres::HuberLoss(scale);
    case LossType::kCauchy:
      return new ceres::CauchyLoss(scale);
    default:
      return nullptr;
  }
}

struct Backup {
  std::map<image_t, colmap::Rigid3d> poses;
  std::map<camera_t, std::vector<double>> cameras;
  std::map<point3D_t, Eigen::Vector3d> points;
};

Backup Save(const colmap::Reconstruction& rec) {
  Backup b;
  for (const auto& [id, image] : rec.images) b.poses[id] = image.cam_from_world;
  for (const auto& [id, camera] : rec.cameras) b.cameras[id] = camera.params;
  for (const auto& [id, point] : rec.points3D) b.points[id] = point.xyz;
  return b;
}

void Restore(const Backup& b, colmap::Reconstruction* rec) {
  for (auto& [id, image] : rec->images) image.cam_from_world = b.poses.at(id);
  for (auto& [id, camera] : rec->cameras) camera.params = b.cameras.at(id);
  for (auto& [id, point] : rec->points3D) point.xyz = b.points.at(id);
}

// The prior residuals of the images and cameras in the problem (trivial loss: a prior is not an
// outlier).
void AddPriors(const AdjustmentPriors& priors,
               const std::set<image_t>& images,
               const std::set<camera_t>& cameras,
               const std::set<camera_t>& constant_intrinsics,
               bool refine_focal_length,
               ceres::Problem* problem,
               colmap::Reconstruction* rec) {
  for (image_t id : images) {
    auto prior = priors.cam_from_world.find(id);
    if (prior == priors.cam_from_world.end()) continue;
    colmap::Rigid3d& pose = rec->images.at(id).cam_from_world;
    auto own = priors.pose_sigmas.find(id);
    const AdjustmentPriors::PoseSigmas sigmas =
        own != priors.pose_sigmas.end()
            ? own->second
            : AdjustmentPriors::PoseSigmas{priors.rotation_sigma_deg, priors.position_sigma};
    problem->AddResidualBlock(
        PosePriorError::Create(prior->second.rotation, CameraCenter(prior->second),
                               sigmas.rotation_deg * M_PI / 180, sigmas.position),
        nullptr, pose.rotation.coeffs().data(), pose.translation.data());
  }
  if (!refine_focal_length) return;
  for (camera_t id : cameras) {
    if (constant_intrinsics.count(id)) continue;
    auto prior = priors.focal.find(id);
    if (prior == priors.focal.end() || !(prior->second > 0)) continue;
    colmap::Camera& camera = rec->cameras.at(id);
    const CameraModelInfo info = GetCameraModelInfo(camera.model_id);
    for (int i : info.focal_idx) {
      problem->AddResidualBlock(
          new FocalPriorError(info.num_params, i, prior->second, priors.focal_sigma), nullptr,
          camera.params.data());
    }
  }
}

}  // namespace

void QuietCeresLogging() {
  // Ceres reports recoverable solver events (a failed Cholesky step, which LM answers by more
  // damping) as glog warnings on stderr. Unless the host program set glog up itself, keep only
  // errors.
  static std::once_flag once;
  std::call_once(once, [] {
    if (!google::IsGoogleLoggingInitialized()) FLAGS_minloglevel = google::GLOG_ERROR;
  });
}

void DeletePoint(point3D_t point3D_id, colmap::Reconstruction* rec) {
  auto it = rec->points3D.find(point3D_id);
  if (it == rec->points3D.end()) return;
  for (const colmap::TrackElement& el : it->second.track) {
    auto image = rec->images.find(el.image_id);
    if (image == rec->images.end() || el.point2D_idx >= image->second.points2D.size()) continue;
    colmap::Point2D& p = image->second.points2D[el.point2D_idx];
    if (p.point3D_id == point3D_id) p.point3D_id = colmap::kInvalidPoint3DId;
  }
  rec->points3D.erase(it);
}

int RemoveImageObservations(image_t image_id, colmap::Reconstruction* rec) {
  int removed = 0;
  std::vector<point3D_t> to_delete;
  for (auto& [id, point] : rec->points3D) {
    auto& track = point.track;
    const size_t before = track.size();
    track.erase(
        std::remove_if(track.begin(), track.end(),
                       [&](const colmap::TrackElement& el) { return el.image_id == image_id; }),
        track.end());
    removed += static_cast<int>(before - track.size());
    if (track.size() < 2) to_delete.push_back(id);
  }
  auto image = rec->images.find(image_id);
  if (image != rec->images.end()) {
    for (colmap::Point2D& p : image->second.points2D) p.point3D_id = colmap::kInvalidPoint3DId;
  }
  for (point3D_t id : to_delete) DeletePoint(id, rec);
  return removed;
}

ReprojectionStats ComputeReprojectionStats(const colmap::Reconstruction& rec) {
  ReprojectionStats stats;
  std::vector<double> all;
  std::map<image_t, double> sums;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 2) continue;
    for (const colmap::TrackElement& el : point.track) {
      const double e = ObservationError(rec, point, el);
      if (!std::isfinite(e)) continue;
      all.push_back(e);
      sums[el.image_id] += e * e;
      ++stats.image_observations[el.image_id];
    }
  }
  stats.num_observations = static_cast<int>(all.size());
  stats.rms_px = Rms(all);
  stats.median_px = UpperMedian(all);
  for (const auto& [id, sum] : sums) {
    stats.image_rms_px[id] = std::sqrt(sum / stats.image_observations.at(id));
  }
  return stats;
}

namespace {

// What takes part in a solve: the points seen at least twice, their images and cameras.
struct Participants {
  std::map<image_t, int> observations;  // per image
  std::set<image_t> images;
  std::set<camera_t> cameras;
};

Participants FindParticipants(const colmap::Reconstruction& rec) {
  Participants p;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 2) continue;
    for (const auto& el : point.track) ++p.observations[el.image_id];
  }
  for (const auto& [id, n] : p.observations) {
    p.images.insert(id);
    p.cameras.insert(rec.images.at(id).camera_id);
  }
  return p;
}

}  // namespace

// Longest tracks first: they tie the most frames together (a thinned solve keeps the long-range
// constraints); in a 300-frame walk, taking the shortest first doubled the rotation error.
std::unordered_set<point3D_t> ChooseSolvePoints(const colmap::Reconstruction& rec, int per_image) {
  std::vector<std::pair<size_t, point3D_t>> order;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() >= 2) order.emplace_back(point.track.size(), id);
  }
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  std::unordered_map<image_t, int> taken;
  std::unordered_set<point3D_t> chosen;
  for (const auto& [length, id] : order) {
    const colmap::Point3D& point = rec.points3D.at(id);
    bool wanted = false;
    for (const auto& el : point.track) wanted = wanted || taken[el.image_id] < per_image;
    if (!wanted) continue;
    chosen.insert(id);
    for (const auto& el : point.track) ++taken[el.image_id];
  }
  return chosen;
}

namespace {

// The point's cost under the solve's robust loss (null: squared norms) over its track, with the
// poses and cameras of `rec`, and with `h`, `g` the IRLS-weighted Gauss-Newton normal equations;
// infinite when an observation has no projection. `costs` are the track's residuals, in order.
double PointCost(const colmap::Reconstruction& rec,
                 const colmap::Point3D& point,
                 const std::vector<std::unique_ptr<ceres::CostFunction>>& costs,
                 const ceres::LossFunction* loss,
                 const Eigen::Vector3d& xyz,
                 Eigen::Matrix3d* h,
                 Eigen::Vector3d* g) {
  double cost = 0;
  if (h) h->setZero(), g->setZero();
  for (size_t k = 0; k < point.track.size(); ++k) {
    const colmap::Image& image = rec.images.at(point.track[k].image_id);
    const double* params[4] = {image.cam_from_world.rotation.coeffs().data(),
                               image.cam_from_world.translation.data(), xyz.data(),
                               rec.cameras.at(image.camera_id).params.data()};
    Eigen::Vector2d r;
    Eigen::Matrix<double, 2, 3, Eigen::RowMajor> j;
    double* jacobians[4] = {nullptr, nullptr, j.data(), nullptr};
    if (!costs[k]->Evaluate(params, r.data(), h ? jacobians : nullptr))
      return std::numeric_limits<double>::infinity();
    double rho[3] = {r.squaredNorm(), 1, 0};  // rho(s), rho'(s): the loss's IRLS weight
    if (loss) loss->Evaluate(rho[0], rho);
    cost += rho[0];
    if (h) {
      *h += rho[1] * j.transpose() * j;
      *g += rho[1] * j.transpose() * r;
    }
  }
  return cost;
}

// The point triangulated (multi-view DLT) in the poses of `rec`; false when degenerate.
bool TriangulateInPoses(const colmap::Reconstruction& rec,
                        const colmap::Point3D& point,
                        Eigen::Vector3d* xyz) {
  std::vector<Eigen::Matrix3x4d> cams_from_world;
  std::vector<Eigen::Vector2d> normalized;
  for (const auto& el : point.track) {
    const colmap::Image& image = rec.images.at(el.image_id);
    cams_from_world.push_back(image.cam_from_world.ToMatrix());
    normalized.push_back(
        PixelToNormalized(rec.cameras.at(image.camera_id), image.points2D.at(el.point2D_idx).xy));
  }
  return TriangulateDlt(cams_from_world, normalized, xyz);
}

// One point moved to its robust least-squares position with the poses and cameras held: from the
// better of its old position and a triangulation in the current poses (after a solve that moved
// the poses by degrees the old one can be far off), a few Gauss-Newton steps on the adjustment's
// residuals and loss; a step that does not lower the cost is not taken.
void RefitPoint(const colmap::Reconstruction& rec,
                const ceres::LossFunction* loss,
                colmap::Point3D* point) {
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  for (const auto& el : point->track) {
    const colmap::Image& image = rec.images.at(el.image_id);
    costs.emplace_back(CreateReprojectionError(rec.cameras.at(image.camera_id).model_id,
                                               image.points2D.at(el.point2D_idx).xy));
  }
  Eigen::Vector3d xyz = point->xyz, triangulated;
  Eigen::Matrix3d h;
  Eigen::Vector3d g;
  double cost = PointCost(rec, *point, costs, loss, xyz, &h, &g);
  if (TriangulateInPoses(rec, *point, &triangulated) &&
      PointCost(rec, *point, costs, loss, triangulated, nullptr, nullptr) < cost) {
    xyz = triangulated;
    cost = PointCost(rec, *point, costs, loss, xyz, &h, &g);
  }
  for (int iteration = 0; iteration < 5 && std::isfinite(cost); ++iteration) {
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) break;
    const Eigen::Vector3d next = xyz + ldlt.solve(-g);
    const double next_cost = PointCost(rec, *point, costs, loss, next, nullptr, nullptr);
    if (!(next_cost < cost)) break;
    const bool settled = cost - next_cost < 1e-10 * cost;
    xyz = next;
    cost = PointCost(rec, *point, costs, loss, xyz, &h, &g);
    if (settled) break;
  }
  point->xyz = xyz;
}

// RefitPoint for every point seen twice or more that is not in `adjusted`; returns their number.
int RefitPoints(const std::unordered_set<point3D_t>& adjusted,
                const ceres::LossFunction* loss,
                colmap::Reconstruction* rec) {
  std::vector<colmap::Point3D*> points;
  for (auto& [id, point] : rec->points3D) {
    if (point.track.size() >= 2 && !adjusted.count(id)) points.push_back(&point);
  }
  ParallelFor(static_cast<int64_t>(points.size()), 256, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) RefitPoint(*rec, loss, points[i]);
  });
  return static_cast<int>(points.size());
}

// Reprojection residuals of every point seen twice or more (or of `chosen` ones when not null).
void AddReprojectionResiduals(ceres::LossFunction* loss,
                              const std::unordered_set<point3D_t>* chosen,
                              ceres::Problem* problem,
                              colmap::Reconstruction* rec) {
  for (auto& [id, point] : rec->points3D) {
    if (point.track.size() < 2 || (chosen && !chosen->count(id))) continue;
    for (const colmap::TrackElement& el : point.track) {
      colmap::Image& image = rec->images.at(el.image_id);
      colmap::Camera& camera = rec->cameras.at(image.camera_id);
      problem->AddResidualBlock(
          CreateReprojectionError(camera.model_id, image.points2D.at(el.point2D_idx).xy), loss,
          image.cam_from_world.rotation.coeffs().data(), image.cam_from_world.translation.data(),
          point.xyz.data(), camera.params.data());
    }
  }
}

void SetPoseConstant(colmap::Image* image, ceres::Problem* problem) {
  problem->SetParameterBlockConstant(image->cam_from_world.rotation.coeffs().data());
  problem->SetParameterBlockConstant(image->cam_from_world.translation.data());
}

// Poses: unit quaternions; `constant_poses` held. Without priors, the gauge of each connected
// component is fixed (one pose, and one coordinate of another's translation for the scale).
void SetPoses(const Participants& p,
              const std::set<image_t>& constant_poses,
              bool priors,
              ceres::Problem* problem,
              colmap::Reconstruction* rec,
              BundleAdjustmentSummary* summary) {
  for (image_t id : p.images) {
    colmap::Image& image = rec->images.at(id);
    problem->SetManifold(image.cam_from_world.rotation.coeffs().data(),
                         new ceres::EigenQuaternionManifold);
    if (constant_poses.count(id)) SetPoseConstant(&image, problem);
  }
  summary->gauge.clear();
  if (priors) return;
  for (const std::vector<image_t>& component : ImageComponents(*rec, p.images)) {
    const GaugeChoice gauge = ChooseGauge(*rec, component, constant_poses, p.observations);
    SetPoseConstant(&rec->images.at(gauge.anchor), problem);
    if (gauge.scale_image != 0 && gauge.scale_coordinate >= 0) {
      problem->SetManifold(rec->images.at(gauge.scale_image).cam_from_world.translation.data(),
                           new ceres::SubsetManifold(3, {gauge.scale_coordinate}));
    }
    summary->gauge.emplace_back(gauge.anchor, gauge.scale_image);
  }
}

// Intrinsics: the refined subset of each camera's parameters.
void SetIntrinsics(const BundleAdjustmentOptions& options,
                   const std::set<camera_t>& cameras,
                   const std::set<camera_t>& constant_intrinsics,
                   ceres::Problem* problem,
                   colmap::Reconstruction* rec) {
  for (camera_t id : cameras) {
    colmap::Camera& camera = rec->cameras.at(id);
    if (constant_intrinsics.count(id)) {
      problem->SetParameterBlockConstant(camera.params.data());
      continue;
    }
    const CameraModelInfo info = GetCameraModelInfo(camera.model_id);
    std::vector<char> variable(info.num_params, 0);
    if (options.refine_focal_length) {
      for (int i : info.focal_idx) variable[i] = 1;
    }
    if (options.refine_principal_point) {
      for (int i : info.principal_point_idx) variable[i] = 1;
    }
    if (options.refine_radial_distortion) {
      for (int i : info.radial_idx) variable[i] = 1;
    }
    std::vector<int> constant;
    for (int i = 0; i < info.num_params; ++i) {
      if (!variable[i]) constant.push_back(i);
    }
    if (static_cast<int>(constant.size()) == info.num_params) {
      problem->SetParameterBlockConstant(camera.params.data());
    } else if (!constant.empty()) {
      problem->SetManifold(camera.params.data(),
                           new ceres::SubsetManifold(info.num_params, constant));
    }
  }
}

// Schur elimination order: points first (group 0), then cameras and poses (group 1); a dense
// Schur complement for up to 60 images, sparse (SuiteSparse) up to 300, and beyond that the
// iterative Schur solver (conjugate gradients, block Jacobi preconditioner): forming the sparse
// complement costs a locked cell update per pair of a track's frames, 8.3 s an iteration at
// 1,000 frames of the walk benchmark, where a product with the Jacobian costs a fraction.
ceres::Solver::Options SolverOptions(const BundleAdjustmentOptions& options,
                                     const Participants& p,
                                     const std::unordered_set<point3D_t>* chosen,
                                     colmap::Reconstruction* rec) {
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (auto& [id, point] : rec->points3D) {
    if (point.track.size() >= 2 && (!chosen || chosen->count(id)))
      ordering->AddElementToGroup(point.xyz.data(), 0);
  }
  for (image_t id : p.images) {
    colmap::Image& image = rec->images.at(id);
    ordering->AddElementToGroup(image.cam_from_world.rotation.coeffs().data(), 1);
    ordering->AddElementToGroup(image.cam_from_world.translation.data(), 1);
  }
  for (camera_t id : p.cameras) ordering->AddElementToGroup(rec->cameras.at(id).params.data(), 1);
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_ordering = ordering;
  if (p.images.size() <= 60) {
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  } else if (p.images.size() <= 300 &&
             ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
    solver_options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else {
    solver_options.linear_solver_type = ceres::ITERATIVE_SCHUR;
    solver_options.preconditioner_type = ceres::SCHUR_JACOBI;
  }
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.num_threads = options.num_threads > 0 ? options.num_threads : NumThreads();
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.logging_type = ceres::SILENT;
  std::string error;
  GTH_CHECK(solver_options.IsValid(&error)) << "ceres options: " << error;
  return solver_options;
}

// One solve over the participants; an unusable solution is undone. Returns the problem's size in
// residual blocks (the log's observations).
int Solve(const BundleAdjustmentOptions& options,
          const Participants& p,
          const std::set<image_t>& constant_poses,
          const AdjustmentPriors* priors,
          const std::set<camera_t>& constant_intrinsics,
          bool first,
          colmap::Reconstruction* rec,
          BundleAdjustmentRound* round,
          BundleAdjustmentSummary* summary) {
  for (camera_t id : p.cameras) CheckCameraSupported(rec->cameras.at(id));
  const std::vector<double> before = AllErrors(*rec);
  round->initial_rms_px = Rms(before);
  round->loss_scale_px = std::max(options.loss_scale_px, UpperMedian(before));

  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;  // shared: deleted once
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::unordered_set<point3D_t> chosen;
  const bool thin = options.thin_observations_per_image > 0 &&
                    static_cast<int64_t>(rec->NumObservations()) > options.thin_above_observations;
  if (thin) chosen = ChooseSolvePoints(*rec, options.thin_observations_per_image);
  AddReprojectionResiduals(MakeLoss(options.loss, round->loss_scale_px), thin ? &chosen : nullptr,
                           &problem, rec);
  SetPoses(p, constant_poses, priors != nullptr, &problem, rec, summary);
  if (priors)
    AddPriors(*priors, p.images, p.cameras, constant_intrinsics, options.refine_focal_length,
              &problem, rec);
  SetIntrinsics(options, p.cameras, constant_intrinsics, &problem, rec);
  const ceres::Solver::Options solver_options =
      SolverOptions(options, p, thin ? &chosen : nullptr, rec);
  summary->linear_solver = ceres::LinearSolverTypeToString(solver_options.linear_solver_type);

  const Backup backup = Save(*rec);
  ceres::Solver::Summary ceres_summary;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  round->num_iterations = static_cast<int>(ceres_summary.iterations.size()) - 1;
  round->termination = ceres::TerminationTypeToString(ceres_summary.termination_type);
  if (first) {
    summary->num_residuals = ceres_summary.num_residuals_reduced;
    summary->num_effective_parameters = ceres_summary.num_effective_parameters_reduced;
  }
  summary->num_images = static_cast<int>(p.images.size());
  summary->num_cameras = static_cast<int>(p.cameras.size());
  summary->num_iterations += std::max(0, round->num_iterations);
  if (ceres_summary.IsSolutionUsable()) {
    summary->usable = true;
  } else {
    Restore(backup, rec);
  }
  for (auto& [id, image] : rec->images) image.cam_from_world.rotation.normalize();
  if (thin) {
    const std::unique_ptr<ceres::LossFunction> loss(MakeLoss(options.loss, round->loss_scale_px));
    round->num_points_refitted = RefitPoints(chosen, loss.get(), rec);
  }
  round->final_rms_px = Rms(AllErrors(*rec));
  return problem.NumResidualBlocks();
}

// Removes the outliers after a solve; returns whether another solve is needed: while the
// threshold is still adaptive, or when the removal changed the problem noticeably (a handful of
// observations out of thousands does not).
bool RemoveOutliers(const BundleAdjustmentOptions& options,
                    colmap::Reconstruction* rec,
                    BundleAdjustmentRound* round) {
  const std::vector<double> after = AllErrors(*rec);
  round->outlier_threshold_px =
      std::max(options.max_reproj_error_px, options.adaptive_factor * UpperMedian(after));
  FilterObservations(round->outlier_threshold_px, options.min_angle_deg, rec,
                     &round->num_observations_removed, &round->num_points_removed);
  const bool at_final_threshold = round->outlier_threshold_px <= options.max_reproj_error_px;
  int observations = 0;
  for (const auto& [id, point] : rec->points3D) observations += point.track.size();
  return !at_final_threshold ||
         round->num_observations_removed > 0.002 * std::max(observations, 1) ||
         (round->num_observations_removed > 0 && observations < 500);
}

}  // namespace

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     colmap::Reconstruction* rec,
                                     const std::set<image_t>& constant_poses,
                                     const AdjustmentPriors* priors,
                                     const std::set<camera_t>& constant_intrinsics) {
  options.Check();
  if (priors) {
    GTH_CHECK(priors->rotation_sigma_deg > 0 && priors->position_sigma > 0 &&
              priors->focal_sigma > 0);
    for (const auto& [id, sigmas] : priors->pose_sigmas)
      GTH_CHECK(sigmas.rotation_deg > 0 && sigmas.position > 0) << "image " << id;
  }
  QuietCeresLogging();
  Timer timer;
  BundleAdjustmentSummary summary;
  for (auto& [id, image] : rec->images) image.cam_from_world.rotation.normalize();

  // Drop what cannot enter a solve: observations behind a camera or with invalid values.
  {
    int removed = 0, points_removed = 0;
    FilterObservations(std::numeric_limits<double>::max(), 0, rec, &removed, &points_removed);
  }
  summary.initial_rms_px = Rms(AllErrors(*rec));

  // Rounds of a solve and an outlier removal, and a last solve that settles the last removal.
  const int max_solves = options.num_rounds + 1;
  bool pending_solve = true;
  for (int solve = 0; solve < max_solves && pending_solve; ++solve) {
    const Participants participants = FindParticipants(*rec);
    if (participants.observations.empty()) break;
    BundleAdjustmentRound round;
    const int observations =
        Solve(options, participants, constant_poses, priors, constant_intrinsics, solve == 0, rec,
              &round, &summary);
    pending_solve = solve < options.num_rounds && RemoveOutliers(options, rec, &round);
    GTH_LOG(kInfo) << "refine: bundle adjustment solve " << summary.rounds.size() + 1 << ": "
                   << participants.images.size() << " images, " << observations
                   << " observations"
                   << (round.num_points_refitted > 0
                           ? " (thinned; " + std::to_string(round.num_points_refitted) +
                                 " more points re-fitted with the poses held)"
                           : std::string())
                   << ", RMS " << std::fixed << std::setprecision(3)
                   << round.initial_rms_px << " -> " << round.final_rms_px << " px, "
                   << round.num_iterations << " iterations (" << round.termination << "), "
                   << round.num_observations_removed << " outlier observations removed";
    summary.rounds.push_back(round);
  }

  const ReprojectionStats final_stats = ComputeReprojectionStats(*rec);
  summary.final_rms_px = final_stats.rms_px;
  summary.num_observations = final_stats.num_observations;
  summary.num_points = 0;
  for (const auto& [id, point] : rec->points3D) summary.num_points += point.track.size() >= 2;
  summary.seconds = timer.Seconds();
  return summary;
}

}  // namespace gth::refine
