#include "synth/initial_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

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

}  // namespace

double SceneScale(const colmap::Reconstruction& rec) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : rec.images) mean += refine::CameraCenter(image.cam_from_world);
  mean /= std::max<size_t>(1, rec.images.size());
  double sum = 0;
  for (const auto& [id, image] : rec.images) sum += (refine::CameraCenter(image.cam_from_world) - mean).squaredNorm();
  return std::sqrt(sum / std::max<size_t>(1, rec.images.size()));
}

void PerturbPoses(double rotation_deg, double translation, uint64_t seed, colmap::Reconstruction* rec) {
  std::mt19937_64 rng(seed);
  for (auto& [id, image] : rec->images) {
    const Eigen::Vector3d center = refine::CameraCenter(image.cam_from_world);
    const Eigen::Quaterniond delta(Eigen::AngleAxisd(rotation_deg * M_PI / 180, RandomUnit(rng)));
    image.cam_from_world.rotation = (delta * image.cam_from_world.rotation).normalized();
    const Eigen::Vector3d moved = center + translation * RandomUnit(rng);
    image.cam_from_world.translation = -(image.cam_from_world.rotation * moved);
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
  PerturbPoses(error.rotation_deg, error.center_percent / 100 * SceneScale(gt), seed, &rec);
  return rec;
}

}  // namespace gth::synth
