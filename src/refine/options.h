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
//     at least `min_front_ratio` must triangulate in front of both cameras: a spurious
//     minimum that fits wrong matches (repeated structure) puts a good part of them behind.
//  3. If that fails too (and `ransac` is set), an essential matrix is estimated by RANSAC
//     (normalised 8-point). Its relative pose counts only if it turns the pair by at most
//     `ransac_max_rotation_change_deg` against the initial one and `min_front_ratio` of its
//     inliers are in front: on lego, the RANSAC fits that passed without these checks were
//     back-to-back geometries (166 to 180 degrees from the initial pose) and 60-degree turns,
//     every match wrong.
// Steps 2 and 3 must reach `min_num_inliers` and `min_inlier_ratio`.
struct VerificationOptions {
  double initial_pose_max_error_px = 4.0;      // > 0
  double initial_pose_min_inlier_ratio = 0.6;  // [0, 1]
  bool refine_initial_pose = true;             // step 2
  double refine_start_error_px = 64;           // >= ransac_max_error_px
  double refine_prior_sigma_deg = 5;           // prior on the initial pose, 0 = none, >= 0
  double min_front_ratio = 0.95;               // cheirality of steps 2 and 3's inliers, [0, 1]
  bool ransac = true;                          // step 3
  double ransac_max_error_px = 4.0;            // Sampson distance (COLMAP: 4 px), > 0
  double ransac_confidence = 0.9999;           // (0, 1)
  int ransac_min_iterations = 50;              // > 0
  int ransac_max_iterations = 2000;            // >= ransac_min_iterations
  double ransac_max_rotation_change_deg = 20;  // > 0 (as AcceptanceOptions' change)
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

// Resection of a frame that an adjustment left without enough inlier observations (a first
// adjustment from poses degrees off removes the observations of the frames it has not turned
// yet): its pose estimated again from its first verified matches to the points the adjusted
// frames see (P3P RANSAC, then Levenberg-Marquardt on the inliers). It takes part again when at
// least `min_inliers` correspondences, and `min_inlier_ratio` of them, are within
// `max_error_px`, and the pose turned by at most `max_rotation_change_deg` from its prior; the
// acceptance (AcceptanceOptions) still judges it at the end.
struct ResectionOptions {
  bool enabled = true;
  double max_error_px = 4.0;              // > 0
  int min_inliers = 20;                   // >= 4 (as AcceptanceOptions::min_observations)
  double min_inlier_ratio = 0.25;         // [0, 1]
  int num_iterations = 1000;              // RANSAC draws, > 0
  double max_rotation_change_deg = 20;    // > 0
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
  // Thinned solves: a solve over more than `thin_above_observations` observations adjusts the
  // points ChooseSolvePoints takes for `thin_observations_per_image` an image (longest tracks
  // first), and then re-fits the others with the poses held. It bounds the cost of a solve (its
  // Schur complement grows with the tracks' lengths squared) where a pose has far more
  // observations than it needs. 0 (either): never.
  int thin_observations_per_image = 512;  // >= 0
  int64_t thin_above_observations = 300000;  // >= 0
  void Check() const;
};

// Soft priors of the initial model in every adjustment (see AdjustmentPriors). The defaults
// are robust ones for a feed-forward model, a few degrees and percent off: tight enough to hold
// a weakly matched frame and the gauge, loose enough that a frame with tens of matches is
// placed by them (one degree of rotation moves every observation by about f / 57 px).
struct PriorOptions {
  bool enabled = true;
  double rotation_sigma_deg = 3;  // > 0
  double position_sigma = 0.05;   // camera centre, times the scene scale (RMS distance of the
                                  // initial centres from their centroid), > 0
  double focal_sigma = 0.05;      // relative, > 0
  void Check() const;
};

// Which refined frames are accepted. A frame is held at its prior pose (the initial pose carried
// into the refined model's frame by the similarity of the accepted cameras) and marked with the
// reason when, after the adjustment, it has fewer than min_observations inlier observations or
// fewer than min_anchored_observations of them on points two other frames see ("few_matches"),
// an RMS reprojection error over
//   max(max_rms_px, rms_factor * median RMS of the frames) ("high_error"),
// or its rotation moved by more than max_rotation_change_deg or its centre by more than
// max_position_change times the scene scale from the initial pose ("unsupported_change": a
// feed-forward model is degrees off, a change of tens of degrees is a wrong match, e.g. a flip).
// The global check warns when the median rotation change of the accepted frames exceeds
// warn_rotation_change_deg.
struct AcceptanceOptions {
  int min_observations = 20;             // >= 1
  // Observations of points that two other adjusted frames also see: a frame whose points are
  // seen by one neighbour only forms a two-view model with it, free to turn with it. (30 let a
  // lego frame with 30 such observations turn from 5.1 to 6.0 degrees off; the weakest frame
  // that improved in the benchmark of tools/gth-refine/README.md had 37.)
  int min_anchored_observations = 35;    // >= 0
  double max_rms_px = 2.0;               // > 0
  double rms_factor = 3.0;               // >= 1
  double max_rotation_change_deg = 20;   // > 0
  double max_position_change = 0.5;      // > 0
  double warn_rotation_change_deg = 10;  // > 0
  void Check() const;
};

// Matching guided by the adjusted geometry, after the first adjustment: for every selected pair,
// a keypoint's match is searched among the keypoints of the other image within
// `max_epipolar_px` of its epipolar line, on the segment between the depths the scene's points
// have in that camera (times 1/depth_margin and depth_margin); the nearest descriptor is kept
// when it passes the ratio test against the second nearest inside that window and the match is
// mutual. Repeated structure far away along the image no longer competes, so textureless and
// repetitive scenes keep correct matches the global ratio test rejected.
struct GuidedMatchingOptions {
  bool enabled = true;
  double max_epipolar_px = 3.0;  // > 0
  double depth_margin = 1.5;     // >= 1
  double max_ratio = 0.75;       // (0, 1]
  // Point transfer: a match whose keypoint in one image already has a 3D point must land within
  // transfer_max_px of that point's projection in the other image. A pair keeps its matches when
  // at least transfer_min_checked of them have a point and transfer_min_ratio of those land
  // (the rest are dropped); otherwise it is rejected. In a geometry degrees off, the window of a
  // wide-baseline pair holds look-alikes instead of the true match (repeated structure): tens of
  // wrong matches that agree with the window but not with the points already triangulated.
  double transfer_max_px = 8;       // > 0
  int transfer_min_checked = 3;     // >= 0
  double transfer_min_ratio = 0.5;  // [0, 1]
  // Pairs: each image with its num_pose_neighbors nearest adjusted cameras (as PairSelection,
  // more of them: longer tracks tie the model together) plus the first selection's pairs.
  int num_pose_neighbors = 8;   // >= 0
  // Rounds of match, triangulate, adjust: at least min_rounds, then more, up to max_rounds, while
  // the last one turned an adjusted camera by more than min_change_deg. A frame still a fraction
  // of a degree off (about f / 57 px a degree: 19 px on lego) finds only part of its true
  // matches in 3 px windows, and each round brings it closer (lego, a drift to 8 deg and a 15%
  // squash, seed 2: r_60 0.55, 0.26, 0.12, 0.10 deg after rounds 2 to 5).
  int min_rounds = 2;           // >= 1
  int max_rounds = 5;           // >= min_rounds
  double min_change_deg = 0.1;  // >= 0
  void Check() const;
};

// One camera for several images (ShareIntrinsics).
enum class CameraSharing {
  kAuto,      // images of the same size and camera model with the same EXIF make and model
              // (or none) share one camera
  kShared,    // every image of the same size and camera model
  kPerImage,  // the model's own camera assignment is kept
};
// Radial distortion; when added to an undistorted camera: SIMPLE_PINHOLE -> SIMPLE_RADIAL (k),
// PINHOLE -> OPENCV (k1, k2 refined, p1 = p2 = 0 held).
enum class RadialRule {
  kAuto,  // terms a camera has are refined; undistorted cameras get one when the adjustment
          // with it lowers the median reprojection error by at least
          // RefineOptions::radial_min_gain and moves no focal length by more than
          // radial_max_focal_change (a radial term trades against the focal when every view
          // looks at one point): otherwise the distortion-free model is kept
  kOn,    // refined (added to undistorted cameras)
  kOff,   // the cameras' own distortion terms are held; none is added
};
const char* CameraSharingName(CameraSharing sharing);
CameraSharing ParseCameraSharing(const std::string& name);  // auto, shared, per-image
const char* RadialRuleName(RadialRule rule);
RadialRule ParseRadialRule(const std::string& name);  // auto, on, off

struct RefineOptions {
  PairSelectionOptions pairs;
  SiftOptions sift;
  MatchingOptions matching;
  VerificationOptions verification;
  TriangulationOptions triangulation;
  BundleAdjustmentOptions bundle_adjustment;  // refine_radial_distortion: set from `radial`
  PriorOptions priors;
  AcceptanceOptions acceptance;
  GuidedMatchingOptions guided_matching;
  ResectionOptions resection;

  CameraSharing camera_sharing = CameraSharing::kAuto;
  // A PINHOLE camera whose fx and fy differ by at most this fraction (a feed-forward model's:
  // square pixels) is refined with one focal length (SIMPLE_PINHOLE): two free focals add an
  // aspect-ratio freedom that the usual ring of views does not constrain. < 0 keeps PINHOLE.
  double square_pixel_tolerance = 0.01;
  RadialRule radial = RadialRule::kAuto;
  double radial_min_gain = 0.1;          // [0, 1)
  double radial_max_focal_change = 0.05;  // relative, > 0
  // After the first adjustment, the first matching's matches are verified again against the
  // adjusted relative poses, their tracks triangulated from the adjusted poses with the final
  // thresholds and adjusted again, this many times, before guided matching: each round replaces
  // inliers of the less accurate poses (look-alikes among them) and recovers observations they
  // rejected. Guided matching straight after the first adjustment searched windows that were
  // still 1 to 2 degrees off on lego and took look-alikes that then held the model there. The
  // rounds stop early once one turns no adjusted camera by more than
  // retriangulation_min_change_deg. These verifications run steps 1 and 2 only: RANSAC knows
  // nothing of the poses, so it would repeat the first verification's fits, which the adjusted
  // relative pose or its re-fit replace (on lego it was two thirds of the verification time).
  int num_retriangulation_rounds = 3;           // >= 0
  double retriangulation_min_change_deg = 0.1;  // >= 0
  void Check() const;
};

}  // namespace gth::refine
