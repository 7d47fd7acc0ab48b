#include "core/geometry.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

namespace gth {

namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

Eigen::Isometry3d Sim3d::TransformPose(const Eigen::Isometry3d& a_from_cam) const {
  Eigen::Isometry3d b_from_cam = Eigen::Isometry3d::Identity();
  b_from_cam.linear() = rotation * a_from_cam.linear();
  b_from_cam.translation() = (*this) * Eigen::Vector3d(a_from_cam.translation());
  return b_from_cam;
}

Sim3d Sim3d::Inverse() const {
  Sim3d inv;
  inv.scale = 1.0 / scale;
  inv.rotation = rotation.transpose();
  inv.translation = -(inv.scale * (inv.rotation * translation));
  return inv;
}

Eigen::Matrix4d Sim3d::ToMatrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

std::optional<Sim3d> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst,
                                         bool estimate_scale) {
  const size_t n = src.size();
  if (n < 3 || dst.size() != n) return std::nullopt;
  Eigen::Vector3d mean_src = Eigen::Vector3d::Zero(), mean_dst = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mean_src += src[i];
    mean_dst += dst[i];
  }
  mean_src /= static_cast<double>(n);
  mean_dst /= static_cast<double>(n);
  // Cross-covariance Sigma = 1/n sum (dst_i - mu_dst)(src_i - mu_src)^T and source variance.
  Eigen::Matrix3d sigma = Eigen::Matrix3d::Zero();
  double var_src = 0;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d a = src[i] - mean_src;
    Eigen::Vector3d b = dst[i] - mean_dst;
    sigma += b * a.transpose();
    var_src += a.squaredNorm();
  }
  sigma /= static_cast<double>(n);
  var_src /= static_cast<double>(n);
  if (!(var_src > 0) || !sigma.allFinite()) return std::nullopt;

  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();  // descending
  // Rank < 2: the rotation about the common line (or everything) is free.
  if (!(d(0) > 0) || d(1) <= 1e-12 * d(0)) return std::nullopt;
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2, 2) = -1;

  Sim3d out;
  out.rotation = svd.matrixU() * s * svd.matrixV().transpose();
  out.scale = estimate_scale ? (d.asDiagonal() * s).trace() / var_src : 1.0;
  out.translation = mean_dst - out.scale * (out.rotation * mean_src);
  return out;
}

Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2, 2) = -1;
  return svd.matrixU() * s * svd.matrixV().transpose();
}

double RotationAngleDeg(const Eigen::Matrix3d& rotation) {
  Eigen::Quaterniond q(rotation);
  q.normalize();
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w())) * kRadToDeg;
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  if (a.norm() == 0 || b.norm() == 0) return kNaN;
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_rad) {
  return Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  double sum = 0;
  for (double v : values) sum += v;
  return sum / static_cast<double>(values.size());
}

double Median(std::vector<double> values) {
  if (values.empty()) return kNaN;
  const size_t n = values.size();
  std::nth_element(values.begin(), values.begin() + n / 2, values.end());
  double upper = values[n / 2];
  if (n % 2 == 1) return upper;
  double lower = *std::max_element(values.begin(), values.begin() + n / 2);
  return 0.5 * (lower + upper);
}

double Rmse(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  double sum = 0;
  for (double v : values) sum += v * v;
  return std::sqrt(sum / static_cast<double>(values.size()));
}

double Max(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  return *std::max_element(values.begin(), values.end());
}

double RmsSpread(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  double sum = 0;
  for (const Eigen::Vector3d& p : points) sum += (p - mean).squaredNorm();
  return std::sqrt(sum / static_cast<double>(points.size()));
}

}  // namespace gth
