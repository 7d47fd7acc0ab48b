#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "refine/refine.h"

namespace gth::refine {

const char* FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kFewMatches:
      return "few_matches";
    case FrameStatus::kUnmatched:
      return "unmatched";
    case FrameStatus::kHighError:
      return "high_error";
    case FrameStatus::kUnsupportedChange:
      return "unsupported_change";
    default:
      return "ok";
  }
}

namespace {

using nlohmann::json;

json TriangulationJson(const TriangulationStats& t) {
  return {{"num_tracks", t.num_tracks},
          {"num_points", t.num_points},
          {"num_observations", t.num_observations},
          {"num_rejected_angle", t.num_rejected_angle},
          {"num_rejected_error", t.num_rejected_error},
          {"median_error_px", t.median_error_px},
          {"threshold_px", t.threshold_px}};
}

json AdjustmentJson(const BundleAdjustmentSummary& s) {
  json rounds = json::array();
  for (const BundleAdjustmentRound& r : s.rounds) {
    rounds.push_back({{"loss_scale_px", r.loss_scale_px},
                      {"initial_rms_px", r.initial_rms_px},
                      {"final_rms_px", r.final_rms_px},
                      {"num_iterations", r.num_iterations},
                      {"termination", r.termination},
                      {"outlier_threshold_px", r.outlier_threshold_px},
                      {"num_observations_removed", r.num_observations_removed},
                      {"num_points_removed", r.num_points_removed},
                      {"num_points_refitted", r.num_points_refitted}});
  }
  json gauge = json::array();
  for (const auto& [anchor, scale] : s.gauge) {
    gauge.push_back({{"fixed_pose_image_id", anchor}, {"scale_image_id", scale}});
  }
  return {{"usable", s.usable},
          {"num_images", s.num_images},
          {"num_cameras", s.num_cameras},
          {"num_points", s.num_points},
          {"num_observations", s.num_observations},
          {"num_residuals", s.num_residuals},
          {"num_effective_parameters", s.num_effective_parameters},
          {"num_iterations", s.num_iterations},
          {"initial_rms_px", s.initial_rms_px},
          {"final_rms_px", s.final_rms_px},
          {"linear_solver", s.linear_solver},
          {"seconds", s.seconds},
          {"gauge", gauge},
          {"rounds", rounds}};
}

json FrameJson(const FrameReport& f) {
  return {{"image_id", f.image_id},
          {"name", f.name},
          {"status", FrameStatusName(f.status)},
          {"prior_held_pose", f.prior_held_pose},
          {"reason", f.reason},
          {"resected", f.resected},
          {"num_features", f.num_features},
          {"num_pairs", f.num_pairs},
          {"num_verified_pairs", f.num_verified_pairs},
          {"num_verified_matches", f.num_verified_matches},
          {"num_observations", f.num_observations},
          {"num_anchored_observations", f.num_anchored_observations},
          {"initial_rms_px", f.initial_rms_px},
          {"final_rms_px", f.final_rms_px},
          {"rotation_change_deg", f.rotation_change_deg},
          {"center_change", f.center_change}};
}

}  // namespace

std::string RefineReport::ToJson() const {
  json j;
  j["num_images"] = num_images;
  j["num_frames_ok"] = num_frames_ok;
  j["num_frames_resected"] = num_frames_resected;
  j["num_pairs_selected"] = num_pairs_selected;
  j["num_pairs_matched"] = num_pairs_matched;
  j["num_pairs_verified"] = num_pairs_verified;
  j["num_pairs_initial_pose"] = num_pairs_initial_pose;
  j["num_pairs_refined_pose"] = num_pairs_refined_pose;
  j["num_pairs_ransac"] = num_pairs_ransac;
  j["num_pairs_guided"] = num_pairs_guided;
  j["num_guided_matches"] = num_guided_matches;
  j["num_guided_rounds"] = num_guided_rounds;
  j["num_guided_matches_contradicted"] = num_guided_matches_contradicted;
  j["num_pairs_guided_contradicted"] = num_pairs_guided_contradicted;
  j["num_tracks"] = num_tracks;
  j["num_points"] = num_points;
  j["num_observations"] = num_observations;
  j["initial_rms_px"] = initial_rms_px;
  j["final_rms_px"] = final_rms_px;
  j["num_iterations"] = num_iterations;
  j["num_solves"] = num_solves;
  j["initial_triangulation"] = TriangulationJson(initial_triangulation);
  json passes = json::array();
  for (const BundleAdjustmentSummary& s : adjustments) passes.push_back(AdjustmentJson(s));
  j["bundle_adjustment"] = passes;
  json camera_list = json::array();
  for (const CameraReport& c : cameras) {
    camera_list.push_back({{"camera_id", c.camera_id},
                           {"model", c.model},
                           {"held", c.held},
                           {"num_images", c.num_images},
                           {"initial_focal", c.initial_focal},
                           {"final_focal", c.final_focal},
                           {"params", c.params}});
  }
  j["cameras"] = {{"sharing", camera_sharing},
                  {"num_input_cameras", num_input_cameras},
                  {"radial", radial_decision},
                  {"cameras", camera_list}};
  j["priors"] = priors;
  if (pose_priors) {
    j["pose_priors"] = {{"source", pose_priors->source},
                        {"num_images", pose_priors->num_images},
                        {"position_sigma", pose_priors->position_sigma},
                        {"rotation_sigma_deg", pose_priors->rotation_sigma_deg},
                        {"alignment_scale", pose_priors->alignment_scale},
                        {"initial_rms", pose_priors->initial_rms},
                        {"final_rms", pose_priors->final_rms}};
  }
  j["scene_scale"] = scene_scale;
  j["alignment"] = {{"scale", alignment_scale},
                    {"rotation_deg", alignment_rotation_deg},
                    {"orientation_rotation_deg", alignment_orientation_rotation_deg},
                    {"disagreement_deg", alignment_disagreement_deg},
                    {"median_rotation_change_deg", median_rotation_change_deg}};
  j["seconds"] = {{"features", seconds.features},
                  {"pairs", seconds.pairs},
                  {"matching", seconds.matching},
                  {"verification", seconds.verification},
                  {"tracks", seconds.tracks},
                  {"triangulation", seconds.triangulation},
                  {"bundle_adjustment", seconds.bundle_adjustment},
                  {"total", seconds.total}};
  j["peak_rss_bytes"] = peak_rss_bytes;
  json frame_list = json::array();
  for (const FrameReport& f : frames) frame_list.push_back(FrameJson(f));
  j["frames"] = frame_list;
  j["warnings"] = warnings;
  // Image names are file names: bytes that are not UTF-8 become U+FFFD here (the model keeps them).
  return j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string RefineReport::Summary() const {
  std::ostringstream out;
  out << std::fixed << std::setprecision(3);
  out << "refine: " << num_frames_ok << "/" << num_images << " frames refined, " << num_points
      << " points, " << num_observations << " observations";
  if (num_frames_resected > 0) out << " (" << num_frames_resected << " frames resected)";
  out << "\n";
  out << "refine: pairs " << num_pairs_selected << " selected, " << num_pairs_verified
      << " verified (" << num_pairs_initial_pose << " initial pose, " << num_pairs_refined_pose
      << " re-estimated pose, " << num_pairs_ransac << " RANSAC), " << num_pairs_guided
      << " with guided matches (" << num_guided_rounds << " rounds)\n";
  for (const CameraReport& c : cameras) {
    out << "refine: camera " << c.camera_id << " " << c.model << " (" << c.num_images
        << " images): focal " << std::setprecision(1) << c.initial_focal << " -> " << c.final_focal
        << " px" << (c.held ? " (given, held)" : "") << "\n";
  }
  out << std::setprecision(3);
  if (!radial_decision.empty()) out << "refine: radial distortion " << radial_decision << "\n";
  out << "refine: RMS reprojection error " << initial_rms_px << " px -> " << final_rms_px << " px, "
      << num_iterations << " iterations in " << num_solves << " solves\n";
  if (pose_priors) {
    out << "refine: " << pose_priors->num_images << " pose priors (" << pose_priors->source
        << "): centres " << pose_priors->initial_rms << " -> " << pose_priors->final_rms
        << " from them RMS\n";
  }
  out << "refine: the initial model in the refined one: its centres turned "
      << alignment_rotation_deg << " deg (scale " << alignment_scale << "), its orientations "
      << alignment_orientation_rotation_deg << " deg, " << alignment_disagreement_deg
      << " deg apart\n";
  out << std::setprecision(2) << "refine: time " << seconds.total << " s (features "
      << seconds.features << ", matching " << seconds.matching << ", verification "
      << seconds.verification << ", triangulation " << seconds.triangulation
      << ", bundle adjustment " << seconds.bundle_adjustment << ")\n";
  for (const std::string& w : warnings) out << "refine: warning: " << w << "\n";
  return out.str();
}

}  // namespace gth::refine
