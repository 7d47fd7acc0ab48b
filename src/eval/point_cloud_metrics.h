// Point-cloud metrics (docs/evaluation.md §3, the StreamVGGT / CUT3R protocol):
//
//   1. GT points: GT depth resized (nearest) to the prediction resolution, intrinsics scaled,
//      back-projected with the GT pose and expressed in GT camera-0 coordinates; the predicted
//      world points expressed in predicted camera-0 coordinates. Mask = GT depth > 0; no
//      prediction confidence filter.
//   2. Scale alignment over every masked point of every view: subtract the median z (z only) of
//      each cloud separately; the scale of a cloud is the median distance to its per-axis median
//      centre; pred *= gt_scale / clip(pred_scale, 1e-3, 1e3), about the origin.
//   3. Centre crop 224 x 224 per view (rows H/2 +- 112, columns W/2 +- 112), masked and finite
//      points only. No Umeyama.
//   4. Point-to-point ICP pred -> GT, correspondence threshold 0.1, identity start, at most 30
//      iterations, stop when fitness and inlier RMSE both change by < 1e-6 (Open3D's defaults).
//   5. Normals by PCA of the 30 nearest neighbours (the point itself included).
//   6. Accuracy = mean over predicted points of the distance to the nearest GT point;
//      Completeness = mean over GT points of the distance to the nearest predicted point;
//      Normal consistency = (mean |n_gt[nn] . n_pred| over pred + mean |n_pred[nn] . n_gt| over
//      GT) / 2. Medians likewise; Chamfer = (Acc + Comp) / 2.
// Nearest neighbours are exact (FLANN single k-d tree, eps = 0).
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "core/geometry.h"

namespace gth::eval {

// Exact nearest-neighbour search over a fixed set of 3-D points (FLANN k-d tree). Searches run
// on gth::NumThreads() threads.
class KdTree {
 public:
  explicit KdTree(const std::vector<Eigen::Vector3d>& points);
  ~KdTree();
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  int size() const { return num_points_; }
  // Nearest point for each query: its index and Euclidean distance. Needs size() > 0.
  void Nearest(const std::vector<Eigen::Vector3d>& queries,
               std::vector<int>* indices,
               std::vector<double>* distances) const;
  // The min(k, size()) nearest points of every query, closest first; row q of the result holds
  // query q's indices.
  std::vector<std::vector<int>> Knn(const std::vector<Eigen::Vector3d>& queries, int k) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int num_points_ = 0;
};

// Unit normals by PCA: the eigenvector of the smallest eigenvalue of the covariance of each
// point's `knn` nearest neighbours (itself included). Sign is arbitrary (the metrics use |dot|).
// Fewer than 3 neighbours, or a neighbourhood with no spread, gives (0, 0, 1) (Open3D's choice).
std::vector<Eigen::Vector3d> EstimateNormalsPca(const std::vector<Eigen::Vector3d>& points,
                                                int knn = 30);

struct IcpOptions {
  double max_correspondence_distance = 0.1;  // GT units (metres for the benchmarks)
  int max_iterations = 30;
  double relative_fitness = 1e-6;
  double relative_rmse = 1e-6;
  void Check() const;
};

struct IcpResult {
  Eigen::Isometry3d target_from_source = Eigen::Isometry3d::Identity();
  double fitness = 0;      // fraction of source points with a target point within the threshold
  double inlier_rmse = 0;  // RMSE of those correspondences
  int iterations = 0;
  bool converged = false;  // stopped by the relative criteria before max_iterations
};

// Point-to-point ICP (rigid, no scale) from `init`. Each iteration matches every transformed
// source point to its nearest target point, keeps pairs closer than the threshold, and composes
// the Kabsch fit of those pairs onto the transform.
IcpResult IcpPointToPoint(const std::vector<Eigen::Vector3d>& source,
                          const std::vector<Eigen::Vector3d>& target,
                          const KdTree& target_tree,
                          const IcpOptions& options = {},
                          const Eigen::Isometry3d& init = Eigen::Isometry3d::Identity());

// Step 2: the median-z shift of each cloud and the scale applied to the prediction.
struct MedianNormalization {
  double gt_z_shift = 0;    // subtracted from GT z
  double pred_z_shift = 0;  // subtracted from pred z, before scaling
  double gt_scale = 1, pred_scale = 1;
  double pred_multiplier = 1;  // gt_scale / clip(pred_scale)
  Eigen::Vector3d ApplyGt(const Eigen::Vector3d& p) const;
  Eigen::Vector3d ApplyPred(const Eigen::Vector3d& p) const;
};
// Both clouds must be non-empty; non-finite points are ignored.
MedianNormalization ComputeMedianNormalization(const std::vector<Eigen::Vector3d>& pred,
                                               const std::vector<Eigen::Vector3d>& gt,
                                               double min_pred_scale = 1e-3,
                                               double max_pred_scale = 1e3);

struct PointCloudEvalOptions {
  bool median_normalize = true;  // step 2 (off: the clouds are already in one frame and scale)
  double min_pred_scale = 1e-3, max_pred_scale = 1e3;
  bool icp = true;  // step 4
  IcpOptions icp_options;
  int normal_knn = 30;  // step 5
  // Step 3 (depth views only): crop size in pixels; <= 0 keeps the whole image.
  int crop_size = 224;
  void Check() const;
};

struct PointCloudMetrics {
  int num_pred = 0, num_gt = 0;
  double accuracy_mean = 0, accuracy_median = 0;
  double completeness_mean = 0, completeness_median = 0;
  double nc_mean = 0, nc_median = 0;  // (pred side + GT side) / 2
  double nc_pred_mean = 0, nc_gt_mean = 0;
  double chamfer = 0;  // (accuracy_mean + completeness_mean) / 2
  MedianNormalization normalization;
  bool icp_run = false;
  IcpResult icp;
};

// Step 6 only: both clouds already aligned. Both must be non-empty (gth::Error otherwise).
PointCloudMetrics ComputePointCloudMetrics(const std::vector<Eigen::Vector3d>& pred,
                                           const std::vector<Eigen::Vector3d>& gt,
                                           int normal_knn = 30);

// Steps 2, 4, 5, 6 on two clouds (in any frames when median_normalize and ICP are on; the ICP
// only fixes what the normalisation leaves, so the clouds must roughly overlap after it).
PointCloudMetrics EvaluatePointClouds(std::vector<Eigen::Vector3d> pred,
                                      std::vector<Eigen::Vector3d> gt,
                                      const PointCloudEvalOptions& options = {});

// One view for the depth-based protocol (steps 1-6).
struct PointCloudView {
  // GT depth at GT resolution (row-major, GT units, <= 0 or non-finite = invalid) with its
  // pinhole intrinsics (pixel (u, v) integer indices: x = (u - cx) z / fx) and pose.
  int gt_width = 0, gt_height = 0;
  std::vector<float> gt_depth;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Isometry3d gt_world_from_cam = Eigen::Isometry3d::Identity();
  // Prediction: one 3-D point per pixel at the prediction resolution, in the prediction's world
  // frame, and its pose of this view.
  int pred_width = 0, pred_height = 0;
  std::vector<Eigen::Vector3d> pred_points;
  Eigen::Isometry3d pred_world_from_cam = Eigen::Isometry3d::Identity();
};

struct ProtocolClouds {
  std::vector<Eigen::Vector3d> pred, gt;  // cropped, corresponding pixel by pixel
  MedianNormalization normalization;
};
// Steps 1-3. Throws gth::Error on inconsistent view sizes.
ProtocolClouds BuildProtocolClouds(const std::vector<PointCloudView>& views,
                                   const PointCloudEvalOptions& options = {});
// Steps 1-6.
PointCloudMetrics EvaluateDepthViews(const std::vector<PointCloudView>& views,
                                     const PointCloudEvalOptions& options = {});

}  // namespace gth::eval
