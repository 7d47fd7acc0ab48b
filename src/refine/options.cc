#include "refine/options.h"

#include <cmath>

#include "core/check.h"

namespace gth::refine {

// "refine: option <name> = <value> is invalid (need <rule>)".
#define GTH_CHECK_OPTION(cond, name, value)                                                     \
  GTH_USER_CHECK(cond) << "refine: option " << name << " = " << (value) << " is invalid (need " \
                       << #cond << ")"

void PairSelectionOptions::Check() const {
  GTH_CHECK_OPTION(num_pose_neighbors >= 0, "pairs.num_pose_neighbors", num_pose_neighbors);
  GTH_CHECK_OPTION(max_view_angle_deg > 0 && max_view_angle_deg <= 180, "pairs.max_view_angle_deg",
                   max_view_angle_deg);
  GTH_CHECK_OPTION(num_similar_images >= 0, "pairs.num_similar_images", num_similar_images);
  GTH_CHECK_OPTION(vocabulary_size >= 2, "pairs.vocabulary_size", vocabulary_size);
  GTH_CHECK_OPTION(vocabulary_sample >= 100, "pairs.vocabulary_sample", vocabulary_sample);
}

void SiftOptions::Check() const {
  GTH_CHECK_OPTION(max_num_features > 0, "sift.max_num_features", max_num_features);
  GTH_CHECK_OPTION(max_image_size > 0, "sift.max_image_size", max_image_size);
  GTH_CHECK_OPTION(num_octave_layers > 0, "sift.num_octave_layers", num_octave_layers);
  GTH_CHECK_OPTION(contrast_threshold > 0, "sift.contrast_threshold", contrast_threshold);
  GTH_CHECK_OPTION(edge_threshold > 0, "sift.edge_threshold", edge_threshold);
  GTH_CHECK_OPTION(sigma > 0, "sift.sigma", sigma);
}

void MatchingOptions::Check() const {
  GTH_CHECK_OPTION(max_ratio > 0 && max_ratio <= 1, "matching.max_ratio", max_ratio);
  GTH_CHECK_OPTION(flann_trees > 0, "matching.flann_trees", flann_trees);
  GTH_CHECK_OPTION(flann_checks > 0, "matching.flann_checks", flann_checks);
  GTH_CHECK_OPTION(min_num_matches >= 0, "matching.min_num_matches", min_num_matches);
}

void VerificationOptions::Check() const {
  GTH_CHECK_OPTION(initial_pose_max_error_px > 0, "verification.initial_pose_max_error_px",
                   initial_pose_max_error_px);
  GTH_CHECK_OPTION(initial_pose_min_inlier_ratio >= 0 && initial_pose_min_inlier_ratio <= 1,
                   "verification.initial_pose_min_inlier_ratio", initial_pose_min_inlier_ratio);
  GTH_CHECK_OPTION(ransac_max_error_px > 0, "verification.ransac_max_error_px",
                   ransac_max_error_px);
  GTH_CHECK_OPTION(refine_start_error_px >= ransac_max_error_px,
                   "verification.refine_start_error_px", refine_start_error_px);
  GTH_CHECK_OPTION(refine_prior_sigma_deg >= 0, "verification.refine_prior_sigma_deg",
                   refine_prior_sigma_deg);
  GTH_CHECK_OPTION(min_front_ratio >= 0 && min_front_ratio <= 1, "verification.min_front_ratio",
                   min_front_ratio);
  GTH_CHECK_OPTION(ransac_max_rotation_change_deg > 0,
                   "verification.ransac_max_rotation_change_deg", ransac_max_rotation_change_deg);
  GTH_CHECK_OPTION(ransac_confidence > 0 && ransac_confidence < 1, "verification.ransac_confidence",
                   ransac_confidence);
  GTH_CHECK_OPTION(ransac_min_iterations > 0, "verification.ransac_min_iterations",
                   ransac_min_iterations);
  GTH_CHECK_OPTION(ransac_max_iterations >= ransac_min_iterations,
                   "verification.ransac_max_iterations", ransac_max_iterations);
  GTH_CHECK_OPTION(min_num_inliers >= 8, "verification.min_num_inliers", min_num_inliers);
  GTH_CHECK_OPTION(min_inlier_ratio >= 0 && min_inlier_ratio <= 1, "verification.min_inlier_ratio",
                   min_inlier_ratio);
}

void TriangulationOptions::Check() const {
  GTH_CHECK_OPTION(min_track_length >= 2, "triangulation.min_track_length", min_track_length);
  GTH_CHECK_OPTION(min_angle_deg > 0, "triangulation.min_angle_deg", min_angle_deg);
  GTH_CHECK_OPTION(max_reproj_error_px > 0, "triangulation.max_reproj_error_px",
                   max_reproj_error_px);
  GTH_CHECK_OPTION(adaptive_factor >= 0, "triangulation.adaptive_factor", adaptive_factor);
}

void ResectionOptions::Check() const {
  GTH_CHECK_OPTION(max_error_px > 0, "resection.max_error_px", max_error_px);
  GTH_CHECK_OPTION(min_inliers >= 4, "resection.min_inliers", min_inliers);
  GTH_CHECK_OPTION(min_inlier_ratio >= 0 && min_inlier_ratio <= 1, "resection.min_inlier_ratio",
                   min_inlier_ratio);
  GTH_CHECK_OPTION(num_iterations > 0, "resection.num_iterations", num_iterations);
  GTH_CHECK_OPTION(max_rotation_change_deg > 0, "resection.max_rotation_change_deg",
                   max_rotation_change_deg);
}

const char* LossTypeName(LossType type) {
  switch (type) {
    case LossType::kHuber:
      return "huber";
    case LossType::kCauchy:
      return "cauchy";
    default:
      return "trivial";
  }
}

LossType ParseLossType(const std::string& name) {
  if (name == "trivial") return LossType::kTrivial;
  if (name == "huber") return LossType::kHuber;
  if (name == "cauchy") return LossType::kCauchy;
  GTH_FAIL() << "refine: unknown loss '" << name << "' (use trivial, huber or cauchy)";
}

void BundleAdjustmentOptions::Check() const {
  GTH_CHECK_OPTION(loss_scale_px > 0, "bundle_adjustment.loss_scale_px", loss_scale_px);
  GTH_CHECK_OPTION(num_rounds >= 1, "bundle_adjustment.num_rounds", num_rounds);
  GTH_CHECK_OPTION(max_reproj_error_px > 0, "bundle_adjustment.max_reproj_error_px",
                   max_reproj_error_px);
  GTH_CHECK_OPTION(adaptive_factor >= 0, "bundle_adjustment.adaptive_factor", adaptive_factor);
  GTH_CHECK_OPTION(min_angle_deg >= 0, "bundle_adjustment.min_angle_deg", min_angle_deg);
  GTH_CHECK_OPTION(max_num_iterations > 0, "bundle_adjustment.max_num_iterations",
                   max_num_iterations);
  GTH_CHECK_OPTION(function_tolerance > 0, "bundle_adjustment.function_tolerance",
                   function_tolerance);
  GTH_CHECK_OPTION(gradient_tolerance > 0, "bundle_adjustment.gradient_tolerance",
                   gradient_tolerance);
  GTH_CHECK_OPTION(parameter_tolerance > 0, "bundle_adjustment.parameter_tolerance",
                   parameter_tolerance);
  GTH_CHECK_OPTION(thin_observations_per_image >= 0,
                   "bundle_adjustment.thin_observations_per_image", thin_observations_per_image);
  GTH_CHECK_OPTION(thin_above_observations >= 0, "bundle_adjustment.thin_above_observations",
                   thin_above_observations);
}

void PriorOptions::Check() const {
  GTH_CHECK_OPTION(rotation_sigma_deg > 0, "priors.rotation_sigma_deg", rotation_sigma_deg);
  GTH_CHECK_OPTION(position_sigma > 0, "priors.position_sigma", position_sigma);
  GTH_CHECK_OPTION(focal_sigma > 0, "priors.focal_sigma", focal_sigma);
}

void AcceptanceOptions::Check() const {
  GTH_CHECK_OPTION(min_observations >= 1, "acceptance.min_observations", min_observations);
  GTH_CHECK_OPTION(min_anchored_observations >= 0, "acceptance.min_anchored_observations",
                   min_anchored_observations);
  GTH_CHECK_OPTION(max_rms_px > 0, "acceptance.max_rms_px", max_rms_px);
  GTH_CHECK_OPTION(rms_factor >= 1, "acceptance.rms_factor", rms_factor);
  GTH_CHECK_OPTION(max_rotation_change_deg > 0, "acceptance.max_rotation_change_deg",
                   max_rotation_change_deg);
  GTH_CHECK_OPTION(max_position_change > 0, "acceptance.max_position_change",
                   max_position_change);
  GTH_CHECK_OPTION(warn_rotation_change_deg > 0, "acceptance.warn_rotation_change_deg",
                   warn_rotation_change_deg);
}

void GuidedMatchingOptions::Check() const {
  GTH_CHECK_OPTION(max_epipolar_px > 0, "guided_matching.max_epipolar_px", max_epipolar_px);
  GTH_CHECK_OPTION(depth_margin >= 1, "guided_matching.depth_margin", depth_margin);
  GTH_CHECK_OPTION(max_ratio > 0 && max_ratio <= 1, "guided_matching.max_ratio", max_ratio);
  GTH_CHECK_OPTION(transfer_max_px > 0, "guided_matching.transfer_max_px", transfer_max_px);
  GTH_CHECK_OPTION(transfer_min_checked >= 0, "guided_matching.transfer_min_checked",
                   transfer_min_checked);
  GTH_CHECK_OPTION(transfer_min_ratio >= 0 && transfer_min_ratio <= 1,
                   "guided_matching.transfer_min_ratio", transfer_min_ratio);
  GTH_CHECK_OPTION(num_pose_neighbors >= 0, "guided_matching.num_pose_neighbors",
                   num_pose_neighbors);
  GTH_CHECK_OPTION(min_rounds >= 1, "guided_matching.min_rounds", min_rounds);
  GTH_CHECK_OPTION(max_rounds >= min_rounds, "guided_matching.max_rounds", max_rounds);
  GTH_CHECK_OPTION(min_change_deg >= 0, "guided_matching.min_change_deg", min_change_deg);
}

const char* CameraSharingName(CameraSharing sharing) {
  switch (sharing) {
    case CameraSharing::kShared:
      return "shared";
    case CameraSharing::kPerImage:
      return "per-image";
    default:
      return "auto";
  }
}

CameraSharing ParseCameraSharing(const std::string& name) {
  for (CameraSharing s : {CameraSharing::kAuto, CameraSharing::kShared, CameraSharing::kPerImage}) {
    if (name == CameraSharingName(s)) return s;
  }
  GTH_FAIL() << "refine: unknown camera sharing '" << name << "' (use auto, shared or per-image)";
}

const char* RadialRuleName(RadialRule rule) {
  switch (rule) {
    case RadialRule::kOn:
      return "on";
    case RadialRule::kOff:
      return "off";
    default:
      return "auto";
  }
}

RadialRule ParseRadialRule(const std::string& name) {
  for (RadialRule r : {RadialRule::kAuto, RadialRule::kOn, RadialRule::kOff}) {
    if (name == RadialRuleName(r)) return r;
  }
  GTH_FAIL() << "refine: unknown radial rule '" << name << "' (use auto, on or off)";
}

void RefineOptions::Check() const {
  pairs.Check();
  sift.Check();
  matching.Check();
  verification.Check();
  triangulation.Check();
  bundle_adjustment.Check();
  priors.Check();
  acceptance.Check();
  guided_matching.Check();
  resection.Check();
  GTH_CHECK_OPTION(radial_min_gain >= 0 && radial_min_gain < 1, "radial_min_gain",
                   radial_min_gain);
  GTH_CHECK_OPTION(radial_max_focal_change > 0, "radial_max_focal_change",
                   radial_max_focal_change);
  GTH_CHECK_OPTION(num_retriangulation_rounds >= 0, "num_retriangulation_rounds",
                   num_retriangulation_rounds);
  GTH_CHECK_OPTION(retriangulation_min_change_deg >= 0, "retriangulation_min_change_deg",
                   retriangulation_min_change_deg);
}

#undef GTH_CHECK_OPTION

}  // namespace gth::refine
