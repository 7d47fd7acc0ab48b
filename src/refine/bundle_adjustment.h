// Ceres bundle adjustment of a COLMAP reconstruction: poses, points and (optionally) intrinsics,
// robust reprojection residuals, the gauge fixed per connected component, points before cameras
// in the Schur ordering, and several rounds with outlier removal in between (see
// BundleAdjustmentOptions).
#pragma once

#include <map>
#include <set>
#include <string>
#include <unordered_set>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/options.h"

namespace gth::refine {

struct BundleAdjustmentRound {
  double loss_scale_px = 0;          // robust loss scale used in this solve
  double initial_rms_px = 0;         // before the solve, over the observations it used
  double final_rms_px = 0;           // after the solve, same observations
  int num_iterations = 0;            // Ceres iterations (successful + unsuccessful)
  std::string termination;           // Ceres' termination type, e.g. "CONVERGENCE"
  double outlier_threshold_px = 0;   // threshold applied after the solve (0: none)
  int num_observations_removed = 0;  // by that threshold (and the depth/angle checks)
  int num_points_removed = 0;
  int num_points_refitted = 0;       // a thinned solve's points re-fitted with the poses held
};

struct BundleAdjustmentSummary {
  bool usable = false;               // at least one solve gave a usable solution
  int num_images = 0;                // images with observations (pose in the problem)
  int num_cameras = 0;               // cameras in the problem
  int num_points = 0;                // points at the end
  int num_observations = 0;          // observations at the end
  int num_residuals = 0;             // of the first solve (2 per observation)
  int num_effective_parameters = 0;  // of the first solve (tangent-space size, fixed ones out)
  int num_iterations = 0;            // over all solves
  double initial_rms_px = 0;         // over all observations given
  double final_rms_px = 0;           // over the observations kept
  // Per connected component: the image whose pose is held and the image one of whose
  // translation coordinates is held (0 when the component needs no scale anchor).
  std::vector<std::pair<colmap::image_t, colmap::image_t>> gauge;
  std::vector<BundleAdjustmentRound> rounds;
  std::string linear_solver;
  double seconds = 0;
};

// Soft priors from the initial model (a feed-forward prediction). With priors, each adjusted pose
// is tied to its prior pose and each refined focal length to its prior focal: a weakly matched
// frame stays near where the initial model put it, and the priors fix the gauge (no pose is held,
// the solution cannot turn or rescale away from the initial model).
struct AdjustmentPriors {
  std::map<colmap::image_t, colmap::Rigid3d> cam_from_world;  // images without one: no prior
  std::map<colmap::camera_t, double> focal;                   // cameras without one: no prior
  double rotation_sigma_deg = 3;  // > 0
  double position_sigma = 1;      // camera centre, model units, > 0
  double focal_sigma = 0.05;      // relative (of log f), > 0
  // Images whose prior is a known pose (refine/pose_priors.h) and has its own sigmas (> 0).
  struct PoseSigmas {
    double rotation_deg = 0, position = 0;
  };
  std::map<colmap::image_t, PoseSigmas> pose_sigmas;
};

// Adjusts `rec` in place. Every image with at least one observation takes part; poses of
// `constant_poses` are held fixed (and count towards the gauge), and every parameter of the
// cameras in `constant_intrinsics` (given intrinsics) whatever the options refine. Points with fewer than two
// observations (e.g. a feed-forward model's single-image tracks), observations behind their
// camera and the outliers of each round are deleted, clearing the corresponding
// points2D[].point3D_id so tracks stay consistent. Cameras are shared exactly as
// the images' camera_id say. `priors` (may be null) adds the prior residuals and replaces the
// gauge fixing (constant poses stay constant either way). Never throws on degenerate geometry (no points, one image,
// co-located cameras): the summary says what happened. Throws gth::Error for invalid options or
// unsupported camera models.
BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     colmap::Reconstruction* rec,
                                     const std::set<colmap::image_t>& constant_poses = {},
                                     const AdjustmentPriors* priors = nullptr,
                                     const std::set<colmap::camera_t>& constant_intrinsics = {});

// The points a thinned solve adjusts (BundleAdjustmentOptions::thin_observations_per_image):
// tracks of two or more, longest first, each taken while one of its images has fewer than
// `per_image` observations taken; every image keeps min(per_image, its own) of them.
std::unordered_set<colmap::point3D_t> ChooseSolvePoints(const colmap::Reconstruction& rec,
                                                        int per_image);

// Reprojection errors of all observations of rec's points with tracks of >= 2 observations.
struct ReprojectionStats {
  int num_observations = 0;
  double rms_px = 0;
  double median_px = 0;
  std::map<colmap::image_t, double> image_rms_px;  // images with observations only
  std::map<colmap::image_t, int> image_observations;
};
ReprojectionStats ComputeReprojectionStats(const colmap::Reconstruction& rec);

// Lowers Ceres' glog verbosity to errors once, unless the program initialised glog itself
// (called by every entry point that runs a Ceres solve).
void QuietCeresLogging();

// Deletes a point and clears its observations' point3D_id (keeps tracks consistent).
void DeletePoint(colmap::point3D_t point3D_id, colmap::Reconstruction* rec);
// Removes all observations of `image_id` from the points (points left with < 2 observations are
// deleted). Returns the number of observations removed.
int RemoveImageObservations(colmap::image_t image_id, colmap::Reconstruction* rec);

}  // namespace gth::refine
