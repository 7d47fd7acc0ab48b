#include "refine/pose_priors.h"

#include <cmath>
#include <filesystem>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/text_io.h"
#include "refine/camera_models.h"

namespace gth::refine {

void PosePriors::Check() const {
  GTH_USER_CHECK(position_sigma > 0 && std::isfinite(position_sigma))
      << "pose priors: the position sigma must be a positive number, got " << position_sigma;
  GTH_USER_CHECK(rotation_sigma_deg > 0 && std::isfinite(rotation_sigma_deg))
      << "pose priors: the rotation sigma must be a positive number, got " << rotation_sigma_deg;
  for (const auto& [id, prior] : images)
    GTH_USER_CHECK(prior.center.allFinite()) << source << ": image " << id << ": non-finite position";
}

namespace {

// WGS84 (NIMA TR8350.2): semi-major axis and flattening.
constexpr double kWgs84A = 6378137.0;
constexpr double kWgs84F = 1 / 298.257223563;
constexpr double kDegree = M_PI / 180;

Eigen::Vector3d Ecef(const Geodetic& p) {
  const double e2 = kWgs84F * (2 - kWgs84F);
  const double lat = p.latitude_deg * kDegree, lon = p.longitude_deg * kDegree;
  const double n = kWgs84A / std::sqrt(1 - e2 * std::sin(lat) * std::sin(lat));  // prime vertical
  return {(n + p.altitude_m) * std::cos(lat) * std::cos(lon),
          (n + p.altitude_m) * std::cos(lat) * std::sin(lon),
          (n * (1 - e2) + p.altitude_m) * std::sin(lat)};
}

}  // namespace

Eigen::Vector3d EnuFromGeodetic(const Geodetic& point, const Geodetic& origin) {
  const double lat = origin.latitude_deg * kDegree, lon = origin.longitude_deg * kDegree;
  Eigen::Matrix3d enu_from_ecef;
  enu_from_ecef << -std::sin(lon), std::cos(lon), 0,  //
      -std::sin(lat) * std::cos(lon), -std::sin(lat) * std::sin(lon), std::cos(lat),  //
      std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat);
  return enu_from_ecef * (Ecef(point) - Ecef(origin));
}

std::map<colmap::image_t, PosePrior> ReadModelPosePriors(
    const std::string& dir, const std::map<colmap::image_t, std::string>& names) {
  std::map<std::string, const colmap::Image*> by_name;
  const colmap::Reconstruction model = colmap::ReadCamerasAndImages(dir);
  for (const auto& [id, image] : model.images) by_name[image.name] = &image;
  std::map<colmap::image_t, PosePrior> priors;
  for (const auto& [id, name] : names) {
    auto it = by_name.find(name);
    if (it == by_name.end()) continue;
    const colmap::Rigid3d& pose = it->second->cam_from_world;
    GTH_USER_CHECK(pose.rotation.norm() > 0 && pose.rotation.coeffs().allFinite() &&
                   pose.translation.allFinite())
        << dir << ": image '" << name << "': pose is not finite";
    priors[id] = {CameraCenter(pose), pose.rotation.normalized()};
  }
  return priors;
}

std::map<colmap::image_t, PosePrior> ReadTumPosePriors(const std::string& path,
                                                       const std::vector<colmap::image_t>& ids) {
  const std::vector<StampedPose> poses = ReadTumTrajectory(path);
  GTH_USER_CHECK(poses.size() == ids.size())
      << path << ": " << poses.size() << " poses for " << ids.size()
      << " images (a TUM trajectory is matched to the images by order)";
  std::map<colmap::image_t, PosePrior> priors;
  for (size_t i = 0; i < ids.size(); ++i) {
    const Eigen::Isometry3d& world_from_cam = poses[i].world_from_cam;
    priors[ids[i]] = {world_from_cam.translation(),
                      Eigen::Quaterniond(world_from_cam.rotation().transpose())};
  }
  return priors;
}

void PosePriorOptions::Check() const {
  GTH_USER_CHECK(position_sigma >= 0 && std::isfinite(position_sigma))
      << "--pose-prior-position must be a positive number (0: the source's default), got "
      << position_sigma;
  GTH_USER_CHECK(rotation_sigma_deg > 0 && std::isfinite(rotation_sigma_deg))
      << "--pose-prior-rotation-deg must be a positive number, got " << rotation_sigma_deg;
}

PosePriors ReadPosePriors(const PosePriorOptions& options,
                          const std::map<colmap::image_t, std::string>& names,
                          const std::map<colmap::image_t, Geodetic>& gps) {
  options.Check();
  PosePriors priors;
  priors.rotation_sigma_deg = options.rotation_sigma_deg;
  std::error_code ec;
  if (options.gps()) {
    priors.source = "--pose-priors gps (EXIF GPS, east-north-up metres)";
    for (const auto& [id, fix] : gps)
      if (names.count(id)) priors.images[id].center = EnuFromGeodetic(fix, gps.begin()->second);
  } else if (std::filesystem::is_directory(options.source, ec)) {
    priors.source = options.source + " (COLMAP model)";
    priors.images = ReadModelPosePriors(options.source, names);
  } else if (std::filesystem::is_regular_file(options.source, ec)) {
    priors.source = options.source + " (TUM trajectory)";
    std::vector<colmap::image_t> ids;
    for (const auto& [id, name] : names) ids.push_back(id);
    priors.images = ReadTumPosePriors(options.source, ids);
  } else {
    GTH_USER_CHECK(false) << "--pose-priors: " << options.source
                          << ": no such file or folder (give gps, a COLMAP model folder or a TUM "
                             "trajectory file)";
  }
  GTH_USER_CHECK(priors.images.size() >= 3)
      << priors.source << ": " << priors.images.size() << " of " << names.size()
      << " images have a pose prior; at least three are needed to place the model";
  priors.position_sigma = options.position_sigma;
  if (priors.position_sigma == 0 && options.gps()) priors.position_sigma = kGpsPositionSigma;
  if (priors.position_sigma == 0) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& [id, p] : priors.images) mean += p.center;
    mean /= static_cast<double>(priors.images.size());
    double sum = 0;
    for (const auto& [id, p] : priors.images) sum += (p.center - mean).squaredNorm();
    priors.position_sigma =
        kPosePriorRelativeSigma * std::sqrt(sum / static_cast<double>(priors.images.size()));
    GTH_USER_CHECK(priors.position_sigma > 0)
        << priors.source << ": every camera centre is the same point; give --pose-prior-position";
  }
  priors.Check();
  return priors;
}

Sim3d PriorFrameFromModel(const PosePriors& priors, const colmap::Reconstruction& rec) {
  std::vector<Eigen::Vector3d> model, prior;
  for (const auto& [id, p] : priors.images) {
    auto image = rec.images.find(id);
    if (image == rec.images.end()) continue;
    model.push_back(CameraCenter(image->second.cam_from_world));
    prior.push_back(p.center);
  }
  const std::optional<Sim3d> sim = model.size() >= 3 ? EstimateSim3Umeyama(model, prior) : std::nullopt;
  GTH_USER_CHECK(sim && sim->scale > 0 && std::isfinite(sim->scale))
      << priors.source << ": " << model.size()
      << " image(s) have a pose prior; at least three whose centres do not lie on a line (in the "
         "priors and in the model) are needed to place the model in the priors' frame";
  return *sim;
}

double PriorResidual(const PosePriors& priors, const colmap::Reconstruction& rec) {
  double sum = 0;
  int n = 0;
  for (const auto& [id, p] : priors.images) {
    auto image = rec.images.find(id);
    if (image == rec.images.end()) continue;
    sum += (CameraCenter(image->second.cam_from_world) - p.center).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0;
}

void TransformReconstruction(const Sim3d& new_from_old, colmap::Reconstruction* rec) {
  const Eigen::Quaterniond rotation(new_from_old.rotation);
  for (auto& [id, image] : rec->images) {
    colmap::Rigid3d& pose = image.cam_from_world;
    const Eigen::Vector3d center = new_from_old * CameraCenter(pose);
    pose.rotation = (pose.rotation.normalized() * rotation.conjugate()).normalized();
    pose.translation = -(pose.rotation * center);
  }
  for (auto& [id, point] : rec->points3D) point.xyz = new_from_old * point.xyz;
}

}  // namespace gth::refine
