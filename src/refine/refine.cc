#include "refine/refine.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <set>
#include <sstream>

#include "core/check.h"
#include "core/log.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/stats.h"
#include "core/timer.h"
#include "image/exif.h"
#include "refine/camera_models.h"
#include "refine/features.h"
#include "refine/guided_matching.h"
#include "refine/matching.h"
#include "refine/pairs.h"
#include "refine/tracks.h"
#include "refine/verification.h"

namespace gth::refine {

namespace fs = std::filesystem;
using colmap::camera_t;
using colmap::image_t;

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

int ShareIntrinsics(const std::map<image_t, std::string>& group, colmap::Reconstruction* rec) {
  // Cameras of images with the same (model, width, height, group key).
  std::map<std::tuple<int, uint64_t, uint64_t, std::string>, std::vector<camera_t>> groups;
  std::map<camera_t, std::string> key_of;
  for (const auto& [id, image] : rec->images) {
    auto g = group.find(id);
    key_of.emplace(image.camera_id, g == group.end() ? std::string() : g->second);
  }
  for (const auto& [id, key] : key_of) {
    auto it = rec->cameras.find(id);
    if (it == rec->cameras.end()) continue;
    const colmap::Camera& c = it->second;
    groups[{static_cast<int>(c.model_id), c.width, c.height, key}].push_back(id);
  }
  int removed = 0;
  for (auto& [key, ids] : groups) {
    if (ids.size() < 2) continue;
    colmap::Camera& keep = rec->cameras.at(ids.front());  // smallest id (map order)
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

int UseSquarePixels(double tolerance, colmap::Reconstruction* rec) {
  int changed = 0;
  for (auto& [id, camera] : rec->cameras) {
    if (camera.model_id != colmap::CameraModelId::kPinhole || camera.params.size() != 4) continue;
    const double fx = camera.params[0], fy = camera.params[1];
    if (!(std::abs(fx / fy - 1) <= tolerance)) continue;
    camera.model_id = colmap::CameraModelId::kSimplePinhole;
    camera.params = {0.5 * (fx + fy), camera.params[2], camera.params[3]};
    ++changed;
  }
  return changed;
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

bool HasDistortion(const colmap::Camera& camera) {
  return !GetCameraModelInfo(camera.model_id).radial_idx.empty();
}

// The EXIF camera (make and model) of every image, for CameraSharing::kAuto.
std::map<image_t, std::string> ExifCameras(const std::string& image_dir,
                                           const colmap::Reconstruction& rec) {
  std::map<image_t, std::string> cameras;
  for (const auto& [id, image] : rec.images) {
    const std::string bytes = ReadTextFile((fs::path(image_dir) / image.name).string());
    cameras[id] = image::ReadExifCamera(reinterpret_cast<const uint8_t*>(bytes.data()),
                                        bytes.size());
  }
  return cameras;
}

// Images whose triangulated observations are below the minimum: their observations removed,
// status set (their pose is set from the prior at the end).
void ExcludeWeakFrames(int min_observations, std::map<image_t, FrameReport*>& frames,
                       std::set<image_t>* excluded, colmap::Reconstruction* rec) {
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
      if (n >= min_observations) continue;
      excluded->insert(image_id);
      RemoveImageObservations(image_id, rec);
      if (frame->status == FrameStatus::kOk) {
        frame->status =
            frame->num_verified_pairs > 0 ? FrameStatus::kFewMatches : FrameStatus::kUnmatched;
        std::ostringstream reason;
        reason << n << " inlier observations (at least " << min_observations << " needed)";
        frame->reason = reason.str();
      }
      changed = true;
    }
  }
}

// Per image, its observations of points with at least two other observations.
std::map<image_t, int> AnchoredObservations(const colmap::Reconstruction& rec) {
  std::map<image_t, int> counts;
  for (const auto& [id, point] : rec.points3D) {
    if (point.track.size() < 3) continue;
    for (const auto& el : point.track) ++counts[el.image_id];
  }
  return counts;
}

// How the initial model lies in the refined one, from the frames in `images`: the similarity of
// their camera centres, and the world rotation W that best carries their orientations
// (R_refined ~ R_initial W^T, the chordal mean). A frame carried by W keeps its orientation
// relative to the others' (its rotation error on the orientations' own alignment); the centres'
// rotation differs from W by what the initial errors average to (0.2 to 3.8 deg on the bench).
struct InitialInRefined {
  Sim3d centers;  // identity when the centres do not determine one
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();

  // The initial pose carried into the refined model.
  colmap::Rigid3d Carry(const colmap::Rigid3d& initial) const {
    colmap::Rigid3d pose;
    pose.rotation =
        Eigen::Quaterniond(initial.rotation.toRotationMatrix() * orientation.transpose());
    pose.translation = -(pose.rotation * (centers * CameraCenter(initial)));
    return pose;
  }
};

InitialInRefined InitialToRefined(const std::map<image_t, colmap::Rigid3d>& initial,
                                  const colmap::Reconstruction& rec,
                                  const std::set<image_t>& images) {
  std::vector<Eigen::Vector3d> src, dst;
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (image_t id : images) {
    const colmap::Rigid3d& refined = rec.images.at(id).cam_from_world;
    src.push_back(CameraCenter(initial.at(id)));
    dst.push_back(CameraCenter(refined));
    sum += refined.rotation.toRotationMatrix().transpose() *
           initial.at(id).rotation.toRotationMatrix();
  }
  InitialInRefined placement;
  placement.centers = EstimateSim3Umeyama(src, dst).value_or(Sim3d());
  if (!images.empty()) placement.orientation = NearestRotation(sum);
  return placement;
}

// Rotation (degrees) and centre change (model units of rec) of each image against its initial
// pose carried by `placement`.
std::pair<double, double> PoseChange(const InitialInRefined& placement,
                                     const colmap::Rigid3d& initial,
                                     const colmap::Rigid3d& refined) {
  const colmap::Rigid3d carried = placement.Carry(initial);
  return {RotationAngleDeg(refined.rotation.toRotationMatrix() *
                           carried.rotation.toRotationMatrix().transpose()),
          (CameraCenter(refined) - CameraCenter(carried)).norm()};
}

// Guided matching in rec's geometry over the first selection's pairs and each image's nearest
// adjusted cameras (frames in `excluded` left out); replaces *tracks when it found any.
bool MatchGuided(const RefineOptions& options, int round, const std::vector<ImagePair>& first_pairs,
                 const FeatureMap& features, const std::set<image_t>& excluded,
                 const colmap::Reconstruction& rec, RefineReport* report,
                 std::vector<Track>* tracks) {
  PairSelectionOptions near = options.pairs;
  near.num_pose_neighbors = options.guided_matching.num_pose_neighbors;
  near.num_similar_images = 0;
  std::set<std::pair<image_t, image_t>> seen;
  std::vector<ImagePair> pairs;
  for (const std::vector<ImagePair>& list : {first_pairs, SelectPairs(near, rec, features)}) {
    for (const ImagePair& p : list) {
      if (excluded.count(p.image_id1) || excluded.count(p.image_id2)) continue;
      if (seen.insert({p.image_id1, p.image_id2}).second) pairs.push_back(p);
    }
  }
  const std::vector<VerifiedPair> guided = GuidedMatches(
      options.guided_matching, options.verification.min_num_inliers, rec, features, pairs);
  report->num_pairs_guided = 0;
  report->num_guided_matches = 0;
  report->num_guided_matches_contradicted = 0;
  report->num_pairs_guided_contradicted = 0;
  for (const VerifiedPair& v : guided) {
    const int kept = static_cast<int>(v.inliers.size());
    if (v.num_matches >= options.verification.min_num_inliers) {
      report->num_guided_matches_contradicted += v.num_matches - kept;
      report->num_pairs_guided_contradicted += v.method == VerificationMethod::kRejected;
    }
    if (v.method == VerificationMethod::kRejected) continue;
    ++report->num_pairs_guided;
    report->num_guided_matches += kept;
  }
  GTH_LOG(kInfo) << "refine: guided matching " << round + 1 << "/"
                 << options.guided_matching.num_rounds << ": " << report->num_guided_matches
                 << " matches in " << report->num_pairs_guided << " of " << pairs.size()
                 << " pairs (" << report->num_guided_matches_contradicted
                 << " contradicted the points, " << report->num_pairs_guided_contradicted
                 << " pairs rejected)";
  if (report->num_pairs_guided == 0) return false;
  *tracks = BuildTracks(guided, options.triangulation.min_track_length);
  report->num_tracks = static_cast<int>(tracks->size());
  return true;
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
  report.num_input_cameras = static_cast<int>(rec->cameras.size());
  report.camera_sharing = CameraSharingName(options.camera_sharing);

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

  // Cameras as the adjustment wants them.
  if (options.camera_sharing != CameraSharing::kPerImage) {
    ShareIntrinsics(options.camera_sharing == CameraSharing::kAuto
                        ? ExifCameras(image_dir, *rec)
                        : std::map<image_t, std::string>(),
                    rec);
  }
  if (options.square_pixel_tolerance >= 0) UseSquarePixels(options.square_pixel_tolerance, rec);
  if (options.radial == RadialRule::kOn) AddRadialDistortion(rec);
  // Distortion terms a camera has are refined unless the rule is off (a camera without any has
  // nothing to refine; the auto rule may add one below).
  BundleAdjustmentOptions ba_options = options.bundle_adjustment;
  ba_options.refine_radial_distortion = options.radial != RadialRule::kOff;
  std::map<camera_t, double> initial_focal;
  for (const auto& [id, camera] : rec->cameras) initial_focal[id] = MeanFocalLength(camera);

  // Priors: the initial poses and focal lengths, the position sigma in scene-scale units.
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [id, pose] : initial_poses) centers.push_back(CameraCenter(pose));
  {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& c : centers) mean += c / centers.size();
    double sum = 0;
    for (const auto& c : centers) sum += (c - mean).squaredNorm();
    report.scene_scale = std::sqrt(sum / centers.size());
  }
  // All cameras at one point (a rotation-only model): centres have no scale; one model unit.
  const double scale = report.scene_scale > 0 ? report.scene_scale : 1.0;
  AdjustmentPriors priors;
  priors.cam_from_world = initial_poses;
  priors.focal = initial_focal;
  priors.rotation_sigma_deg = options.priors.rotation_sigma_deg;
  priors.position_sigma = options.priors.position_sigma * scale;
  priors.focal_sigma = options.priors.focal_sigma;
  report.priors = options.priors.enabled;
  const AdjustmentPriors* use_priors = options.priors.enabled ? &priors : nullptr;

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
  std::vector<Track> tracks = BuildTracks(verified, options.triangulation.min_track_length);
  report.seconds.tracks = timer.Seconds();
  report.num_tracks = static_cast<int>(tracks.size());

  // 6: keypoints as points2D, points from the initial poses.
  SetKeypoints(features, rec);
  std::set<image_t> excluded;
  for (auto& [id, frame] : frames) {
    if (frame->num_verified_pairs == 0) {
      frame->status = FrameStatus::kUnmatched;
      frame->reason = "no verified image pair";
    }
  }
  timer.Restart();
  report.initial_triangulation = Triangulate(options.triangulation, tracks, rec, {}, &features);
  report.seconds.triangulation = timer.Seconds();
  const int min_observations = options.acceptance.min_observations;
  ExcludeWeakFrames(min_observations, frames, &excluded, rec);
  {
    const ReprojectionStats initial = ComputeReprojectionStats(*rec);
    report.initial_rms_px = initial.rms_px;
    for (auto& [id, rms] : initial.image_rms_px) frames.at(id)->initial_rms_px = rms;
  }

  // 7-9: adjust; verify the matches again in the adjusted geometry, triangulate their tracks
  // and adjust, a few times; match again in the adjusted geometry and adjust once more per
  // round; then the radial rule.
  timer.Restart();
  double other_seconds = 0;     // triangulation and guided matching inside this stage
  double reverify_seconds = 0;  // verification inside this stage
  auto adjust = [&](const BundleAdjustmentOptions& o, colmap::Reconstruction* r) {
    report.adjustments.push_back(BundleAdjust(o, r, {}, use_priors));
  };
  TriangulationOptions final_triangulation = options.triangulation;
  final_triangulation.max_reproj_error_px = options.bundle_adjustment.max_reproj_error_px;
  auto triangulate_and_adjust = [&](const std::string& what) {
    Timer stage;
    const TriangulationStats stats =
        Triangulate(final_triangulation, tracks, rec, excluded, &features);
    other_seconds += stage.Seconds();
    GTH_LOG(kInfo) << "refine: " << what << ": " << stats.num_points << " points from "
                   << stats.num_tracks << " tracks";
    ExcludeWeakFrames(min_observations, frames, &excluded, rec);
    if (!rec->points3D.empty()) {
      adjust(ba_options, rec);
      ExcludeWeakFrames(min_observations, frames, &excluded, rec);
    }
  };
  if (!rec->points3D.empty()) {
    adjust(ba_options, rec);
    ExcludeWeakFrames(min_observations, frames, &excluded, rec);
    // Against the adjusted poses, without RANSAC (see RefineOptions::num_retriangulation_rounds).
    VerificationOptions reverification = options.verification;
    reverification.ransac = false;
    for (int round = 0; round < options.num_retriangulation_rounds && !rec->points3D.empty();
         ++round) {
      std::map<image_t, Eigen::Matrix3d> before;
      for (const auto& [id, image] : rec->images) {
        if (!excluded.count(id)) before[id] = image.cam_from_world.rotation.toRotationMatrix();
      }
      // The first tracks hold the inliers of relative poses degrees off; the adjusted ones tell
      // the true matches from the look-alikes that fitted those poses.
      Timer stage;
      const std::vector<VerifiedPair> again =
          VerifyMatches(reverification, *rec, features, matches);
      tracks = BuildTracks(again, options.triangulation.min_track_length);
      reverify_seconds += stage.Seconds();
      const auto num_verified = std::count_if(
          again.begin(), again.end(),
          [](const VerifiedPair& v) { return v.method != VerificationMethod::kRejected; });
      triangulate_and_adjust("round " + std::to_string(round + 1) + "/" +
                             std::to_string(options.num_retriangulation_rounds) +
                             " in the adjusted geometry, " + std::to_string(num_verified) +
                             " pairs verified");
      double largest_change = 0;
      for (const auto& [id, rotation] : before) {
        if (excluded.count(id)) continue;
        largest_change = std::max(
            largest_change,
            RotationAngleDeg(rec->images.at(id).cam_from_world.rotation.toRotationMatrix() *
                             rotation.transpose()));
      }
      GTH_LOG(kInfo) << "refine: the round turned the cameras by at most " << largest_change
                     << " deg";
      if (largest_change <= options.retriangulation_min_change_deg) break;
    }
    const int rounds = options.guided_matching.enabled ? options.guided_matching.num_rounds : 0;
    for (int round = 0; round < rounds && !rec->points3D.empty(); ++round) {
      Timer stage;
      const bool matched =
          MatchGuided(options, round, pairs, features, excluded, *rec, &report, &tracks);
      other_seconds += stage.Seconds();
      if (!matched) break;
      triangulate_and_adjust("triangulation of the guided tracks");
    }
  }
  bool any_undistorted = false;
  for (const auto& [id, camera] : rec->cameras) any_undistorted |= !HasDistortion(camera);
  if (options.radial == RadialRule::kAuto && any_undistorted && !rec->points3D.empty()) {
    colmap::Reconstruction with_radial = *rec;
    AddRadialDistortion(&with_radial);
    BundleAdjustmentOptions radial_options = ba_options;
    radial_options.refine_radial_distortion = true;
    const BundleAdjustmentSummary summary =
        BundleAdjust(radial_options, &with_radial, {}, use_priors);
    const double before = ComputeReprojectionStats(*rec).median_px;
    const double after = ComputeReprojectionStats(with_radial).median_px;
    double focal_change = 0;
    for (const auto& [id, camera] : with_radial.cameras) {
      focal_change = std::max(
          focal_change, std::abs(MeanFocalLength(camera) / MeanFocalLength(rec->cameras.at(id)) - 1));
    }
    std::ostringstream decision;
    decision << std::setprecision(3) << "median error " << before << " px without, " << after
             << " px with a radial term, focal changed by " << 100 * focal_change << "%";
    const bool keep = summary.usable && after <= (1 - options.radial_min_gain) * before &&
                      focal_change <= options.radial_max_focal_change;
    report.radial_decision = (keep ? "added: " : "not added: ") + decision.str();
    if (keep) {
      *rec = std::move(with_radial);
      report.adjustments.push_back(summary);
      ExcludeWeakFrames(min_observations, frames, &excluded, rec);
    }
  } else {
    report.radial_decision = std::string("rule ") + RadialRuleName(options.radial) +
                             (any_undistorted ? "" : " (the cameras have distortion terms)");
  }

  // 10: acceptance. A rejected frame's observations go, the rest is adjusted again without it.
  for (int pass = 0; pass < 3 && !rec->points3D.empty(); ++pass) {
    std::set<image_t> accepted;
    for (const auto& [id, frame] : frames) {
      if (!excluded.count(id)) accepted.insert(id);
    }
    const ReprojectionStats stats = ComputeReprojectionStats(*rec);
    std::vector<double> frame_rms;
    for (const auto& [id, rms] : stats.image_rms_px) frame_rms.push_back(rms);
    const double max_rms =
        std::max(options.acceptance.max_rms_px, options.acceptance.rms_factor * UpperMedian(frame_rms));
    const InitialInRefined placement = InitialToRefined(initial_poses, *rec, accepted);
    const double model_scale = scale * placement.centers.scale;
    const std::map<image_t, int> anchored_counts = AnchoredObservations(*rec);
    bool rejected = false;
    for (image_t id : accepted) {
      FrameReport* frame = frames.at(id);
      const double rms = stats.image_rms_px.count(id) ? stats.image_rms_px.at(id) : 0;
      const auto [rotation, center] =
          PoseChange(placement, initial_poses.at(id), rec->images.at(id).cam_from_world);
      std::ostringstream reason;
      reason << std::setprecision(3);
      const int anchored = anchored_counts.count(id) ? anchored_counts.at(id) : 0;
      if (anchored < options.acceptance.min_anchored_observations) {
        frame->status = FrameStatus::kFewMatches;
        reason << anchored << " observations of points two other frames see (at least "
               << options.acceptance.min_anchored_observations << " needed)";
      } else if (rms > max_rms) {
        frame->status = FrameStatus::kHighError;
        reason << "RMS reprojection error " << rms << " px (at most " << max_rms << " px)";
      } else if (rotation > options.acceptance.max_rotation_change_deg ||
                 center > options.acceptance.max_position_change * model_scale) {
        frame->status = FrameStatus::kUnsupportedChange;
        reason << "moved " << rotation << " deg and " << center / model_scale
               << " scene scales from its initial pose (at most "
               << options.acceptance.max_rotation_change_deg << " deg, "
               << options.acceptance.max_position_change << ")";
      } else {
        continue;
      }
      frame->reason = reason.str();
      excluded.insert(id);
      RemoveImageObservations(id, rec);
      rejected = true;
    }
    if (!rejected) break;
    ExcludeWeakFrames(min_observations, frames, &excluded, rec);
    if (!rec->points3D.empty()) adjust(ba_options, rec);
    ExcludeWeakFrames(min_observations, frames, &excluded, rec);
  }
  report.seconds.bundle_adjustment = timer.Seconds() - other_seconds - reverify_seconds;
  report.seconds.triangulation += other_seconds;
  report.seconds.verification += reverify_seconds;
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

  // Prior-held poses: where the initial model put the frame relative to the accepted ones, in the
  // refined model (with priors that map stays near the identity); the initial pose itself when
  // fewer than three accepted frames determine the map.
  std::set<image_t> accepted;
  for (const auto& [id, frame] : frames) {
    if (!excluded.count(id)) accepted.insert(id);
  }
  const bool carried = accepted.size() >= 3;
  const InitialInRefined placement =
      carried ? InitialToRefined(initial_poses, *rec, accepted) : InitialInRefined();
  for (image_t id : excluded) {
    const colmap::Rigid3d& initial = initial_poses.at(id);
    rec->images.at(id).cam_from_world = carried ? placement.Carry(initial) : initial;
    frames.at(id)->prior_held_pose = true;
  }
  report.alignment_scale = placement.centers.scale;
  report.alignment_rotation_deg = RotationAngleDeg(placement.centers.rotation);
  report.alignment_orientation_rotation_deg = RotationAngleDeg(placement.orientation);
  report.alignment_disagreement_deg =
      RotationAngleDeg(placement.orientation * placement.centers.rotation.transpose());

  // Final numbers.
  const ReprojectionStats final_stats = ComputeReprojectionStats(*rec);
  report.final_rms_px = final_stats.rms_px;
  report.num_observations = final_stats.num_observations;
  report.num_points = static_cast<int>(rec->points3D.size());
  std::vector<double> changes;
  const std::map<image_t, int> anchored_counts = AnchoredObservations(*rec);
  for (auto& [id, frame] : frames) {
    frame->num_anchored_observations = anchored_counts.count(id) ? anchored_counts.at(id) : 0;
    frame->num_observations =
        final_stats.image_observations.count(id) ? final_stats.image_observations.at(id) : 0;
    frame->final_rms_px = final_stats.image_rms_px.count(id) ? final_stats.image_rms_px.at(id) : 0;
    const auto [rotation, center] =
        PoseChange(placement, initial_poses.at(id), rec->images.at(id).cam_from_world);
    frame->rotation_change_deg = rotation;
    frame->center_change = center / (scale * placement.centers.scale);
    if (frame->status == FrameStatus::kOk) changes.push_back(rotation);
    report.num_frames_ok += frame->status == FrameStatus::kOk;
    if (frame->status != FrameStatus::kOk) {
      GTH_LOG(kWarning) << "refine: image " << id << " '" << frame->name
                        << "': " << FrameStatusName(frame->status) << " (" << frame->reason
                        << "); it keeps its prior pose";
    }
  }
  report.median_rotation_change_deg = UpperMedian(changes);
  if (report.median_rotation_change_deg > options.acceptance.warn_rotation_change_deg) {
    std::ostringstream w;
    w << std::setprecision(3) << "the refined cameras differ from the initial ones by "
      << report.median_rotation_change_deg << " deg (median over the adjusted frames, more than "
      << options.acceptance.warn_rotation_change_deg
      << "): the initial model or the matches are wrong";
    report.warnings.push_back(w.str());
    GTH_LOG(kWarning) << "refine: " << report.warnings.back();
  }
  std::map<camera_t, int> users;
  for (const auto& [id, image] : rec->images) ++users[image.camera_id];
  for (const auto& [id, camera] : rec->cameras) {
    report.cameras.push_back({id, colmap::CameraModelName(camera.model_id), users[id],
                              initial_focal.count(id) ? initial_focal.at(id) : 0,
                              MeanFocalLength(camera), camera.params});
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
  j["num_pairs_guided"] = num_pairs_guided;
  j["num_guided_matches"] = num_guided_matches;
  j["num_guided_matches_contradicted"] = num_guided_matches_contradicted;
  j["num_pairs_guided_contradicted"] = num_pairs_guided_contradicted;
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
  json camera_list = json::array();
  for (const CameraReport& c : cameras) {
    camera_list.push_back({{"camera_id", c.camera_id},
                           {"model", c.model},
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
  json frame_list = json::array();
  for (const FrameReport& f : frames) {
    frame_list.push_back({{"image_id", f.image_id},
                          {"name", f.name},
                          {"status", FrameStatusName(f.status)},
                          {"prior_held_pose", f.prior_held_pose},
                          {"reason", f.reason},
                          {"num_features", f.num_features},
                          {"num_pairs", f.num_pairs},
                          {"num_verified_pairs", f.num_verified_pairs},
                          {"num_verified_matches", f.num_verified_matches},
                          {"num_observations", f.num_observations},
                          {"num_anchored_observations", f.num_anchored_observations},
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
      << " re-estimated pose, " << num_pairs_ransac << " RANSAC), " << num_pairs_guided
      << " with guided matches\n";
  for (const CameraReport& c : cameras) {
    out << "refine: camera " << c.camera_id << " " << c.model << " (" << c.num_images
        << " images): focal " << std::setprecision(1) << c.initial_focal << " -> " << c.final_focal
        << " px\n";
  }
  out << std::setprecision(3);
  if (!radial_decision.empty()) out << "refine: radial distortion " << radial_decision << "\n";
  out << "refine: RMS reprojection error " << initial_rms_px << " px -> " << final_rms_px << " px, "
      << num_iterations << " iterations in " << num_solves << " solves\n";
  out << "refine: the initial model in the refined one: its centres turned "
      << alignment_rotation_deg << " deg (scale " << alignment_scale << "), its orientations "
      << alignment_orientation_rotation_deg << " deg, " << alignment_disagreement_deg
      << " deg apart\n";
  out << std::setprecision(2) << "refine: time " << seconds.total << " s (features "
      << seconds.features << ", matching " << seconds.matching << ", verification "
      << seconds.verification << ", triangulation " << seconds.triangulation
      << ", bundle adjustment " << seconds.bundle_adjustment << ")\n";
  for (const FrameReport& f : frames) {
    if (f.status == FrameStatus::kOk) continue;
    out << "refine: image " << f.image_id << " '" << f.name << "': " << FrameStatusName(f.status)
        << " (" << f.reason << "), holds its prior pose\n";
  }
  for (const std::string& w : warnings) out << "refine: warning: " << w << "\n";
  return out.str();
}

}  // namespace gth::refine
