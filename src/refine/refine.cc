#include "refine/refine.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/check.h"
#include "core/log.h"
#include "core/timer.h"
#include "refine/camera_models.h"
#include "refine/features.h"
#include "refine/matching.h"
#include "refine/pairs.h"
#include "refine/tracks.h"
#include "refine/verification.h"

namespace gth::refine {

using colmap::camera_t;
using colmap::image_t;

const char* FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kFewMatches:
      return "few_matches";
    case FrameStatus::kUnmatched:
      return "unmatched";
    default:
      return "ok";
  }
}

int ShareIntrinsics(colmap::Reconstruction* rec) {
  // Group the cameras that images use by (model, width, height).
  std::map<std::tuple<int, uint64_t, uint64_t>, std::vector<camera_t>> groups;
  std::set<camera_t> used;
  for (const auto& [id, image] : rec->images) used.insert(image.camera_id);
  for (camera_t id : used) {
    auto it = rec->cameras.find(id);
    if (it == rec->cameras.end()) continue;
    const colmap::Camera& c = it->second;
    groups[{static_cast<int>(c.model_id), c.width, c.height}].push_back(id);
  }
  int removed = 0;
  for (auto& [key, ids] : groups) {
    if (ids.size() < 2) continue;
    colmap::Camera& keep = rec->cameras.at(ids.front());  // smallest id (set order)
    std::vector<double> mean(keep.params.size(), 0.0);
    for (camera_t id : ids) {
      const std::vector<double>& p = rec->cameras.at(id).params;
      for (size_t i = 0; i < mean.size() && i < p.size(); ++i) mean[i] += p[i] / ids.size();
    }
    keep.params = mean;
    for (auto& [image_id, image] : rec->images) {
      if (std::find(ids.begin(), ids.end(), image.camera_id) != ids.end()) {
        image.camera_id = keep.camera_id;
      }
    }
    for (size_t i = 1; i < ids.size(); ++i) {
      rec->cameras.erase(ids[i]);
      ++removed;
    }
  }
  return removed;
}

void AddRadialDistortion(colmap::Reconstruction* rec) {
  for (auto& [id, camera] : rec->cameras) {
    if (camera.model_id == colmap::CameraModelId::kSimplePinhole && camera.params.size() == 3) {
      camera.model_id = colmap::CameraModelId::kSimpleRadial;
      camera.params.push_back(0.0);
    } else if (camera.model_id == colmap::CameraModelId::kPinhole && camera.params.size() == 4) {
      camera.model_id = colmap::CameraModelId::kOpenCV;
      camera.params.insert(camera.params.end(), {0.0, 0.0, 0.0, 0.0});
    }
  }
}

namespace {

double RotationAngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.normalized().angularDistance(b.normalized()) * 180.0 / M_PI;
}

// Images whose triangulated observations are below the minimum: excluded from the adjustment
// (their observations removed), initial pose restored, status set.
void ExcludeWeakFrames(const RefineOptions& options,
                       const std::map<image_t, colmap::Rigid3d>& initial_poses,
                       std::map<image_t, FrameReport*>& frames,
                       std::set<image_t>* excluded,
                       colmap::Reconstruction* rec) {
  // Removing one frame can push another below the limit; repeat until stable.
  for (bool changed = true; changed;) {
    changed = false;
    std::map<image_t, int> counts;
    for (const auto& [id, point] : rec->points3D) {
      for (const auto& el : point.track) ++counts[el.image_id];
    }
    for (auto& [image_id, frame] : frames) {
      if (excluded->count(image_id)) continue;
      const int n = counts.count(image_id) ? counts.at(image_id) : 0;
      if (n >= options.min_observations_per_image) continue;
      excluded->insert(image_id);
      RemoveImageObservations(image_id, rec);
      rec->images.at(image_id).cam_from_world = initial_poses.at(image_id);
      frame->kept_initial_pose = true;
      if (frame->status == FrameStatus::kOk) {
        frame->status =
            frame->num_verified_pairs > 0 ? FrameStatus::kFewMatches : FrameStatus::kUnmatched;
      }
      changed = true;
    }
  }
}

}  // namespace

RefineReport RefineReconstruction(const RefineOptions& options,
                                  const std::string& image_dir,
                                  colmap::Reconstruction* rec) {
  GTH_CHECK(rec != nullptr);
  options.Check();
  Timer total;
  RefineReport report;
  report.num_images = static_cast<int>(rec->images.size());

  // Validate the input before any work: image files, cameras.
  CheckImagesExist(image_dir, *rec);
  for (const auto& [id, image] : rec->images) {
    auto camera = rec->cameras.find(image.camera_id);
    GTH_USER_CHECK(camera != rec->cameras.end())
        << "image " << id << " '" << image.name << "': camera " << image.camera_id
        << " is not in the model";
    CheckCameraSupported(camera->second);
    GTH_USER_CHECK(image.cam_from_world.rotation.norm() > 0 &&
                   image.cam_from_world.rotation.coeffs().allFinite() &&
                   image.cam_from_world.translation.allFinite())
        << "image " << id << " '" << image.name << "': pose is not finite";
  }
  std::map<image_t, FrameReport*> frames;
  report.frames.resize(rec->images.size());
  {
    size_t i = 0;
    for (auto& [id, image] : rec->images) {
      image.cam_from_world.rotation.normalize();
      report.frames[i].image_id = id;
      report.frames[i].name = image.name;
      frames[id] = &report.frames[i++];
    }
  }
  std::map<image_t, colmap::Rigid3d> initial_poses;
  for (const auto& [id, image] : rec->images) initial_poses[id] = image.cam_from_world;
  if (rec->images.empty()) {
    report.warnings.push_back("the model has no images; nothing to refine");
    GTH_LOG(kWarning) << "refine: " << report.warnings.back();
    report.seconds.total = total.Seconds();
    return report;
  }

  // 1-5: correspondences.
  Timer timer;
  const FeatureMap features = ExtractFeatures(options.sift, image_dir, *rec);
  report.seconds.features = timer.Seconds();
  for (auto& [id, f] : features) frames.at(id)->num_features = static_cast<int>(f.keypoints.size());

  timer.Restart();
  const std::vector<ImagePair> pairs = SelectPairs(options.pairs, *rec, features);
  report.seconds.pairs = timer.Seconds();
  report.num_pairs_selected = static_cast<int>(pairs.size());
  for (const ImagePair& p : pairs) {
    ++frames.at(p.image_id1)->num_pairs;
    ++frames.at(p.image_id2)->num_pairs;
  }
  GTH_LOG(kInfo) << "refine: " << pairs.size() << " pairs selected for " << rec->images.size()
                 << " images";

  timer.Restart();
  const std::vector<PairMatches> matches = MatchPairs(options.matching, pairs, features);
  report.seconds.matching = timer.Seconds();
  for (const PairMatches& m : matches) report.num_pairs_matched += !m.matches.empty();

  timer.Restart();
  const std::vector<VerifiedPair> verified =
      VerifyMatches(options.verification, *rec, features, matches);
  report.seconds.verification = timer.Seconds();
  for (const VerifiedPair& v : verified) {
    if (v.method == VerificationMethod::kRejected) continue;
    ++report.num_pairs_verified;
    report.num_pairs_initial_pose += v.method == VerificationMethod::kInitialPose;
    report.num_pairs_refined_pose += v.method == VerificationMethod::kRefinedPose;
    report.num_pairs_ransac += v.method == VerificationMethod::kRansac;
    for (image_t id : {v.pair.image_id1, v.pair.image_id2}) {
      ++frames.at(id)->num_verified_pairs;
      frames.at(id)->num_verified_matches += static_cast<int>(v.inliers.size());
    }
  }
  GTH_LOG(kInfo) << "refine: " << report.num_pairs_verified << " of " << pairs.size()
                 << " pairs verified (" << report.num_pairs_initial_pose << " by the initial pose, "
                 << report.num_pairs_refined_pose << " by the re-estimated pose, "
                 << report.num_pairs_ransac << " by RANSAC)";

  timer.Restart();
  const std::vector<Track> tracks = BuildTracks(verified, options.triangulation.min_track_length);
  report.seconds.tracks = timer.Seconds();
  report.num_tracks = static_cast<int>(tracks.size());

  // 6: cameras as the adjustment wants them, keypoints as points2D, points from the initial poses.
  if (options.shared_intrinsics) ShareIntrinsics(rec);
  if (options.bundle_adjustment.refine_radial_distortion && options.add_radial_distortion) {
    AddRadialDistortion(rec);
  }
  SetKeypoints(features, rec);
  std::set<image_t> excluded;
  for (auto& [id, frame] : frames) {
    if (frame->num_verified_pairs == 0) frame->status = FrameStatus::kUnmatched;
  }
  timer.Restart();
  report.initial_triangulation = Triangulate(options.triangulation, tracks, rec, {}, &features);
  report.seconds.triangulation = timer.Seconds();
  ExcludeWeakFrames(options, initial_poses, frames, &excluded, rec);
  {
    const ReprojectionStats initial = ComputeReprojectionStats(*rec);
    report.initial_rms_px = initial.rms_px;
    for (auto& [id, rms] : initial.image_rms_px) frames.at(id)->initial_rms_px = rms;
  }

  // 7: adjust; then triangulate all tracks again from the refined poses and adjust once more.
  timer.Restart();
  double retriangulation_seconds = 0;
  if (!rec->points3D.empty()) {
    report.adjustments.push_back(BundleAdjust(options.bundle_adjustment, rec));
    ExcludeWeakFrames(options, initial_poses, frames, &excluded, rec);
    if (options.retriangulate && !rec->points3D.empty()) {
      TriangulationOptions final_triangulation = options.triangulation;
      final_triangulation.max_reproj_error_px = options.bundle_adjustment.max_reproj_error_px;
      Timer tri_timer;
      Triangulate(final_triangulation, tracks, rec, excluded, &features);
      retriangulation_seconds = tri_timer.Seconds();
      report.seconds.triangulation += retriangulation_seconds;
      ExcludeWeakFrames(options, initial_poses, frames, &excluded, rec);
      if (!rec->points3D.empty()) {
        report.adjustments.push_back(BundleAdjust(options.bundle_adjustment, rec));
        ExcludeWeakFrames(options, initial_poses, frames, &excluded, rec);
      }
    }
  }
  report.seconds.bundle_adjustment = timer.Seconds() - retriangulation_seconds;
  for (const BundleAdjustmentSummary& s : report.adjustments) {
    report.num_iterations += s.num_iterations;
    report.num_solves += static_cast<int>(s.rounds.size());
  }
  if (rec->points3D.empty()) {
    report.warnings.push_back(
        "no point could be triangulated (too few matches, or cameras without baseline); every "
        "frame keeps its initial pose");
    GTH_LOG(kWarning) << "refine: " << report.warnings.back();
  }

  // Final numbers.
  const ReprojectionStats final_stats = ComputeReprojectionStats(*rec);
  report.final_rms_px = final_stats.rms_px;
  report.num_observations = final_stats.num_observations;
  report.num_points = static_cast<int>(rec->points3D.size());
  for (auto& [id, frame] : frames) {
    const colmap::Image& image = rec->images.at(id);
    frame->num_observations =
        final_stats.image_observations.count(id) ? final_stats.image_observations.at(id) : 0;
    frame->final_rms_px = final_stats.image_rms_px.count(id) ? final_stats.image_rms_px.at(id) : 0;
    frame->rotation_change_deg =
        RotationAngleDeg(image.cam_from_world.rotation, initial_poses.at(id).rotation);
    frame->center_change =
        (CameraCenter(image.cam_from_world) - CameraCenter(initial_poses.at(id))).norm();
    report.num_frames_ok += frame->status == FrameStatus::kOk;
    if (frame->status != FrameStatus::kOk) {
      GTH_LOG(kWarning) << "refine: image " << id << " '" << frame->name
                        << "': " << FrameStatusName(frame->status) << " ("
                        << frame->num_verified_pairs << " verified pairs, "
                        << frame->num_verified_matches << " matches); it keeps its initial pose";
    }
  }
  report.seconds.total = total.Seconds();
  return report;
}

std::string RefineReport::ToJson() const {
  using nlohmann::json;
  json j;
  j["num_images"] = num_images;
  j["num_frames_ok"] = num_frames_ok;
  j["num_pairs_selected"] = num_pairs_selected;
  j["num_pairs_matched"] = num_pairs_matched;
  j["num_pairs_verified"] = num_pairs_verified;
  j["num_pairs_initial_pose"] = num_pairs_initial_pose;
  j["num_pairs_refined_pose"] = num_pairs_refined_pose;
  j["num_pairs_ransac"] = num_pairs_ransac;
  j["num_tracks"] = num_tracks;
  j["num_points"] = num_points;
  j["num_observations"] = num_observations;
  j["initial_rms_px"] = initial_rms_px;
  j["final_rms_px"] = final_rms_px;
  j["num_iterations"] = num_iterations;
  j["num_solves"] = num_solves;
  j["initial_triangulation"] = {{"num_tracks", initial_triangulation.num_tracks},
                                {"num_points", initial_triangulation.num_points},
                                {"num_observations", initial_triangulation.num_observations},
                                {"num_rejected_angle", initial_triangulation.num_rejected_angle},
                                {"num_rejected_error", initial_triangulation.num_rejected_error},
                                {"median_error_px", initial_triangulation.median_error_px},
                                {"threshold_px", initial_triangulation.threshold_px}};
  json passes = json::array();
  for (const BundleAdjustmentSummary& s : adjustments) {
    json rounds = json::array();
    for (const BundleAdjustmentRound& r : s.rounds) {
      rounds.push_back({{"loss_scale_px", r.loss_scale_px},
                        {"initial_rms_px", r.initial_rms_px},
                        {"final_rms_px", r.final_rms_px},
                        {"num_iterations", r.num_iterations},
                        {"termination", r.termination},
                        {"outlier_threshold_px", r.outlier_threshold_px},
                        {"num_observations_removed", r.num_observations_removed},
                        {"num_points_removed", r.num_points_removed}});
    }
    json gauge = json::array();
    for (const auto& [anchor, scale] : s.gauge) {
      gauge.push_back({{"fixed_pose_image_id", anchor}, {"scale_image_id", scale}});
    }
    passes.push_back({{"usable", s.usable},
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
                      {"rounds", rounds}});
  }
  j["bundle_adjustment"] = passes;
  j["seconds"] = {{"features", seconds.features},
                  {"pairs", seconds.pairs},
                  {"matching", seconds.matching},
                  {"verification", seconds.verification},
                  {"tracks", seconds.tracks},
                  {"triangulation", seconds.triangulation},
                  {"bundle_adjustment", seconds.bundle_adjustment},
                  {"total", seconds.total}};
  json frame_list = json::array();
  for (const FrameReport& f : frames) {
    frame_list.push_back({{"image_id", f.image_id},
                          {"name", f.name},
                          {"status", FrameStatusName(f.status)},
                          {"kept_initial_pose", f.kept_initial_pose},
                          {"num_features", f.num_features},
                          {"num_pairs", f.num_pairs},
                          {"num_verified_pairs", f.num_verified_pairs},
                          {"num_verified_matches", f.num_verified_matches},
                          {"num_observations", f.num_observations},
                          {"initial_rms_px", f.initial_rms_px},
                          {"final_rms_px", f.final_rms_px},
                          {"rotation_change_deg", f.rotation_change_deg},
                          {"center_change", f.center_change}});
  }
  j["frames"] = frame_list;
  j["warnings"] = warnings;
  // Image names are file names: bytes that are not UTF-8 become U+FFFD here (the model keeps them).
  return j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string RefineReport::Summary() const {
  std::ostringstream out;
  out << std::fixed << std::setprecision(3);
  out << "refine: " << num_frames_ok << "/" << num_images << " frames refined, " << num_points
      << " points, " << num_observations << " observations\n";
  out << "refine: pairs " << num_pairs_selected << " selected, " << num_pairs_verified
      << " verified (" << num_pairs_initial_pose << " initial pose, " << num_pairs_refined_pose
      << " re-estimated pose, " << num_pairs_ransac << " RANSAC)\n";
  out << "refine: RMS reprojection error " << initial_rms_px << " px -> " << final_rms_px << " px, "
      << num_iterations << " iterations in " << num_solves << " solves\n";
  out << std::setprecision(2) << "refine: time " << seconds.total << " s (features "
      << seconds.features << ", matching " << seconds.matching << ", verification "
      << seconds.verification << ", triangulation " << seconds.triangulation
      << ", bundle adjustment " << seconds.bundle_adjustment << ")\n";
  for (const FrameReport& f : frames) {
    if (f.status == FrameStatus::kOk) continue;
    out << "refine: image " << f.image_id << " '" << f.name << "': " << FrameStatusName(f.status)
        << ", kept its initial pose\n";
  }
  for (const std::string& w : warnings) out << "refine: warning: " << w << "\n";
  return out.str();
}

}  // namespace gth::refine
