// Geometric verification of matched pairs: first against the initial relative pose (Sampson
// epipolar distance), with an essential-matrix RANSAC fallback. See VerificationOptions.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/options.h"
#include "refine/types.h"

namespace gth::refine {

// Verified matches of each pair, in the order of `matches`. Rejected pairs keep their pair and
// counts, with method kRejected and no inliers.
std::vector<VerifiedPair> VerifyMatches(const VerificationOptions& options,
                                        const colmap::Reconstruction& rec,
                                        const FeatureMap& features,
                                        const std::vector<PairMatches>& matches);

// Building blocks (exposed for tests). Points are normalised camera coordinates (undistorted,
// z = 1). The essential matrix maps image-1 points to epipolar lines in image 2:
// x2^T E x1 = 0, E = [t]x R for cam2_from_cam1 = (R, t).
Eigen::Matrix3d EssentialFromPose(const Eigen::Matrix3d& rotation,
                                  const Eigen::Vector3d& translation);
// Sampson distance of a correspondence, in normalised units.
double SampsonDistance(const Eigen::Matrix3d& essential,
                       const Eigen::Vector2d& x1,
                       const Eigen::Vector2d& x2);
// Least-squares essential matrix from >= 8 correspondences (the 8-point algorithm, with the
// two-equal-singular-values constraint enforced); false if degenerate.
bool EssentialEightPoint(const std::vector<Eigen::Vector2d>& x1,
                         const std::vector<Eigen::Vector2d>& x2,
                         Eigen::Matrix3d* essential);
// Robust re-estimation of a relative pose cam2_from_cam1 = (rotation, translation) from
// correspondences, starting at the given pose: Cauchy loss on the Sampson distance (pixels =
// normalised units * `focal`), scale halved from start_px down to end_px. With
// prior_sigma_deg > 0, a Gaussian prior ties the result to the starting pose (rotation angle and
// translation direction, sigma in degrees, as strong as one pixel of error on every match at one
// sigma): the epipolar error alone has spurious minima that explain a few dozen wrong matches.
// Updates the pose (the translation comes back with unit norm); false when the solve fails or
// the input is degenerate (fewer than 6 correspondences, zero translation).
bool RefineRelativePose(const std::vector<Eigen::Vector2d>& x1,
                        const std::vector<Eigen::Vector2d>& x2,
                        double focal,
                        double start_px,
                        double end_px,
                        double prior_sigma_deg,
                        Eigen::Matrix3d* rotation,
                        Eigen::Vector3d* translation);
// Cheirality of correspondences under cam2_from_cam1 = (rotation, translation): each one is
// triangulated (two-ray least squares) and counted in front when its depth is positive in both
// cameras. Correspondences whose rays meet at less than `min_angle_deg` (points near infinity,
// or a pure rotation) have no reliable depth sign and are not counted. Returns the fraction in
// front among the counted ones, and sets *num_counted (optional); 1 when none is counted.
double FractionInFront(const std::vector<Eigen::Vector2d>& x1,
                       const std::vector<Eigen::Vector2d>& x2,
                       const Eigen::Matrix3d& rotation,
                       const Eigen::Vector3d& translation,
                       double min_angle_deg,
                       int* num_counted = nullptr);
// The relative pose cam2_from_cam1 of an essential matrix: of its four decompositions, the one
// that puts the most correspondences (rays meeting at >= 1 degree) in front of both cameras;
// the translation has unit norm. False when no correspondence is counted in front.
bool RelativePoseFromEssential(const Eigen::Matrix3d& essential,
                               const std::vector<Eigen::Vector2d>& x1,
                               const std::vector<Eigen::Vector2d>& x2,
                               Eigen::Matrix3d* rotation,
                               Eigen::Vector3d* translation);
// RANSAC around EssentialEightPoint. `max_error` is a Sampson distance in normalised units.
// Returns the inlier mask of the best model (refined on its inliers), all false on failure.
std::vector<char> RansacEssential(const std::vector<Eigen::Vector2d>& x1,
                                  const std::vector<Eigen::Vector2d>& x2,
                                  double max_error,
                                  double confidence,
                                  int min_iterations,
                                  int max_iterations,
                                  uint64_t seed,
                                  Eigen::Matrix3d* essential = nullptr);

}  // namespace gth::refine
