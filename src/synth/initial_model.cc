#include "synth/initial_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "core/geometry.h"
#include "refine/camera_models.h"

namespace gth::synth {

namespace {

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  // z, y, x: the order the refinement bench drew them in before this moved here, so that its
  // initial models stay the same.
  const double z = n(rng);
  const double y = n(rng);
  const double x = n(rng);
  return Eigen::Vector3d(x, y, z).normalized();
}

Eigen::Vector3d Centroid(const colmap::Reconstruction& rec) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : rec.images) mean += refine::CameraCenter(image.cam_from_world);
  return mean / std::max<size_t>(1, rec.images.size());
}

void SetCenter(const Eigen::Vector3d& center, colmap::Rigid3d* cam_from_world) {
  cam_from_world->translation = -(cam_from_world->rotation * center);
}

// The squash and the drift of InitialModelError, applied to `rec`'s poses.
void Distort(const InitialModelError& error, uint64_t seed, colmap::Reconstruction* rec) {
  if (error.squash_percent != 0 && rec->images.size() >= 2) {
    const Eigen::Vector3d mean = Centroid(*rec);
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& [id, image] : rec->images) {
      const Eigen::Vector3d d = refine::CameraCenter(image.cam_from_world) - mean;
      scatter += d * d.transpose();
    }
    // Eigenvalues ascending: the first vector is the thinnest axis.
    const Eigen::Vector3d axis = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
    for (auto& [id, image] : rec->images) {
      const Eigen::Vector3d c = refine::CameraCenter(image.cam_from_world);
      SetCenter(c - error.squash_percent / 100 * axis.dot(c - mean) * axis, &image.cam_from_world);
    }
  }
  if (error.drift_deg != 0 && rec->images.size() >= 2) {
    // Its own generator: the per-frame draws of PerturbPoses stay those of a model without drift.
    std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ull);
    const Eigen::Vector3d start = RandomUnit(rng);
    const Eigen::Vector3d turn = start.cross(RandomUnit(rng)).normalized();  // perpendicular to it
    const double last = static_cast<double>(rec->images.size() - 1);
    size_t i = 0;
    for (auto& [id, image] : rec->images) {
      const double t = i++ / last;
      const Eigen::Vector3d axis = std::cos(t * M_PI / 2) * start + std::sin(t * M_PI / 2) * turn;
      const Eigen::Quaterniond world_turn(Eigen::AngleAxisd(t * error.drift_deg * M_PI / 180, axis));
      const Eigen::Vector3d c = refine::CameraCenter(image.cam_from_world);
      // The camera's orientation in the world turned: cam_from_world' = cam_from_world * turn^-1.
      image.cam_from_world.rotation = (image.cam_from_world.rotation * world_turn.conjugate()).normalized();
      SetCenter(c, &image.cam_from_world);
    }
  }
}

}  // namespace

std::string InitialModelError::Name() const {
  char s[128];
  int n = std::snprintf(s, sizeof(s), "%g deg, %g%%, focal %+g%%", rotation_deg, center_percent, focal_percent);
  if (drift_deg != 0 || squash_percent != 0)
    std::snprintf(s + n, sizeof(s) - n, ", drift %g deg, squash %g%%", drift_deg, squash_percent);
  return s;
}

std::optional<InitialModelError> ParseInitialModelError(const std::string& text) {
  std::vector<double> numbers;
  for (size_t start = 0;;) {
    const size_t end = text.find(':', start);
    const std::string word = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    char* stop = nullptr;
    const double value = std::strtod(word.c_str(), &stop);
    if (word.empty() || *stop != '\0' || !std::isfinite(value)) return std::nullopt;
    numbers.push_back(value);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  if (numbers.size() != 3 && numbers.size() != 5) return std::nullopt;
  numbers.resize(5, 0.0);
  return InitialModelError{numbers[0], numbers[1], numbers[2], numbers[3], numbers[4]};
}

double SceneScale(const colmap::Reconstruction& rec) {
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [id, image] : rec.images) centers.push_back(refine::CameraCenter(image.cam_from_world));
  return RmsSpread(centers);
}

void PerturbPoses(double rotation_deg, double translation, uint64_t seed, colmap::Reconstruction* rec) {
  std::mt19937_64 rng(seed);
  for (auto& [id, image] : rec->images) {
    const Eigen::Vector3d center = refine::CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond delta(Eigen::AngleAxisd(rotation_deg * M_PI / 180, RandomUnit(rng)));
    image.cam_from_world.rotation = (delta * image.cam_from_world.rotation).normalized();
    SetCenter(center + translation * RandomUnit(rng), &image.cam_from_world);
  }
}

colmap::Reconstruction MakeInitialModel(const colmap::Reconstruction& gt, double focal, const InitialModelError& error,
                                        uint64_t seed) {
  colmap::Reconstruction rec;
  const double f = focal * (1 + error.focal_percent / 100);
  colmap::camera_t next = 1;
  for (const auto& [id, gt_image] : gt.images) {
    const colmap::Camera& gt_camera = gt.cameras.at(gt_image.camera_id);
    colmap::Camera camera;
    camera.camera_id = next++;
    camera.model_id = colmap::CameraModelId::kPinhole;
    camera.width = gt_camera.width;
    camera.height = gt_camera.height;
    camera.params = {f, f, gt_camera.width / 2.0, gt_camera.height / 2.0};
    rec.cameras[camera.camera_id] = camera;
    colmap::Image image;
    image.image_id = id;
    image.name = gt_image.name;
    image.camera_id = camera.camera_id;
    image.cam_from_world = gt_image.cam_from_world;
    rec.images[id] = image;
  }
  Distort(error, seed, &rec);
  PerturbPoses(error.rotation_deg, error.center_percent / 100 * SceneScale(gt), seed, &rec);
  return rec;
}

}  // namespace gth::synth
