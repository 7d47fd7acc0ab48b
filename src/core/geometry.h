// Geometry shared by the pipeline and the evaluation code: similarity transforms, the Umeyama
// least-squares alignment, rotation angles and robust statistics.
//
// Conventions: poses are Eigen::Isometry3d named target_from_source; a camera pose is
// world_from_cam (its translation is the camera centre in world coordinates). Angles returned in
// degrees carry a _deg suffix.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <vector>

namespace gth {

// Similarity transform b_from_a: x_b = scale * rotation * x_a + translation.
struct Sim3d {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  // Maps a camera pose a_from_cam to b_from_cam: the centre is transformed, the orientation is
  // rotated, and the camera itself is not scaled (evo's `Trajectory.scale` + `transform`).
  Eigen::Isometry3d TransformPose(const Eigen::Isometry3d& a_from_cam) const;
  Sim3d Inverse() const;
  Eigen::Matrix4d ToMatrix() const;
};

// Least-squares similarity (Umeyama 1991) dst ~ S * src over corresponding points:
// argmin_{s,R,t} sum_i |dst_i - (s R src_i + t)|^2 with det(R) = +1. With estimate_scale false,
// s = 1 (a rigid fit, the Kabsch solution). Returns nullopt when the rotation is not determined:
// fewer than 3 points, sizes that differ, or source/target points that do not span at least a line
// pair (the cross-covariance has rank < 2, e.g. coincident or collinear points).
std::optional<Sim3d> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst,
                                         bool estimate_scale = true);

// The rotation nearest to m in the Frobenius norm (SVD, det +1): rounds a nearly orthonormal
// matrix, and gives the chordal mean of rotations from their sum.
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);

// Rotation angle of R in [0, 180] degrees, computed as 2 atan2(|q.vec|, |q.w|) from the unit
// quaternion (accurate near 0 and 180, unlike acos((trace - 1) / 2)).
double RotationAngleDeg(const Eigen::Matrix3d& rotation);
// Angle between two directions in [0, 180] degrees (atan2 of cross and dot). Either vector of
// zero length gives NaN.
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Rotation about a unit axis, radians (test and synthetic-data helper).
Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_rad);

// Statistics of a list; all return NaN on an empty list. Median of an even count is the mean of
// the two middle values (numpy's median).
double Mean(const std::vector<double>& values);
double Median(std::vector<double> values);
double Rmse(const std::vector<double>& values);  // sqrt(mean(v^2))
double Max(const std::vector<double>& values);
// RMS distance of points from their centroid (a scene's scale from its camera centres); 0 for
// none.
double RmsSpread(const std::vector<Eigen::Vector3d>& points);

}  // namespace gth
