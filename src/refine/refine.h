// Bundle-adjustment refinement of an existing reconstruction (ours or any COLMAP model):
//
//   1. ExtractFeatures   SIFT in every image (OpenCV)                       features.h
//   2. SelectPairs       pose neighbours + descriptor-similar images         pairs.h
//   3. MatchPairs        FLANN + ratio test + mutual check                   matching.h
//   4. VerifyMatches     initial relative pose, RANSAC fallback              verification.h
//   5. BuildTracks       union-find over verified matches                    tracks.h
//   6. Triangulate       from the initial poses, reprojection + angle checks triangulation.h
//   7. BundleAdjust      Ceres, robust loss, rounds with outlier removal     bundle_adjustment.h
//      (then, by default, triangulate again from the refined poses and adjust once more)
//
// The model's own points2D / points3D are discarded: the refined model's points2D are the SIFT
// keypoints of each image and its points3D the adjusted tracks, consistent both ways.
// A frame that matches nothing, or keeps fewer than options.min_observations_per_image
// observations, is not adjusted: it keeps its initial pose and is marked in the report.
#pragma once

#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/bundle_adjustment.h"
#include "refine/options.h"
#include "refine/triangulation.h"

namespace gth::refine {

enum class FrameStatus {
  kOk,          // adjusted
  kFewMatches,  // verified matches, but too few triangulated observations: initial pose kept
  kUnmatched,   // no verified pair at all (or no features): initial pose kept
};
const char* FrameStatusName(FrameStatus status);  // "ok", "few_matches", "unmatched"

struct FrameReport {
  colmap::image_t image_id = 0;
  std::string name;
  FrameStatus status = FrameStatus::kOk;
  bool kept_initial_pose = false;
  int num_features = 0;
  int num_pairs = 0;  // selected pairs with this image
  int num_verified_pairs = 0;
  int num_verified_matches = 0;    // inlier matches over its verified pairs
  int num_observations = 0;        // in the refined model
  double initial_rms_px = 0;       // over its observations before the adjustment (0: none)
  double final_rms_px = 0;         // after (0: none)
  double rotation_change_deg = 0;  // refined vs initial pose, in the model's frame
  double center_change = 0;        // refined vs initial camera centre, model units
};

struct StageSeconds {
  double features = 0, pairs = 0, matching = 0, verification = 0, tracks = 0, triangulation = 0,
         bundle_adjustment = 0, total = 0;
};

struct RefineReport {
  std::vector<FrameReport> frames;  // by image id
  int num_images = 0;
  int num_frames_ok = 0;
  int num_pairs_selected = 0;
  int num_pairs_matched = 0;  // with >= matching.min_num_matches raw matches
  int num_pairs_verified = 0;
  int num_pairs_initial_pose = 0;  // verified by the initial relative pose
  int num_pairs_refined_pose = 0;  // by the relative pose re-estimated from the initial one
  int num_pairs_ransac = 0;        // verified by the RANSAC fallback
  int num_tracks = 0;
  int num_points = 0;  // in the refined model
  int num_observations = 0;
  double initial_rms_px = 0;  // before the adjustment: initial poses (orientations after
                              // rotation averaging), points triangulated from them
  double final_rms_px = 0;    // refined model
  int num_iterations = 0;     // Ceres iterations over all solves
  int num_solves = 0;
  TriangulationStats initial_triangulation;
  std::vector<BundleAdjustmentSummary> adjustments;  // one per pass
  StageSeconds seconds;
  std::vector<std::string> warnings;  // model-level problems (no images, no points, ...)

  // The whole report as pretty-printed JSON (what refine_report.json holds).
  std::string ToJson() const;
  // A few human-readable lines (counts, RMS, iterations, time, frames not refined).
  std::string Summary() const;
};

// Refines `rec` in place (see the file comment). Images are read from image_dir / image.name.
// Throws gth::Error for invalid options, a missing or unreadable image file (naming it), or a
// camera model refinement does not support; degenerate geometry is reported, never thrown.
RefineReport RefineReconstruction(const RefineOptions& options,
                                  const std::string& image_dir,
                                  colmap::Reconstruction* rec);

// Parts of the preparation, exposed for tests: merge cameras of equal model and size into one
// (parameters averaged; returns the number of cameras removed), and give undistorted cameras a
// radial term (SIMPLE_PINHOLE -> SIMPLE_RADIAL, PINHOLE -> OPENCV, new terms zero).
int ShareIntrinsics(colmap::Reconstruction* rec);
void AddRadialDistortion(colmap::Reconstruction* rec);

}  // namespace gth::refine
