#include "refine/refine.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include "core/check.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/stats.h"
#include "core/timer.h"
#include "image/exif.h"
#include "refine/camera_models.h"
#include "refine/features.h"
#include "refine/guided_matching.h"
#include "refine/matching.h"
#include "refine/pairs.h"
#include "refine/resection.h"
#include "refine/tracks.h"
#include "refine/verification.h"

namespace gth::refine {

namespace fs = std::filesystem;
using colmap::camera_t;
using colmap::image_t;

int ShareIntrinsics(const std::map<image_t, std::string>& group, colmap::Reconstruction* rec,
                    const std::set<camera_t>& held) {
  // Cameras of images with the same (model, width, height, group key).
  std::map<std::tuple<int, uint64_t, uint64_t, std::string>, std::vector<camera_t>> groups;
  std::map<camera_t, std::string> key_of;
  for (const auto& [id, image] : rec->images) {
    auto g = group.find(id);
    key_of.emplace(image.camera_id, g == group.end() ? std::string() : g->second);
  }
  for (const auto& [id, key] : key_of) {
    auto it = rec->cameras.find(id);
    if (it == rec->cameras.end() || held.count(id)) continue;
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

int UseSquarePixels(double tolerance, colmap::Reconstruction* rec, const std::set<camera_t>& held) {
  int changed = 0;
  for (auto& [id, camera] : rec->cameras) {
    if (camera.model_id != colmap::CameraModelId::kPinhole || camera.params.size() != 4 ||
        held.count(id))
      continue;
    const double fx = camera.params[0], fy = camera.params[1];
    if (!(std::abs(fx / fy - 1) <= tolerance)) continue;
    camera.model_id = colmap::CameraModelId::kSimplePinhole;
    camera.params = {0.5 * (fx + fy), camera.params[2], camera.params[3]};
    ++changed;
  }
  return changed;
}

void AddRadialDistortion(colmap::Reconstruction* rec, const std::set<camera_t>& held) {
  for (auto& [id, camera] : rec->cameras) {
    if (held.count(id)) continue;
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
    cameras[id] =
        image::ReadExif(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()).Camera();
  }
  return cameras;
}

// Images whose triangulated observations are below the minimum: their observations removed,
// status set (their pose is set from the prior at the end).
void ExcludeWeakFrames(int min_observations,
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
// their camera centres, the affine map of the centres that carries them (a feed-forward model
// squashes or stretches a scene as a whole), and the world rotation W that best carries their
// orientations (R_refined ~ R_initial W^T, the chordal mean). A frame carried by W keeps its
// orientation relative to the others' (its rotation error on the orientations' own alignment);
// the centres' rotation differs from W by what the initial errors average to (0.2 to 3.8 deg on
// the bench, more under a drift).
struct InitialInRefined {
  Sim3d centers;  // identity when the centres do not determine one
  // centre -> linear * centre + offset; the similarity where the centres determine no more.
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  Eigen::Matrix3d orientation = Eigen::Matrix3d::Identity();

  // The initial pose carried into the refined model.
  colmap::Rigid3d Carry(const colmap::Rigid3d& initial) const {
    colmap::Rigid3d pose;
    pose.rotation =
        Eigen::Quaterniond(initial.rotation.toRotationMatrix() * orientation.transpose());
    pose.translation = -(pose.rotation * (linear * CameraCenter(initial) + offset));
    return pose;
  }
};

// The affine map dst ~ A src + b, A drawn towards the similarity's linear part (ridge): along an
// axis where the source centres have under about a hundredth of their scatter (a ring's normal)
// the map is the similarity's, since the centres do not determine it.
void FitAffine(const std::vector<Eigen::Vector3d>& src,
               const std::vector<Eigen::Vector3d>& dst,
               InitialInRefined* placement) {
  const Sim3d& sim = placement->centers;
  placement->linear = sim.scale * sim.rotation;
  placement->offset = sim.translation;
  if (src.size() < 4) return;
  Eigen::Vector3d src_mean = Eigen::Vector3d::Zero(), dst_mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    src_mean += src[i] / src.size();
    dst_mean += dst[i] / src.size();
  }
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero(), scatter = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    cross += (dst[i] - dst_mean) * (src[i] - src_mean).transpose();
    scatter += (src[i] - src_mean) * (src[i] - src_mean).transpose();
  }
  const double ridge = 0.01 * scatter.trace();
  if (!(ridge > 0)) return;
  placement->linear = (cross + ridge * placement->linear) *
                      (scatter + ridge * Eigen::Matrix3d::Identity()).inverse();
  placement->offset = dst_mean - placement->linear * src_mean;
}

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
  FitAffine(src, dst, &placement);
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
bool MatchGuided(const RefineOptions& options,
                 int round,
                 const std::vector<ImagePair>& first_pairs,
                 const FeatureMap& features,
                 const std::set<image_t>& excluded,
                 const colmap::Reconstruction& rec,
                 RefineReport* report,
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
  GTH_LOG(kInfo) << "refine: guided matching " << round + 1 << " (of at most "
                 << options.guided_matching.max_rounds << "): " << report->num_guided_matches
                 << " matches in " << report->num_pairs_guided << " of " << pairs.size()
                 << " pairs (" << report->num_guided_matches_contradicted
                 << " contradicted the points, " << report->num_pairs_guided_contradicted
                 << " pairs rejected)";
  if (report->num_pairs_guided == 0) return false;
  *tracks = BuildTracks(guided, options.triangulation.min_track_length);
  report->num_tracks = static_cast<int>(tracks->size());
  return true;
}

// What one refinement carries from stage to stage.
struct RefineRun {
  explicit RefineRun(colmap::Reconstruction* model) : rec(model) {}
  RefineRun(const RefineRun&) = delete;
  colmap::Reconstruction* rec;
  RefineReport report;
  std::map<image_t, FrameReport*> frames;  // into report.frames, by image id
  std::map<image_t, colmap::Rigid3d> initial_poses;
  std::map<camera_t, double> initial_focal;
  std::set<camera_t> held_intrinsics;  // KnownGeometry::fixed_intrinsics
  std::set<image_t> excluded;  // not adjusted: they take their prior pose at the end
  double scale = 1;            // of the initial centres (the priors' and changes' unit)
  AdjustmentPriors priors;
  const AdjustmentPriors* use_priors = nullptr;  // null without priors
  BundleAdjustmentOptions ba_options;
  // Inside the adjustment stage, the seconds of its triangulations, guided matching and
  // verifications (reported under their own stages).
  double triangulation_seconds = 0, verification_seconds = 0;

  std::set<image_t> Accepted() const {
    std::set<image_t> accepted;
    for (const auto& [id, frame] : frames) {
      if (!excluded.count(id)) accepted.insert(id);
    }
    return accepted;
  }
  void ExcludeWeak(int min_observations) {
    ExcludeWeakFrames(min_observations, frames, &excluded, rec);
  }
  void Adjust(const BundleAdjustmentOptions& o) {
    report.adjustments.push_back(BundleAdjust(o, rec, {}, use_priors, held_intrinsics));
  }
};

// The first matches, their last verification, and its tracks.
struct Correspondences {
  FeatureMap features;
  std::vector<ImagePair> pairs;
  std::vector<PairMatches> matches;
  std::vector<VerifiedPair> verified;
  std::vector<Track> tracks;
};

// The model moved into the known poses' frame (see KnownGeometry), for the report.
RefineReport::PosePriorReport MoveIntoPriorFrame(const RefineOptions& options,
                                                 const PosePriors& priors,
                                                 colmap::Reconstruction* rec) {
  priors.Check();
  GTH_USER_CHECK(options.priors.enabled)
      << priors.source << ": pose priors need the soft priors (not --no-priors)";
  const Sim3d sim = PriorFrameFromModel(priors, *rec);
  TransformReconstruction(sim, rec);
  RefineReport::PosePriorReport report;
  report.source = priors.source;
  for (const auto& [id, prior] : priors.images) report.num_images += rec->images.count(id) > 0;
  report.position_sigma = priors.position_sigma;
  report.rotation_sigma_deg = priors.rotation_sigma_deg;
  report.alignment_scale = sim.scale;
  report.initial_rms = PriorResidual(priors, *rec);
  GTH_LOG(kInfo) << "refine: the model moved into the frame of " << priors.source << " ("
                 << report.num_images << " images, scale " << sim.scale << ", centres "
                 << report.initial_rms << " from their priors RMS)";
  return report;
}

// Every image file present, every camera known and supported, every pose finite.
void CheckModel(const std::string& image_dir, const colmap::Reconstruction& rec) {
  CheckImagesExist(image_dir, rec);
  for (const auto& [id, image] : rec.images) {
    auto camera = rec.cameras.find(image.camera_id);
    GTH_USER_CHECK(camera != rec.cameras.end())
        << "image " << id << " '" << image.name << "': camera " << image.camera_id
        << " is not in the model";
    CheckCameraSupported(camera->second);
    GTH_USER_CHECK(image.cam_from_world.rotation.norm() > 0 &&
                   image.cam_from_world.rotation.coeffs().allFinite() &&
                   image.cam_from_world.translation.allFinite())
        << "image " << id << " '" << image.name << "': pose is not finite";
  }
}

// The report's frames, and the initial poses (rotations normalised).
void StartReport(const RefineOptions& options, RefineRun* run) {
  colmap::Reconstruction& rec = *run->rec;
  RefineReport& report = run->report;
  report.num_images = static_cast<int>(rec.images.size());
  report.num_input_cameras = static_cast<int>(rec.cameras.size());
  report.camera_sharing = CameraSharingName(options.camera_sharing);
  report.frames.resize(rec.images.size());
  size_t i = 0;
  for (auto& [id, image] : rec.images) {
    image.cam_from_world.rotation.normalize();
    report.frames[i].image_id = id;
    report.frames[i].name = image.name;
    run->frames[id] = &report.frames[i++];
  }
  for (const auto& [id, image] : rec.images) run->initial_poses[id] = image.cam_from_world;
}

// Cameras as the adjustment wants them: shared, square pixels, a radial term when asked; the
// initial focal lengths (the focal priors).
void PrepareCameras(const RefineOptions& options, const std::string& image_dir, RefineRun* run) {
  colmap::Reconstruction* rec = run->rec;
  const std::set<camera_t>& held = run->held_intrinsics;
  if (options.camera_sharing != CameraSharing::kPerImage) {
    ShareIntrinsics(options.camera_sharing == CameraSharing::kAuto
                        ? ExifCameras(image_dir, *rec)
                        : std::map<image_t, std::string>(),
                    rec, held);
  }
  if (options.square_pixel_tolerance >= 0)
    UseSquarePixels(options.square_pixel_tolerance, rec, held);
  if (options.radial == RadialRule::kOn) AddRadialDistortion(rec, held);
  // Distortion terms a camera has are refined unless the rule is off (a camera without any has
  // nothing to refine; the auto rule may add one later).
  run->ba_options = options.bundle_adjustment;
  run->ba_options.refine_radial_distortion = options.radial != RadialRule::kOff;
  for (const auto& [id, camera] : rec->cameras) run->initial_focal[id] = MeanFocalLength(camera);
}

// Priors: the initial poses and focal lengths, the position sigma in scene-scale units; the known
// poses replace the initial ones where there are (their orientation only where they have one).
void SetPriors(const PriorOptions& options, const PosePriors& known, RefineRun* run) {
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [id, pose] : run->initial_poses) centers.push_back(CameraCenter(pose));
  run->report.scene_scale = RmsSpread(centers);
  // All cameras at one point (a rotation-only model): centres have no scale; one model unit.
  run->scale = run->report.scene_scale > 0 ? run->report.scene_scale : 1.0;
  AdjustmentPriors& priors = run->priors;
  priors.cam_from_world = run->initial_poses;
  priors.focal = run->initial_focal;
  priors.rotation_sigma_deg = options.rotation_sigma_deg;
  priors.position_sigma = options.position_sigma * run->scale;
  priors.focal_sigma = options.focal_sigma;
  for (const auto& [id, prior] : known.images) {
    if (!priors.cam_from_world.count(id)) continue;  // not in the model
    colmap::Rigid3d& pose = priors.cam_from_world.at(id);
    if (prior.cam_from_world) pose.rotation = *prior.cam_from_world;
    pose.translation = -(pose.rotation * prior.center);
    priors.pose_sigmas[id] = {
        prior.cam_from_world ? known.rotation_sigma_deg : options.rotation_sigma_deg,
        known.position_sigma};
  }
  run->report.priors = options.enabled;
  run->use_priors = options.enabled ? &priors : nullptr;
}

// Stages 1-5: features, pairs, matches, verification, tracks.
Correspondences FindCorrespondences(const RefineOptions& options,
                                    const std::string& image_dir,
                                    RefineRun* run) {
  const colmap::Reconstruction& rec = *run->rec;
  RefineReport& report = run->report;
  Correspondences c;
  Timer timer;
  PeakRssWindow window;
  // Ends a stage: its seconds and its peak memory; the next stage starts.
  auto done = [&](const char* name, double* seconds) {
    *seconds = timer.Seconds();
    report.peak_rss_bytes[name] = window.Peak();
    timer.Restart();
    window.Restart();
  };
  c.features = ExtractFeatures(options.sift, image_dir, rec);
  done("features", &report.seconds.features);
  for (auto& [id, f] : c.features)
    run->frames.at(id)->num_features = static_cast<int>(f.keypoints.size());
  c.pairs = SelectPairs(options.pairs, rec, c.features);
  done("pairs", &report.seconds.pairs);
  report.num_pairs_selected = static_cast<int>(c.pairs.size());
  for (const ImagePair& p : c.pairs) {
    ++run->frames.at(p.image_id1)->num_pairs;
    ++run->frames.at(p.image_id2)->num_pairs;
  }
  GTH_LOG(kInfo) << "refine: " << c.pairs.size() << " pairs selected for " << rec.images.size()
                 << " images";
  c.matches = MatchPairs(options.matching, c.pairs, c.features);
  done("matching", &report.seconds.matching);
  for (const PairMatches& m : c.matches) report.num_pairs_matched += !m.matches.empty();
  c.verified = VerifyMatches(options.verification, rec, c.features, c.matches);
  done("verification", &report.seconds.verification);
  for (const VerifiedPair& v : c.verified) {
    if (v.method == VerificationMethod::kRejected) continue;
    ++report.num_pairs_verified;
    report.num_pairs_initial_pose += v.method == VerificationMethod::kInitialPose;
    report.num_pairs_refined_pose += v.method == VerificationMethod::kRefinedPose;
    report.num_pairs_ransac += v.method == VerificationMethod::kRansac;
    for (image_t id : {v.pair.image_id1, v.pair.image_id2}) {
      ++run->frames.at(id)->num_verified_pairs;
      run->frames.at(id)->num_verified_matches += static_cast<int>(v.inliers.size());
    }
  }
  GTH_LOG(kInfo) << "refine: " << report.num_pairs_verified << " of " << c.pairs.size()
                 << " pairs verified (" << report.num_pairs_initial_pose << " by the initial pose, "
                 << report.num_pairs_refined_pose << " by the re-estimated pose, "
                 << report.num_pairs_ransac << " by RANSAC)";
  c.tracks = BuildTracks(c.verified, options.triangulation.min_track_length);
  done("tracks", &report.seconds.tracks);
  report.num_tracks = static_cast<int>(c.tracks.size());
  return c;
}

// Stage 6: the keypoints as points2D, the tracks' points from the initial poses.
void TriangulateFromInitialPoses(const RefineOptions& options,
                                 const Correspondences& c,
                                 RefineRun* run) {
  colmap::Reconstruction* rec = run->rec;
  SetKeypoints(c.features, rec);
  for (auto& [id, frame] : run->frames) {
    if (frame->num_verified_pairs == 0) {
      frame->status = FrameStatus::kUnmatched;
      frame->reason = "no verified image pair";
    }
  }
  Timer timer;
  PeakRssWindow window;
  run->report.initial_triangulation =
      Triangulate(options.triangulation, c.tracks, rec, {}, &c.features);
  run->report.seconds.triangulation = timer.Seconds();
  run->report.peak_rss_bytes["triangulation"] = window.Peak();
  run->ExcludeWeak(options.acceptance.min_observations);
  const ReprojectionStats initial = ComputeReprojectionStats(*rec);
  run->report.initial_rms_px = initial.rms_px;
  for (auto& [id, rms] : initial.image_rms_px) run->frames.at(id)->initial_rms_px = rms;
}

// The tracks triangulated in the current geometry (the adjustment's error bound) and adjusted.
void TriangulateAndAdjust(const RefineOptions& options,
                          const std::string& what,
                          const Correspondences& c,
                          RefineRun* run) {
  TriangulationOptions triangulation = options.triangulation;
  triangulation.max_reproj_error_px = options.bundle_adjustment.max_reproj_error_px;
  Timer stage;
  const TriangulationStats stats =
      Triangulate(triangulation, c.tracks, run->rec, run->excluded, &c.features);
  run->triangulation_seconds += stage.Seconds();
  GTH_LOG(kInfo) << "refine: " << what << ": " << stats.num_points << " points from "
                 << stats.num_tracks << " tracks";
  run->ExcludeWeak(options.acceptance.min_observations);
  if (!run->rec->points3D.empty()) {
    run->Adjust(run->ba_options);
    run->ExcludeWeak(options.acceptance.min_observations);
  }
}

// The priors on the initial poses re-centred on the adjusted model: each initial pose carried by
// how the initial model lies in it (InitialToRefined over the accepted frames: the orientations by
// their best rotation, the centres by their affine map, each fitted on its own). Where the initial
// errors are structured, the initial orientations as a whole are turned against the initial
// centres (a drift: by degrees) and the centres squashed; priors on both at once pull the adjusted
// orientations and centres apart by that much, a bend that the tracks of an object-centric scene
// hardly resist (lego with a drift to 8 degrees: its well-matched frames 1.0 degree off instead of
// 0.3). Known poses keep theirs (they are the frame).
void RecentrePriors(RefineRun* run) {
  const std::set<image_t> accepted = run->Accepted();
  if (accepted.size() < 3) return;
  const InitialInRefined placement = InitialToRefined(run->initial_poses, *run->rec, accepted);
  for (auto& [id, prior] : run->priors.cam_from_world) {
    if (!run->priors.pose_sigmas.count(id)) prior = placement.Carry(run->initial_poses.at(id));
  }
}

// The frames left out for too few inlier observations, resected (ResectionOptions) from their
// first verified matches to the adjusted points; those that pass take part again from that pose.
void Resect(const ResectionOptions& options, const Correspondences& c, RefineRun* run) {
  if (!options.enabled) return;
  for (auto it = run->excluded.begin(); it != run->excluded.end();) {
    FrameReport* frame = run->frames.at(*it);
    const Resection resection =
        frame->status == FrameStatus::kFewMatches
            ? ResectImage(options, *it, run->priors.cam_from_world.at(*it), c.verified, c.features,
                          *run->rec)
            : Resection();
    if (!resection.ok) {
      ++it;
      continue;
    }
    GTH_LOG(kInfo) << "refine: image " << *it << " '" << frame->name << "' resected: "
                   << resection.num_inliers << " of " << resection.num_correspondences
                   << " matches to points within " << options.max_error_px << " px, turned "
                   << resection.rotation_change_deg << " deg from its prior; it takes part again";
    run->rec->images.at(*it).cam_from_world = resection.cam_from_world;
    frame->status = FrameStatus::kOk;
    frame->reason.clear();
    frame->resected = true;
    ++run->report.num_frames_resected;
    it = run->excluded.erase(it);
  }
}

// The adjusted cameras' orientations, and the largest angle any of them (still adjusted) turned
// by since: a round of verification or guided matching that turns none by more than a tenth of a
// degree would find the same matches again.
std::map<image_t, Eigen::Matrix3d> AdjustedOrientations(const RefineRun& run) {
  std::map<image_t, Eigen::Matrix3d> orientations;
  for (const auto& [id, image] : run.rec->images) {
    if (run.excluded.count(id)) continue;
    orientations[id] = image.cam_from_world.rotation.toRotationMatrix();
  }
  return orientations;
}

double LargestTurnDeg(const std::map<image_t, Eigen::Matrix3d>& before, const RefineRun& run) {
  double largest = 0;
  for (const auto& [id, rotation] : before) {
    if (run.excluded.count(id)) continue;
    const Eigen::Matrix3d now = run.rec->images.at(id).cam_from_world.rotation.toRotationMatrix();
    largest = std::max(largest, RotationAngleDeg(now * rotation.transpose()));
  }
  GTH_LOG(kInfo) << "refine: the round turned the cameras by at most " << largest << " deg";
  return largest;
}

// The first matches verified again against the adjusted poses (without RANSAC, see
// RefineOptions::num_retriangulation_rounds), their tracks triangulated and adjusted, until a
// round turns no camera by more than retriangulation_min_change_deg. The first tracks hold the
// inliers of relative poses degrees off; the adjusted ones tell the true matches from the
// look-alikes that fitted those poses.
void VerifyAgainInAdjustedGeometry(const RefineOptions& options,
                                   Correspondences* c,
                                   RefineRun* run) {
  const colmap::Reconstruction& rec = *run->rec;
  VerificationOptions reverification = options.verification;
  reverification.ransac = false;
  for (int round = 0; round < options.num_retriangulation_rounds && !rec.points3D.empty();
       ++round) {
    RecentrePriors(run);
    Resect(options.resection, *c, run);
    const std::map<image_t, Eigen::Matrix3d> before = AdjustedOrientations(*run);
    Timer stage;
    const std::vector<VerifiedPair> again =
        VerifyMatches(reverification, rec, c->features, c->matches);
    c->tracks = BuildTracks(again, options.triangulation.min_track_length);
    run->verification_seconds += stage.Seconds();
    const auto num_verified = std::count_if(again.begin(), again.end(), [](const VerifiedPair& v) {
      return v.method != VerificationMethod::kRejected;
    });
    TriangulateAndAdjust(options,
                         "round " + std::to_string(round + 1) + "/" +
                             std::to_string(options.num_retriangulation_rounds) +
                             " in the adjusted geometry, " + std::to_string(num_verified) +
                             " pairs verified",
                         *c, run);
    if (LargestTurnDeg(before, *run) <= options.retriangulation_min_change_deg) break;
  }
}

// Stages 7-8: adjust; verify, triangulate and adjust again in the adjusted geometry; guided
// matching in it, each round triangulated and adjusted once more.
void AdjustInRounds(const RefineOptions& options, Correspondences* c, RefineRun* run) {
  if (run->rec->points3D.empty()) return;
  run->Adjust(run->ba_options);
  run->ExcludeWeak(options.acceptance.min_observations);
  VerifyAgainInAdjustedGeometry(options, c, run);
  const GuidedMatchingOptions& guided = options.guided_matching;
  const int rounds = guided.enabled ? guided.max_rounds : 0;
  for (int round = 0; round < rounds && !run->rec->points3D.empty(); ++round) {
    const std::map<image_t, Eigen::Matrix3d> before = AdjustedOrientations(*run);
    Timer stage;
    const bool matched = MatchGuided(options, round, c->pairs, c->features, run->excluded,
                                     *run->rec, &run->report, &c->tracks);
    run->triangulation_seconds += stage.Seconds();
    if (!matched) break;
    TriangulateAndAdjust(options, "triangulation of the guided tracks", *c, run);
    run->report.num_guided_rounds = round + 1;
    if (round + 1 >= guided.min_rounds && LargestTurnDeg(before, *run) <= guided.min_change_deg) {
      break;
    }
  }
}

// The radial rule (RadialRule::kAuto): a radial term is kept when it lowers the median error by
// radial_min_gain without moving a focal by more than radial_max_focal_change.
void ApplyRadialRule(const RefineOptions& options, RefineRun* run) {
  colmap::Reconstruction* rec = run->rec;
  bool any_undistorted = false;
  for (const auto& [id, camera] : rec->cameras)
    any_undistorted |= !HasDistortion(camera) && !run->held_intrinsics.count(id);
  if (options.radial != RadialRule::kAuto || !any_undistorted || rec->points3D.empty()) {
    run->report.radial_decision = std::string("rule ") + RadialRuleName(options.radial) +
                                  (any_undistorted ? "" : " (the cameras have distortion terms)");
    return;
  }
  colmap::Reconstruction with_radial = *rec;
  AddRadialDistortion(&with_radial, run->held_intrinsics);
  BundleAdjustmentOptions radial_options = run->ba_options;
  radial_options.refine_radial_distortion = true;
  const BundleAdjustmentSummary summary =
      BundleAdjust(radial_options, &with_radial, {}, run->use_priors, run->held_intrinsics);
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
  run->report.radial_decision = (keep ? "added: " : "not added: ") + decision.str();
  if (keep) {
    *rec = std::move(with_radial);
    run->report.adjustments.push_back(summary);
    run->ExcludeWeak(options.acceptance.min_observations);
  }
}

// Why an adjusted frame is not supported by its tracks (the status it then gets, and the
// reason), or kOk.
FrameStatus CheckFrame(const AcceptanceOptions& options,
                       int anchored,
                       double rms,
                       double max_rms,
                       double rotation,
                       double center,
                       double model_scale,
                       std::string* reason) {
  std::ostringstream why;
  why << std::setprecision(3);
  FrameStatus status = FrameStatus::kOk;
  if (anchored < options.min_anchored_observations) {
    status = FrameStatus::kFewMatches;
    why << anchored << " observations of points two other frames see (at least "
        << options.min_anchored_observations << " needed)";
  } else if (rms > max_rms) {
    status = FrameStatus::kHighError;
    why << "RMS reprojection error " << rms << " px (at most " << max_rms << " px)";
  } else if (rotation > options.max_rotation_change_deg ||
             center > options.max_position_change * model_scale) {
    status = FrameStatus::kUnsupportedChange;
    why << "moved " << rotation << " deg and " << center / model_scale
        << " scene scales from its initial pose (at most " << options.max_rotation_change_deg
        << " deg, " << options.max_position_change << ")";
  }
  *reason = why.str();
  return status;
}

// Stage 9: acceptance. A rejected frame's observations go and the rest is adjusted again without
// it, up to three times.
void AcceptFrames(const AcceptanceOptions& options, RefineRun* run) {
  colmap::Reconstruction* rec = run->rec;
  for (int pass = 0; pass < 3 && !rec->points3D.empty(); ++pass) {
    const std::set<image_t> accepted = run->Accepted();
    const ReprojectionStats stats = ComputeReprojectionStats(*rec);
    std::vector<double> frame_rms;
    for (const auto& [id, rms] : stats.image_rms_px) frame_rms.push_back(rms);
    const double max_rms =
        std::max(options.max_rms_px, options.rms_factor * UpperMedian(frame_rms));
    const InitialInRefined placement = InitialToRefined(run->initial_poses, *rec, accepted);
    const double model_scale = run->scale * placement.centers.scale;
    const std::map<image_t, int> anchored_counts = AnchoredObservations(*rec);
    bool rejected = false;
    for (image_t id : accepted) {
      FrameReport* frame = run->frames.at(id);
      const double rms = stats.image_rms_px.count(id) ? stats.image_rms_px.at(id) : 0;
      const auto [rotation, center] =
          PoseChange(placement, run->initial_poses.at(id), rec->images.at(id).cam_from_world);
      const int anchored = anchored_counts.count(id) ? anchored_counts.at(id) : 0;
      std::string reason;
      const FrameStatus status =
          CheckFrame(options, anchored, rms, max_rms, rotation, center, model_scale, &reason);
      if (status == FrameStatus::kOk) continue;
      frame->status = status;
      frame->reason = reason;
      run->excluded.insert(id);
      RemoveImageObservations(id, rec);
      rejected = true;
    }
    if (!rejected) break;
    run->ExcludeWeak(options.min_observations);
    if (!rec->points3D.empty()) run->Adjust(run->ba_options);
    run->ExcludeWeak(options.min_observations);
  }
}

// Prior-held poses: where the initial model put the frame relative to the accepted ones, in the
// refined model (with priors that map stays near the identity); the initial pose itself when
// fewer than three accepted frames determine the map. Returns the map.
InitialInRefined HoldRejectedFrames(RefineRun* run) {
  const std::set<image_t> accepted = run->Accepted();
  const bool carried = accepted.size() >= 3;
  const InitialInRefined placement =
      carried ? InitialToRefined(run->initial_poses, *run->rec, accepted) : InitialInRefined();
  for (image_t id : run->excluded) {
    const colmap::Rigid3d& initial = run->initial_poses.at(id);
    run->rec->images.at(id).cam_from_world = carried ? placement.Carry(initial) : initial;
    run->frames.at(id)->prior_held_pose = true;
  }
  RefineReport& report = run->report;
  report.alignment_scale = placement.centers.scale;
  report.alignment_rotation_deg = RotationAngleDeg(placement.centers.rotation);
  report.alignment_orientation_rotation_deg = RotationAngleDeg(placement.orientation);
  report.alignment_disagreement_deg =
      RotationAngleDeg(placement.orientation * placement.centers.rotation.transpose());
  return placement;
}

// The final numbers: per frame, per camera, and the warnings on the whole model.
void Summarize(const AcceptanceOptions& options,
               const InitialInRefined& placement,
               RefineRun* run) {
  const colmap::Reconstruction& rec = *run->rec;
  RefineReport& report = run->report;
  for (const BundleAdjustmentSummary& s : report.adjustments) {
    report.num_iterations += s.num_iterations;
    report.num_solves += static_cast<int>(s.rounds.size());
  }
  const ReprojectionStats final_stats = ComputeReprojectionStats(rec);
  report.final_rms_px = final_stats.rms_px;
  report.num_observations = final_stats.num_observations;
  report.num_points = static_cast<int>(rec.points3D.size());
  std::vector<double> changes;
  std::vector<Notice> held;  // logged grouped by status: one line for many frames
  const std::map<image_t, int> anchored_counts = AnchoredObservations(rec);
  for (auto& [id, frame] : run->frames) {
    frame->num_anchored_observations = anchored_counts.count(id) ? anchored_counts.at(id) : 0;
    frame->num_observations =
        final_stats.image_observations.count(id) ? final_stats.image_observations.at(id) : 0;
    frame->final_rms_px = final_stats.image_rms_px.count(id) ? final_stats.image_rms_px.at(id) : 0;
    const auto [rotation, center] =
        PoseChange(placement, run->initial_poses.at(id), rec.images.at(id).cam_from_world);
    frame->rotation_change_deg = rotation;
    frame->center_change = center / (run->scale * placement.centers.scale);
    if (frame->status == FrameStatus::kOk) changes.push_back(rotation);
    report.num_frames_ok += frame->status == FrameStatus::kOk;
    if (frame->status != FrameStatus::kOk) {
      const std::string status = FrameStatusName(frame->status);
      held.push_back({"refine: images that keep their prior pose (" + status + ")", frame->name,
                      "refine: image " + std::to_string(id) + " '" + frame->name + "': " + status +
                          " (" + frame->reason + "); it keeps its prior pose"});
    }
  }
  LogGrouped(LogLevel::kWarning, held, "the refinement report's frames");
  report.median_rotation_change_deg = UpperMedian(changes);
  if (report.median_rotation_change_deg > options.warn_rotation_change_deg) {
    std::ostringstream w;
    w << std::setprecision(3) << "the refined cameras differ from the initial ones by "
      << report.median_rotation_change_deg << " deg (median over the adjusted frames, more than "
      << options.warn_rotation_change_deg << "): the initial model or the matches are wrong";
    report.warnings.push_back(w.str());
    GTH_LOG(kWarning) << "refine: " << report.warnings.back();
  }
  std::map<camera_t, int> users;
  for (const auto& [id, image] : rec.images) ++users[image.camera_id];
  for (const auto& [id, camera] : rec.cameras) {
    report.cameras.push_back({id, colmap::CameraModelName(camera.model_id),
                              run->held_intrinsics.count(id) > 0, users[id],
                              run->initial_focal.count(id) ? run->initial_focal.at(id) : 0,
                              MeanFocalLength(camera), camera.params});
  }
}

}  // namespace

RefineReport RefineReconstruction(const RefineOptions& options,
                                  const std::string& image_dir,
                                  colmap::Reconstruction* rec,
                                  RefineMatches* matches,
                                  const KnownGeometry* known) {
  GTH_CHECK(rec != nullptr);
  options.Check();
  const KnownGeometry none;
  if (!known) known = &none;
  Timer total;
  PeakRssWindow whole;
  CheckModel(image_dir, *rec);  // before any work
  RefineRun run(rec);
  for (camera_t id : known->fixed_intrinsics)
    if (rec->cameras.count(id)) run.held_intrinsics.insert(id);
  if (!known->poses.empty()) run.report.pose_priors = MoveIntoPriorFrame(options, known->poses, rec);
  StartReport(options, &run);
  if (rec->images.empty()) {
    run.report.warnings.push_back("the model has no images; nothing to refine");
    GTH_LOG(kWarning) << "refine: " << run.report.warnings.back();
    run.report.seconds.total = total.Seconds();
    return std::move(run.report);
  }
  PrepareCameras(options, image_dir, &run);
  SetPriors(options.priors, known->poses, &run);
  Correspondences correspondences = FindCorrespondences(options, image_dir, &run);  // 1-5
  TriangulateFromInitialPoses(options, correspondences, &run);                      // 6
  Timer adjustment;
  PeakRssWindow adjustment_peak;
  AdjustInRounds(options, &correspondences, &run);  // 7-8
  run.report.peak_rss_bytes["bundle_adjustment"] = adjustment_peak.Peak();
  ApplyRadialRule(options, &run);
  AcceptFrames(options.acceptance, &run);  // 9
  RefineReport& report = run.report;
  report.seconds.bundle_adjustment =
      adjustment.Seconds() - run.triangulation_seconds - run.verification_seconds;
  report.seconds.triangulation += run.triangulation_seconds;
  report.seconds.verification += run.verification_seconds;
  if (rec->points3D.empty()) {
    report.warnings.push_back(
        "no point could be triangulated (too few matches, or cameras without baseline); every "
        "frame keeps its initial pose");
    GTH_LOG(kWarning) << "refine: " << report.warnings.back();
  }
  const InitialInRefined placement = HoldRejectedFrames(&run);
  Summarize(options.acceptance, placement, &run);
  if (report.pose_priors) report.pose_priors->final_rms = PriorResidual(known->poses, *rec);
  if (matches) *matches = {std::move(correspondences.features), std::move(correspondences.matches),
                           std::move(correspondences.verified)};
  report.seconds.total = total.Seconds();
  report.peak_rss_bytes["total"] = whole.Peak();
  return std::move(run.report);
}

}  // namespace gth::refine
