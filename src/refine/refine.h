// Bundle-adjustment refinement of an existing reconstruction (ours or any COLMAP model):
//
//   1. ExtractFeatures   SIFT in every image (OpenCV)                       features.h
//   2. SelectPairs       pose neighbours + descriptor-similar images         pairs.h
//   3. MatchPairs        FLANN + ratio test + mutual check                   matching.h
//   4. VerifyMatches     initial relative pose, RANSAC fallback              verification.h
//   5. BuildTracks       union-find over verified matches                    tracks.h
//   6. Triangulate       from the initial poses, reprojection + angle checks triangulation.h
//   7. BundleAdjust      Ceres, robust loss, rounds with outlier removal,     bundle_adjustment.h
//                        soft priors on the initial poses and focal lengths
//   8. GuidedMatches     matches again in the adjusted geometry's windows,   guided_matching.h
//                        triangulate, adjust again (radial term when it pays)
//   9. Acceptance        frames not supported by their tracks are held at their prior pose
//
// Before 1, the cameras are prepared: images of one camera share one (CameraSharing), square-
// pixel PINHOLE cameras get one focal length (SIMPLE_PINHOLE). The model's own points2D /
// points3D are discarded: the refined model's points2D are the SIFT keypoints of each image and
// its points3D the adjusted tracks, consistent both ways. A frame that matches nothing, keeps
// too few observations, keeps a high error or moved further than a feed-forward error can
// explain is not adjusted: it takes its prior pose (the initial pose carried by the similarity
// between the initial and refined cameras) and is marked in the report with the reason.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/bundle_adjustment.h"
#include "refine/database.h"
#include "refine/options.h"
#include "refine/pose_priors.h"
#include "refine/triangulation.h"

namespace gth::refine {

enum class FrameStatus {
  kOk,                 // adjusted
  kFewMatches,         // verified matches, but too few inlier observations
  kUnmatched,          // no verified pair at all (or no features)
  kHighError,          // its RMS reprojection error stayed high
  kUnsupportedChange,  // its pose moved further than a feed-forward error explains
};
// "ok", "few_matches", "unmatched", "high_error", "unsupported_change".
const char* FrameStatusName(FrameStatus status);

struct FrameReport {
  colmap::image_t image_id = 0;
  std::string name;
  FrameStatus status = FrameStatus::kOk;
  bool prior_held_pose = false;  // status != kOk: the pose is the prior, not adjusted
  std::string reason;            // why, in words (empty when adjusted)
  // Left out by an adjustment for too few inlier observations and resected (ResectionOptions).
  bool resected = false;
  int num_features = 0;
  int num_pairs = 0;  // selected pairs with this image
  int num_verified_pairs = 0;
  int num_verified_matches = 0;    // inlier matches over its verified pairs
  int num_observations = 0;        // in the refined model
  int num_anchored_observations = 0;  // of points that two other adjusted frames see too
  double initial_rms_px = 0;       // over its observations before the adjustment (0: none)
  double final_rms_px = 0;         // after (0: none)
  // Refined vs initial pose after the similarity that maps the initial cameras onto the refined
  // ones (see RefineReport::alignment_*): rotation in degrees, centre in scene-scale units.
  double rotation_change_deg = 0;
  double center_change = 0;
};

struct CameraReport {
  colmap::camera_t camera_id = 0;
  std::string model;  // final COLMAP model name
  bool held = false;  // given intrinsics (KnownGeometry::fixed_intrinsics): not refined
  int num_images = 0;
  double initial_focal = 0, final_focal = 0;  // mean focal length, pixels
  std::vector<double> params;                 // final parameters
};

struct StageSeconds {
  double features = 0, pairs = 0, matching = 0, verification = 0, tracks = 0, triangulation = 0,
         bundle_adjustment = 0, total = 0;
};

struct RefineReport {
  std::vector<FrameReport> frames;  // by image id
  int num_images = 0;
  int num_frames_ok = 0;
  int num_frames_resected = 0;  // frames that took part again after a resection
  int num_pairs_selected = 0;
  int num_pairs_matched = 0;  // with >= matching.min_num_matches raw matches
  int num_pairs_verified = 0;
  int num_pairs_initial_pose = 0;  // verified by the initial relative pose
  int num_pairs_refined_pose = 0;  // by the relative pose re-estimated from the initial one
  int num_pairs_ransac = 0;        // verified by the RANSAC fallback
  int num_pairs_guided = 0;        // with guided matches (0: guided matching off)
  int num_guided_matches = 0;
  int num_guided_rounds = 0;  // run (GuidedMatchingOptions::min_rounds .. max_rounds)
  // Of the last guided matching's pairs with enough window matches: the matches the
  // point-transfer check removed, and the pairs it rejected (GuidedMatchingOptions::transfer_*).
  int num_guided_matches_contradicted = 0;
  int num_pairs_guided_contradicted = 0;
  int num_tracks = 0;
  int num_points = 0;  // in the refined model
  int num_observations = 0;
  double initial_rms_px = 0;  // before the adjustment: initial poses (orientations after
                              // rotation averaging), points triangulated from them
  double final_rms_px = 0;    // refined model
  int num_iterations = 0;     // Ceres iterations over all solves
  int num_solves = 0;
  TriangulationStats initial_triangulation;
  // Cameras: how they were shared and which radial model the rule chose.
  std::string camera_sharing;  // the option's name
  int num_input_cameras = 0;
  std::vector<CameraReport> cameras;
  std::string radial_decision;   // e.g. "added: median error 0.52 -> 0.41 px"
  double scene_scale = 0;        // RMS distance of the initial centres from their centroid
  bool priors = false;           // soft priors used
  // Known poses (KnownGeometry::poses): how many, their sigmas, the similarity that brought the
  // model into their frame (its scale), and the RMS distance of the camera centres from them
  // before the adjustment (after that similarity) and after it.
  struct PosePriorReport {
    std::string source;
    int num_images = 0;
    double position_sigma = 0, rotation_sigma_deg = 0;
    double alignment_scale = 1;
    double initial_rms = 0, final_rms = 0;
  };
  std::optional<PosePriorReport> pose_priors;
  // How the initial model lies in the refined one, from the accepted frames (with priors near the
  // identity): the similarity of their centres (scale, rotation), the rotation that carries their
  // orientations, and the angle between the two rotations. A prior-held frame gets its centre
  // from the first, its orientation from the second.
  double alignment_scale = 1, alignment_rotation_deg = 0;
  double alignment_orientation_rotation_deg = 0, alignment_disagreement_deg = 0;
  double median_rotation_change_deg = 0;  // accepted frames, after the alignment
  std::vector<BundleAdjustmentSummary> adjustments;  // one per pass
  StageSeconds seconds;
  // Peak resident memory of each stage (the names of StageSeconds; bundle_adjustment is the
  // rounds of adjustment with their re-verification and re-triangulation), and of the whole.
  std::map<std::string, int64_t> peak_rss_bytes;
  std::vector<std::string> warnings;  // model-level problems (no images, no points, ...)

  // The whole report as pretty-printed JSON (what refine_report.json holds).
  std::string ToJson() const;
  // A few human-readable lines (counts, RMS, iterations, time, model-level warnings); the frames
  // not refined were logged, grouped, as RefineReconstruction held them.
  std::string Summary() const;
};

// What is known besides the model (gth-sfm's --camera-params, --cameras, --exif-focal fixed and
// --pose-priors; docs/cameras.md).
struct KnownGeometry {
  // Given intrinsics: these cameras are neither shared with others, nor turned into
  // SIMPLE_PINHOLE, nor given a radial term, and every adjustment holds all their parameters.
  std::set<colmap::camera_t> fixed_intrinsics;
  // Known poses: the model is first moved into their frame (PriorFrameFromModel), and each
  // image with one is tied to its centre (and orientation, where it has one) with their sigmas
  // instead of to its initial pose; the others keep their prior on the (moved) initial pose.
  PosePriors poses;
};

// Refines `rec` in place (see the file comment). Images are read from image_dir / image.name.
// Throws gth::Error for invalid options, a missing or unreadable image file (naming it), or a
// camera model refinement does not support; degenerate geometry is reported, never thrown.
// `matches` (may be null) receives the features and matches, for the COLMAP database that
// COLMAP's tools continue from (refine/database.h). `known` (may be null): see KnownGeometry;
// pose priors need the soft priors (PriorOptions::enabled).
RefineReport RefineReconstruction(const RefineOptions& options, const std::string& image_dir,
                                  colmap::Reconstruction* rec, RefineMatches* matches = nullptr,
                                  const KnownGeometry* known = nullptr);

// Parts of the preparation, exposed for tests. ShareIntrinsics merges the cameras of images with
// equal camera model, size and `group` key (image id -> key; images missing from it: key "") into
// one (parameters averaged; returns the number of cameras removed). UseSquarePixels turns PINHOLE
// cameras whose fx and fy differ by at most `tolerance` (relative) into SIMPLE_PINHOLE with their
// mean (returns how many). AddRadialDistortion gives undistorted cameras a radial term
// (SIMPLE_PINHOLE -> SIMPLE_RADIAL, PINHOLE -> OPENCV, new terms zero). None of them touches the
// cameras in `held`.
int ShareIntrinsics(const std::map<colmap::image_t, std::string>& group,
                    colmap::Reconstruction* rec, const std::set<colmap::camera_t>& held = {});
int UseSquarePixels(double tolerance, colmap::Reconstruction* rec,
                    const std::set<colmap::camera_t>& held = {});
void AddRadialDistortion(colmap::Reconstruction* rec, const std::set<colmap::camera_t>& held = {});

}  // namespace gth::refine
