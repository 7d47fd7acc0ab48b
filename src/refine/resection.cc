#include "refine/resection.h"

#include <Eigen/Geometry>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/geometry.h"
#include "refine/camera_models.h"

namespace gth::refine {

using colmap::point3D_t;

Resection ResectImage(const ResectionOptions& options,
                      colmap::image_t image_id,
                      const colmap::Rigid3d& prior,
                      const std::vector<VerifiedPair>& verified,
                      const FeatureMap& features,
                      const colmap::Reconstruction& rec) {
  options.Check();
  Resection out;
  out.cam_from_world = prior;
  const colmap::Camera& camera = rec.cameras.at(rec.images.at(image_id).camera_id);
  const std::vector<Eigen::Vector2d>& keypoints = features.at(image_id).keypoints;
  // Per keypoint of the image, the points its matches name, with their counts.
  std::map<uint32_t, std::map<point3D_t, int>> votes;
  for (const VerifiedPair& v : verified) {
    if (v.method == VerificationMethod::kRejected) continue;
    const bool first = v.pair.image_id1 == image_id;
    if (!first && v.pair.image_id2 != image_id) continue;
    const auto other = rec.images.find(first ? v.pair.image_id2 : v.pair.image_id1);
    if (other == rec.images.end()) continue;
    const std::vector<colmap::Point2D>& points2D = other->second.points2D;
    for (const FeatureMatch& m : v.inliers) {
      const uint32_t mine = first ? m.idx1 : m.idx2, theirs = first ? m.idx2 : m.idx1;
      if (mine >= keypoints.size() || theirs >= points2D.size()) continue;
      const point3D_t id = points2D[theirs].point3D_id;
      if (id != colmap::kInvalidPoint3DId && rec.points3D.count(id)) ++votes[mine][id];
    }
  }
  std::vector<uint32_t> keypoint_of;
  std::vector<Eigen::Vector3d> world;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> normalized;  // undistorted, focal 1: the solver needs no intrinsics
  for (const auto& [keypoint, counts] : votes) {
    auto best = counts.begin();
    for (auto it = counts.begin(); it != counts.end(); ++it)
      if (it->second > best->second) best = it;
    const Eigen::Vector3d& xyz = rec.points3D.at(best->first).xyz;
    const Eigen::Vector2d n = PixelToNormalized(camera, keypoints[keypoint]);
    keypoint_of.push_back(keypoint);
    world.push_back(xyz);
    object.emplace_back(xyz.x(), xyz.y(), xyz.z());
    normalized.emplace_back(n.x(), n.y());
  }
  out.num_correspondences = static_cast<int>(object.size());
  if (out.num_correspondences < options.min_inliers) return out;
  const cv::Mat identity = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  // OpenCV's RANSAC seeds its own generator with a constant: the same draws every call.
  if (!cv::solvePnPRansac(object, normalized, identity, cv::noArray(), rvec, tvec, false,
                          options.num_iterations, options.max_error_px / MeanFocalLength(camera),
                          0.999, inliers, cv::SOLVEPNP_AP3P) ||
      inliers.size() < 4) {
    return out;
  }
  std::vector<cv::Point3d> object_in;
  std::vector<cv::Point2d> normalized_in;
  for (int i : inliers) {
    object_in.push_back(object[i]);
    normalized_in.push_back(normalized[i]);
  }
  cv::solvePnPRefineLM(object_in, normalized_in, identity, cv::noArray(), rvec, tvec);
  cv::Mat rotation_cv;
  cv::Rodrigues(rvec, rotation_cv);
  Eigen::Matrix3d rotation;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) rotation(r, c) = rotation_cv.at<double>(r, c);
  colmap::Rigid3d pose;
  pose.rotation = Eigen::Quaterniond(NearestRotation(rotation));
  pose.translation = Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  // Inliers counted again in pixels, with the camera's own projection (distortion included).
  for (size_t i = 0; i < world.size(); ++i) {
    Eigen::Vector2d pixel;
    out.num_inliers += ProjectPoint(camera, pose, world[i], &pixel) &&
                       (pixel - keypoints[keypoint_of[i]]).norm() <= options.max_error_px;
  }
  out.rotation_change_deg = RotationAngleDeg(pose.rotation.toRotationMatrix() *
                                             prior.rotation.toRotationMatrix().transpose());
  out.ok = out.num_inliers >= options.min_inliers &&
           out.num_inliers >= options.min_inlier_ratio * out.num_correspondences &&
           out.rotation_change_deg <= options.max_rotation_change_deg;
  if (out.ok) out.cam_from_world = pose;
  return out;
}

}  // namespace gth::refine
