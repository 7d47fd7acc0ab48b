// Camera pose metrics against ground truth (docs/evaluation.md §2).
//
// Trajectory metrics (evo's `ape` and `rpe` as the GoToHunt evaluation calls them):
//  * The predicted camera centres are aligned onto the GT centres with an Umeyama Sim(3)
//    (align=True, correct_scale=True); every metric is then in GT units.
//  * ATE = RMSE over frames of |C_gt - S(C_pred)| (evo APE, translation part). Mean, median and
//    max are reported too.
//  * Absolute rotation error per frame = angle(R_gt^T R_S R_pred) (world_from_cam rotations).
//  * RPE between frames i and i+delta (delta = 1, every i): with Q = GT and P = aligned prediction
//    world_from_cam poses, E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j); RPE-trans = |t(E)|, RPE-rot =
//    angle(R(E)) in degrees. The paper protocol (evo) reports the RMSE of both; the issue asks for
//    the mean angle: both are given, as rpe_rot_rmse_deg (the protocol's number) and
//    rpe_rot_mean_deg.
//
// Relative pose metrics over all frame pairs i < j (the CO3D metric VGGT reports):
//  * The relative pose of a pair is cam_j_from_cam_i = cam_j_from_world * world_from_cam_i, which
//    does not depend on the world frame or scale of either model, so no alignment is needed.
//    (For pairs that include the first frame this equals vggt_arch 9.6's inv(E_i) E_j after its
//    alignment to the first camera.)
//  * RRE = angle(R_gt^T R_pred) of the relative rotations; RTE = angle between the relative
//    translation directions, sign-ambiguous: min(theta, 180 - theta).
//  * Pair error = max(RRE, RTE); AUC@tau = mean over pairs of the cumulative histogram of the
//    errors in integer-degree bins [0,1), ..., [tau-1, tau], i.e. (tau - floor(e)) / tau for
//    e <= tau (the last bin closed) and 0 above.
//  * A pair with an unregistered image is a failure: RRE = RTE = 180 (counted in every
//    denominator). A GT pair with (near) zero baseline has no translation direction: it is left
//    out of RTE statistics and RTA, and its AUC error is the RRE alone.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/geometry.h"

namespace gth::eval {

struct TrajectoryMetricsOptions {
  // Umeyama-align the predicted camera centres onto the GT centres (evo align=True).
  bool align = true;
  // Estimate the scale too: Sim(3) (evo correct_scale=True); false gives SE(3).
  bool correct_scale = true;
  // RPE frame offset (evo delta = 1 frame, all pairs (i, i + delta)).
  int rpe_delta = 1;
  // Throws gth::Error naming the option.
  void Check() const;
};

struct TrajectoryMetrics {
  // False when the alignment could not be computed (fewer than 3 frames or degenerate centres);
  // `invalid_reason` says why and every number below is NaN.
  bool valid = false;
  std::string invalid_reason;
  int num_frames = 0;
  Sim3d gt_from_pred;  // the alignment applied (identity when options.align is false)
  double ate_rmse = 0, ate_mean = 0, ate_median = 0, ate_max = 0;
  double rot_mean_deg = 0, rot_median_deg = 0, rot_max_deg = 0, rot_rmse_deg = 0;
  int rpe_pairs = 0;
  double rpe_trans_rmse = 0, rpe_trans_mean = 0;
  double rpe_rot_rmse_deg = 0, rpe_rot_mean_deg = 0;
  std::vector<double> position_errors;      // per frame, GT units
  std::vector<double> rotation_errors_deg;  // per frame
  std::vector<double> rpe_trans_errors;     // per pair (i, i + delta)
  std::vector<double> rpe_rot_errors_deg;
};

// `gt` and `pred` are world_from_cam poses of the same frames in the same order (consecutive in
// that order for RPE). Sizes must match (checked).
TrajectoryMetrics ComputeTrajectoryMetrics(const std::vector<Eigen::Isometry3d>& gt,
                                           const std::vector<Eigen::Isometry3d>& pred,
                                           const TrajectoryMetricsOptions& options = {});

struct RelativePoseOptions {
  // RRA@t / RTA@t: fraction of pairs with RRE (RTE) below t degrees.
  std::vector<double> accuracy_thresholds_deg = {5, 15, 30};
  // AUC@t thresholds, integer degrees (vggt_arch 9.6: 30, 15, 5, 3).
  std::vector<int> auc_thresholds_deg = {30, 15, 5, 3};
  // A GT pair whose baseline is below this fraction of the GT centres' RMS radius has no
  // translation direction.
  double min_baseline_fraction = 1e-6;
  void Check() const;
};

struct PairError {
  int i = 0, j = 0;          // frame indices, i < j
  bool registered = false;   // both frames have a predicted pose
  bool has_baseline = true;  // GT baseline long enough for RTE
  double rre_deg = 180;
  double rte_deg = 180;    // NaN when !has_baseline
  double error_deg = 180;  // max(rre, rte), or rre alone without a baseline
};

struct RelativePoseMetrics {
  int num_pairs = 0;             // all pairs i < j of the GT frames
  int num_registered_pairs = 0;  // pairs with both frames registered
  std::vector<PairError> pairs;
  // Means and medians over pairs with both frames registered (RTE: with a baseline too).
  double rre_mean_deg = 0, rre_median_deg = 0, rte_mean_deg = 0, rte_median_deg = 0;
  // Over all pairs (unregistered = failure), keyed by threshold.
  std::map<double, double> rra, rta;
  std::map<int, double> auc;
  // The same over registered pairs only.
  std::map<double, double> rra_registered, rta_registered;
  std::map<int, double> auc_registered;
};

// `gt`: world_from_cam of every GT frame; `pred`: the same frames, nullopt where unregistered.
RelativePoseMetrics ComputeRelativePoseMetrics(
    const std::vector<Eigen::Isometry3d>& gt,
    const std::vector<std::optional<Eigen::Isometry3d>>& pred,
    const RelativePoseOptions& options = {});

// AUC@threshold (integer degrees) of a list of pair errors in degrees, as defined above. NaN
// errors count as failures. Empty list: NaN.
double PoseAuc(const std::vector<double>& errors_deg, int threshold_deg);
// Fraction of values strictly below the threshold (NaN counts as above). Empty list: NaN.
double FractionBelow(const std::vector<double>& values, double threshold);

}  // namespace gth::eval
