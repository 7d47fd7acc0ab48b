#include "refine/camera_models.h"

#include <cmath>

#include "core/check.h"

namespace gth::refine {

using colmap::CameraModelId;

namespace {
// COLMAP's name where the id is one of its models, the number otherwise.
std::string ModelLabel(CameraModelId model) {
  if (colmap::CameraModelFromId(static_cast<int>(model))) return colmap::CameraModelName(model);
  return "id " + std::to_string(static_cast<int>(model));
}
}  // namespace

CameraModelInfo GetCameraModelInfo(CameraModelId model) {
  CameraModelInfo info;
  info.supported = true;
  switch (model) {
    case CameraModelId::kSimplePinhole:
      info.name = "SIMPLE_PINHOLE";
      info.num_params = 3;
      info.focal_idx = {0};
      info.principal_point_idx = {1, 2};
      break;
    case CameraModelId::kPinhole:
      info.name = "PINHOLE";
      info.num_params = 4;
      info.focal_idx = {0, 1};
      info.principal_point_idx = {2, 3};
      break;
    case CameraModelId::kSimpleRadial:
      info.name = "SIMPLE_RADIAL";
      info.num_params = 4;
      info.focal_idx = {0};
      info.principal_point_idx = {1, 2};
      info.extra_idx = {3};
      info.radial_idx = {3};
      break;
    case CameraModelId::kRadial:
      info.name = "RADIAL";
      info.num_params = 5;
      info.focal_idx = {0};
      info.principal_point_idx = {1, 2};
      info.extra_idx = {3, 4};
      info.radial_idx = {3, 4};
      break;
    case CameraModelId::kOpenCV:
      info.name = "OPENCV";
      info.num_params = 8;
      info.focal_idx = {0, 1};
      info.principal_point_idx = {2, 3};
      info.extra_idx = {4, 5, 6, 7};
      info.radial_idx = {4, 5};
      break;
    default:
      info = CameraModelInfo();
      break;
  }
  return info;
}

Eigen::Vector2d PixelToNormalized(const colmap::Camera& camera, const Eigen::Vector2d& pixel) {
  const double* p = camera.params.data();
  double fx, fy, cx, cy;
  if (camera.model_id == CameraModelId::kPinhole || camera.model_id == CameraModelId::kOpenCV) {
    fx = p[0], fy = p[1], cx = p[2], cy = p[3];
  } else {
    fx = fy = p[0], cx = p[1], cy = p[2];
  }
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  if (GetCameraModelInfo(camera.model_id).extra_idx.empty()) return distorted;

  // Newton on D(x) = distorted with a central-difference Jacobian; starts from the distorted
  // point, which is within a few percent of the answer for any sane lens.
  Eigen::Vector2d x = distorted;
  auto distort = [&](const Eigen::Vector2d& in) {
    Eigen::Vector2d out;
    DistortNormalized(camera.model_id, p, in.x(), in.y(), &out.x(), &out.y());
    return out;
  };
  for (int iter = 0; iter < 50; ++iter) {
    const Eigen::Vector2d residual = distort(x) - distorted;
    if (residual.squaredNorm() < 1e-28) break;
    constexpr double kStep = 1e-7;
    Eigen::Matrix2d jacobian;
    for (int c = 0; c < 2; ++c) {
      Eigen::Vector2d plus = x, minus = x;
      plus[c] += kStep;
      minus[c] -= kStep;
      jacobian.col(c) = (distort(plus) - distort(minus)) / (2 * kStep);
    }
    const double det = jacobian.determinant();
    if (!(std::abs(det) > 1e-12)) break;  // past the fold of the distortion: give up there
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    x -= step;
    if (!x.allFinite()) return distorted;
    if (step.squaredNorm() < 1e-30) break;
  }
  return x;
}

bool ProjectPoint(const colmap::Camera& camera,
                  const colmap::Rigid3d& cam_from_world,
                  const Eigen::Vector3d& point_in_world,
                  Eigen::Vector2d* pixel,
                  double min_depth) {
  const Eigen::Vector3d point_in_cam = cam_from_world * point_in_world;
  if (!(point_in_cam.z() > min_depth)) return false;
  const double u = point_in_cam.x() / point_in_cam.z();
  const double v = point_in_cam.y() / point_in_cam.z();
  NormalizedToPixel(camera.model_id, camera.params.data(), u, v, &pixel->x(), &pixel->y());
  return true;
}

double MeanFocalLength(const colmap::Camera& camera) {
  const CameraModelInfo info = GetCameraModelInfo(camera.model_id);
  if (info.focal_idx.empty()) return camera.params.empty() ? 1.0 : camera.params[0];
  double sum = 0;
  for (int i : info.focal_idx) sum += camera.params[i];
  return sum / info.focal_idx.size();
}

Eigen::Vector3d CameraCenter(const colmap::Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().translation;
}

Eigen::Vector3d ViewingDirection(const colmap::Rigid3d& cam_from_world) {
  return cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

void CheckCameraSupported(const colmap::Camera& camera) {
  const CameraModelInfo info = GetCameraModelInfo(camera.model_id);
  GTH_USER_CHECK(info.supported)
      << "camera " << camera.camera_id << ": model " << ModelLabel(camera.model_id)
      << " is not supported by refine (use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or "
         "OPENCV)";
  GTH_USER_CHECK(static_cast<int>(camera.params.size()) == info.num_params)
      << "camera " << camera.camera_id << ": model " << info.name << " needs " << info.num_params
      << " parameters, has " << camera.params.size();
  for (double value : camera.params) {
    GTH_USER_CHECK(std::isfinite(value))
        << "camera " << camera.camera_id << ": parameter is not finite";
  }
  for (int i : info.focal_idx) {
    GTH_USER_CHECK(camera.params[i] > 0) << "camera " << camera.camera_id << ": focal length "
                                         << camera.params[i] << " is not positive";
  }
  GTH_USER_CHECK(camera.width > 0 && camera.height > 0)
      << "camera " << camera.camera_id << ": image size " << camera.width << "x" << camera.height
      << " is not positive";
}

}  // namespace gth::refine
