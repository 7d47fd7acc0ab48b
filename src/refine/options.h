// Options of every refinement stage, each with documented defaults and a Check() that throws
// gth::Error naming the offending option ("refine: sift.max_num_features must be > 0 (got 0)").
//
// Pixel thresholds are in pixels of the model's cameras (the resolution in cameras.txt/bin), not
// of the image files, which may differ by a uniform scale factor.
#pragma once

#include <cstdint>
#include <string>

namespace gth::refine {

// Which image pairs are matched (SelectPairs). Each image gets its `num_pose_neighbors` nearest
// cameras (by centre distance, ties broken by viewing angle) among those whose optical axes are
// within `max_view_angle_deg`, plus its `num_similar_images` most similar images by a
// visual-word histogram of its SIFT descriptors. The union of both lists is matched.
struct PairSelectionOptions {
  int num_pose_neighbors = 8;       // >= 0
  double max_view_angle_deg = 100;  // (0, 180]
  int num_similar_images = 4;       // >= 0
  int vocabulary_size = 64;         // visual words for the similarity histogram, >= 2
  int vocabulary_sample = 20000;    // descriptors sampled (over all images) to build it, >= 100
  uint64_t seed = 7;                // k-means initialisation
  void Check() const;
};

// SIFT detection with OpenCV (cv::SIFT), on the grayscale image.
struct SiftOptions {
  int max_num_features = 8192;       // strongest kept per image, > 0
  int max_image_size = 3200;         // longer side; larger images are downscaled for detection, > 0
  int num_octave_layers = 3;         // > 0
  double contrast_threshold = 0.02;  // OpenCV's contrastThreshold (its default is 0.04), > 0
  double edge_threshold = 10;        // > 0
  double sigma = 1.6;                // > 0
  bool root_sift = true;             // L1-normalise and square-root the descriptors (RootSIFT)
  void Check() const;
};

// Descriptor matching with FLANN (randomised kd-trees), Lowe's ratio test and a mutual check.
struct MatchingOptions {
  double max_ratio = 0.85;   // nearest / second-nearest distance, (0, 1]
  bool cross_check = true;   // keep a match only if it is the best in both directions
  int flann_trees = 4;       // > 0
  int flann_checks = 32;     // leaves visited per query, > 0
  int min_num_matches = 15;  // pairs with fewer raw matches are not verified, >= 0
  // Seeds the random generators FLANN's kd-trees draw from (the calling thread's cv::theRNG()
  // and std::rand()), so the matches do not depend on what ran before in the process.
  unsigned seed = 1;
  void Check() const;
};

// Geometric verification of each matched pair, in up to three steps:
//  1. Against the initial relative pose: a match is an inlier when its Sampson epipolar distance
//     is under `initial_pose_max_error_px`; accepted when that explains at least
//     `initial_pose_min_inlier_ratio` of the matches.
//  2. Otherwise (the initial pose is degrees off), the relative pose is re-estimated starting
//     from the initial one: robust (Cauchy) minimisation of the Sampson distances with the loss
//     scale halved from `refine_start_error_px` down to `ransac_max_error_px` (graduated
//     non-convexity), tied to the initial pose by a prior of `refine_prior_sigma_deg`, and
//     inliers counted at `ransac_max_error_px`. Of those inliers whose rays meet at >= 1 degree,
//     at least `refine_min_front_ratio` must triangulate in front of both cameras: a spurious
//     minimum that fits wrong matches (repeated structure) puts a good part of them behind.
//  3. If that fails too, an essential matrix is estimated by RANSAC (normalised 8-point).
// Steps 2 and 3 must reach `min_num_inliers` and `min_inlier_ratio`.
struct VerificationOptions {
  double initial_pose_max_error_px = 4.0;      // > 0
  double initial_pose_min_inlier_ratio = 0.6;  // [0, 1]
  bool refine_initial_pose = true;             // step 2
  double refine_start_error_px = 64;           // >= ransac_max_error_px
  double refine_prior_sigma_deg = 5;           // prior on the initial pose, 0 = none, >= 0
  double refine_min_front_ratio = 0.95;        // cheirality of the re-fit's inliers, [0, 1]
  double ransac_max_error_px = 4.0;            // Sampson distance (COLMAP: 4 px), > 0
  double ransac_confidence = 0.9999;           // (0, 1)
  int ransac_min_iterations = 50;              // > 0
  int ransac_max_iterations = 2000;            // >= ransac_min_iterations
  int min_num_inliers = 15;                    // a pair with fewer inliers is rejected, >= 8
  double min_inlier_ratio = 0.2;               // inliers / matches for RANSAC results, [0, 1]
  uint64_t seed = 11;                          // RANSAC sampling (per pair: seed + pair index)
  void Check() const;
};

// Multi-view triangulation (DLT over all observations of a track) from the current poses.
// An observation is kept when its reprojection error is under
//   max(max_reproj_error_px, adaptive_factor * median error over all candidate observations),
// so that triangulating from poses that are degrees off still keeps the (consistent) tracks the
// bundle adjustment needs; the adjustment's outlier rounds then bring the threshold down.
struct TriangulationOptions {
  int min_track_length = 2;          // observations needed for a point, >= 2
  double min_angle_deg = 1.0;        // largest ray angle of a point, > 0
  double max_reproj_error_px = 4.0;  // > 0
  double adaptive_factor = 3.0;      // 0 disables the adaptive threshold, >= 0
  void Check() const;
};

enum class LossType { kTrivial, kHuber, kCauchy };
// "trivial", "huber", "cauchy"; ParseLossType throws gth::Error for anything else.
const char* LossTypeName(LossType type);
LossType ParseLossType(const std::string& name);

// Ceres bundle adjustment of poses, points and (optionally) intrinsics. Runs `num_rounds` solves;
// after each, observations with reprojection error over
//   max(max_reproj_error_px, adaptive_factor * median error)
// are removed (and points left with fewer than two observations or a ray angle under
// `min_angle_deg`). The robust loss scale of a round is max(loss_scale_px, median error).
struct BundleAdjustmentOptions {
  LossType loss = LossType::kCauchy;
  double loss_scale_px = 1.0;  // > 0
  bool refine_focal_length = true;
  bool refine_principal_point = false;
  bool refine_radial_distortion = false;  // radial terms (k / k1, k2); OPENCV's p1, p2 are held
  int num_rounds = 4;                     // >= 1
  double max_reproj_error_px = 4.0;       // > 0
  double adaptive_factor = 3.0;           // >= 0
  double min_angle_deg = 1.0;             // >= 0
  int max_num_iterations = 100;           // per round, > 0
  double function_tolerance = 1e-6;       // > 0
  double gradient_tolerance = 1e-10;      // > 0
  double parameter_tolerance = 1e-8;      // > 0
  int num_threads = -1;                   // <= 0: gth::NumThreads()
  void Check() const;
};

struct RefineOptions {
  PairSelectionOptions pairs;
  SiftOptions sift;
  MatchingOptions matching;
  VerificationOptions verification;
  TriangulationOptions triangulation;
  BundleAdjustmentOptions bundle_adjustment;

  // All cameras with the same model and size become one shared camera (parameters averaged)
  // before the adjustment; otherwise the model's own camera assignment is kept (one camera per
  // image gives per-image intrinsics).
  bool shared_intrinsics = false;
  // Cameras without a distortion term get one (starting at zero) when
  // bundle_adjustment.refine_radial_distortion is set: SIMPLE_PINHOLE -> SIMPLE_RADIAL,
  // PINHOLE -> OPENCV (k1, k2 refined, p1 = p2 = 0 held).
  bool add_radial_distortion = true;
  // A frame with fewer triangulated observations is not adjusted and keeps its initial pose.
  int min_observations_per_image = 20;  // >= 1
  // After the first adjustment, all tracks are triangulated again from the refined poses with
  // the final thresholds and adjusted once more (recovers tracks the initial poses rejected).
  bool retriangulate = true;
  void Check() const;
};

}  // namespace gth::refine
