// Reprojection residual for Ceres (auto-diff). Internal to gth_refine (pulls in Ceres); tests
// that include it link Ceres themselves.
//
// Parameter blocks, in this order:
//   rotation     4  cam_from_world quaternion in Eigen's storage order (x, y, z, w), unit norm
//                   (kept so by ceres::EigenQuaternionManifold)
//   translation  3  cam_from_world translation
//   point        3  point_in_world
//   camera       N  the COLMAP parameter vector of the image's camera model (camera_models.h)
// Residual: projected - observed, 2 values in pixels.
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>
#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "core/check.h"
#include "refine/camera_models.h"

namespace gth::refine {

template <colmap::CameraModelId kModel>
class ReprojectionError {
 public:
  explicit ReprojectionError(const Eigen::Vector2d& observed) : observed_(observed) {}

  template <typename T>
  bool operator()(const T* const rotation,
                  const T* const translation,
                  const T* const point,
                  const T* const camera,
                  T* residuals) const {
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_world_rotation(rotation);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> cam_from_world_translation(translation);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> point_in_world(point);
    const Eigen::Matrix<T, 3, 1> point_in_cam =
        cam_from_world_rotation * point_in_world + cam_from_world_translation;
    // Behind (or on) the camera plane: no valid projection. Ceres treats a false return as a
    // failed evaluation and rejects the step that led here.
    if (!(point_in_cam[2] > T(1e-12))) return false;
    const T u = point_in_cam[0] / point_in_cam[2];
    const T v = point_in_cam[1] / point_in_cam[2];
    T x, y;
    NormalizedToPixel(kModel, camera, u, v, &x, &y);
    residuals[0] = x - T(observed_.x());
    residuals[1] = y - T(observed_.y());
    return true;
  }

 private:
  Eigen::Vector2d observed_;
};

// Number of COLMAP parameters of each supported model (compile-time, for the auto-diff sizes;
// inline: the header is included by more than one translation unit).
template <colmap::CameraModelId kModel>
inline constexpr int kNumCameraParams = 0;
template <>
inline constexpr int kNumCameraParams<colmap::CameraModelId::kSimplePinhole> = 3;
template <>
inline constexpr int kNumCameraParams<colmap::CameraModelId::kPinhole> = 4;
template <>
inline constexpr int kNumCameraParams<colmap::CameraModelId::kSimpleRadial> = 4;
template <>
inline constexpr int kNumCameraParams<colmap::CameraModelId::kRadial> = 5;
template <>
inline constexpr int kNumCameraParams<colmap::CameraModelId::kOpenCV> = 8;

// The cost function for an observation in a camera of `model`; the caller owns it (or hands it to
// a ceres::Problem). Unsupported models are a programmer error here (CheckCameraSupported runs
// first).
inline ceres::CostFunction* CreateReprojectionError(colmap::CameraModelId model,
                                                    const Eigen::Vector2d& observed) {
  using colmap::CameraModelId;
#define GTH_REPROJECTION_CASE(id)                                             \
  case id:                                                                    \
    return new ceres::AutoDiffCostFunction<ReprojectionError<id>, 2, 4, 3, 3, \
                                           kNumCameraParams<id>>(             \
        new ReprojectionError<id>(observed));
  switch (model) {
    GTH_REPROJECTION_CASE(CameraModelId::kSimplePinhole)
    GTH_REPROJECTION_CASE(CameraModelId::kPinhole)
    GTH_REPROJECTION_CASE(CameraModelId::kSimpleRadial)
    GTH_REPROJECTION_CASE(CameraModelId::kRadial)
    GTH_REPROJECTION_CASE(CameraModelId::kOpenCV)
    default:
      break;
  }
#undef GTH_REPROJECTION_CASE
  GTH_CHECK(false) << "no reprojection cost for camera model id " << static_cast<int>(model);
  return nullptr;
}

// Soft prior of a pose on the initial model: the rotation's angle-axis difference divided by
// `rotation_sigma_rad` and the camera centre's difference divided by `position_sigma` (model
// units); 6 residuals over the rotation (x, y, z, w) and translation blocks. Priors on the centre
// rather than on the translation, so that a rotation change does not move the camera.
class PosePriorError {
 public:
  PosePriorError(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& center,
                 double rotation_sigma_rad, double position_sigma)
      : rotation_(rotation.normalized()),
        center_(center),
        rotation_weight_(1 / rotation_sigma_rad),
        position_weight_(1 / position_sigma) {}

  template <typename T>
  bool operator()(const T* const rotation, const T* const translation, T* residuals) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(rotation);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(translation);
    const Eigen::Quaternion<T> delta = q * rotation_.conjugate().cast<T>();
    const T wxyz[4] = {delta.w(), delta.x(), delta.y(), delta.z()};
    ceres::QuaternionToAngleAxis(wxyz, residuals);
    const Eigen::Matrix<T, 3, 1> center = -(q.conjugate() * t);
    for (int i = 0; i < 3; ++i) {
      residuals[i] *= T(rotation_weight_);
      residuals[3 + i] = T(position_weight_) * (center[i] - T(center_[i]));
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Quaterniond& rotation,
                                     const Eigen::Vector3d& center, double rotation_sigma_rad,
                                     double position_sigma) {
    return new ceres::AutoDiffCostFunction<PosePriorError, 6, 4, 3>(
        new PosePriorError(rotation, center, rotation_sigma_rad, position_sigma));
  }

 private:
  Eigen::Quaterniond rotation_;
  Eigen::Vector3d center_;
  double rotation_weight_, position_weight_;
};

// Soft prior of one focal-length parameter: log(f / prior) / relative_sigma (a relative error,
// the same for a zoom in as for a zoom out). One residual over the camera block; `index` is the
// focal parameter's position in it.
class FocalPriorError : public ceres::CostFunction {
 public:
  FocalPriorError(int num_params, int index, double prior, double relative_sigma)
      : index_(index), log_prior_(std::log(prior)), weight_(1 / relative_sigma) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(num_params);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double f = parameters[0][index_];
    if (!(f > 0)) return false;
    residuals[0] = weight_ * (std::log(f) - log_prior_);
    if (jacobians && jacobians[0]) {
      for (int i = 0; i < parameter_block_sizes()[0]; ++i) jacobians[0][i] = 0;
      jacobians[0][index_] = weight_ / f;
    }
    return true;
  }

 private:
  int index_;
  double log_prior_, weight_;
};

}  // namespace gth::refine
