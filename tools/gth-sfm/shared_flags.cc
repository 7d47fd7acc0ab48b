#include "shared_flags.h"

#include "../common/cli_parse.h"
#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "sfm/cameras.h"

namespace gth::tools {

void SharedFlags::AddModel(CLI::App& app, sfm::SfmOptions* o) {
  app.add_flag("--overwrite", o->output.overwrite, "Replace an existing output folder");
  app.add_flag("--text", o->output.text, "Write the sparse model as TXT instead of BIN");
  app.add_option("--camera-model", camera_model,
                 "COLMAP camera model: PINHOLE, SIMPLE_PINHOLE, or SIMPLE_RADIAL, RADIAL, OPENCV (their "
                 "distortion 0 unless --camera-params gives it)")
      ->check(CLI::IsMember({"PINHOLE", "SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"}));
  app.add_flag("--shared-camera", o->model.shared_camera, "One camera for all images (they must have one size)");
  app.add_option("--camera-params", camera_params,
                 "Known intrinsics of every image, in original pixels, as COLMAP's "
                 "ImageReader.camera_params for --camera-model: f,cx,cy (SIMPLE_PINHOLE), fx,fy,cx,cy "
                 "(PINHOLE), f,cx,cy,k (SIMPLE_RADIAL), f,cx,cy,k1,k2 (RADIAL), fx,fy,cx,cy,k1,k2,p1,p2 "
                 "(OPENCV); exported as given and held by --refine (docs/cameras.md)");
  app.add_option("--cameras", o->cameras.model_dir,
                 "Known intrinsics per image: a COLMAP model folder (cameras and images, .bin or .txt) "
                 "whose image of the same name gives each image's camera");
  app.add_option("--exif-focal", exif_focal,
                 "The EXIF focal length where an image has one and no camera is given: prior (in place of "
                 "the network's, refined), fixed (held by --refine) or off")
      ->check(CLI::IsMember({"prior", "fixed", "off"}));
  app.add_option("--pose-priors", o->pose_priors.source,
                 "Known poses for --refine (or, without it, the frame the model is moved into): gps (the "
                 "images' EXIF GPS, east-north-up metres), a COLMAP model folder (by image name) or a TUM "
                 "trajectory file (by order)");
  app.add_option("--pose-prior-position", o->pose_priors.position_sigma,
                 "Camera-centre sigma of the pose priors, in their units (default: 3 m for GPS, 1% of "
                 "their scene scale otherwise)")
      ->check(kPositiveNumber);
  app.add_option("--pose-prior-rotation-deg", o->pose_priors.rotation_sigma_deg,
                 "Orientation sigma of a model's or trajectory's pose priors, degrees (default 1)")
      ->check(kPositiveNumber);
  app.add_option("--points", points, "3D points from the depth map unprojected with the predicted cameras (depth) or from the point head (pointmap)")
      ->check(CLI::IsMember({"depth", "pointmap"}));
  app.add_option("--conf-threshold", o->model.conf_threshold,
                 "Keep pixels whose confidence is at least this (VGGT confidences are >= 1)")
      ->check(kNonNegativeNumber);
  app.add_option("--conf-percentile", o->model.conf_percentile,
                 "Drop this percentage of the least confident pixels")
      ->check(NumberCheck([](double p) { return p >= 0 && p < 100; }, "in [0, 100)", "[0, 100)"));
  app.add_option("--max-points", o->model.max_points, "Point budget (0 = no limit)")
      ->check(kNonNegativeInteger);
  app.add_option("--subsample", subsample, "How to meet the budget: voxel (most confident point per voxel) or uniform (random)")
      ->check(CLI::IsMember({"voxel", "uniform"}));
  app.add_option("--track-views", o->model.max_track_views,
                 "Also observe each point in up to N other frames where the predicted depth agrees "
                 "(0 = single-view points)")
      ->check(kNonNegativeInteger);
  app.add_option("--min-track-length", o->model.min_track_length,
                 "Points seen in fewer views stay out of sparse/0 (points.ply keeps them)")
      ->check(kPositiveInteger);
  app.add_option("--track-depth-tolerance", o->model.track_depth_tolerance,
                 "Relative depth agreement required for a track view")
      ->check(kPositiveNumber);
  app.add_flag("--refine", o->refine, "Refine the model by bundle adjustment (Ceres) on SIFT tracks between related frames");
  refine_radial = refine::RadialRuleName(o->refine_options.radial);
  app.add_option("--refine-radial", refine_radial,
                 "With --refine: radial distortion, auto (default: added when it lowers the median "
                 "error by 10%), on (always added and refined) or off (never added)")
      ->check(CLI::IsMember({"auto", "on", "off"}));
}

void SharedFlags::AddRun(CLI::App& app) {
  app.add_option("--threads", threads, "Worker threads (0 = all CPUs)")->check(kNonNegativeInteger);
  app.add_flag("-q,--quiet", quiet, "Only errors and warnings");
  app.add_flag("-v,--verbose", verbose, "Debug output");
}

void SharedFlags::Apply(sfm::SfmOptions* o) const {
  SetLogLevel(quiet ? LogLevel::kWarning : verbose ? LogLevel::kDebug : LogLevel::kInfo);
  SetNumThreads(threads);
  o->model.camera_model = *colmap::CameraModelFromName(camera_model);  // checked by the parse
  o->cameras.exif_focal = exif_focal == "fixed" ? sfm::ExifFocalUse::kFixed
                          : exif_focal == "off" ? sfm::ExifFocalUse::kOff
                                                : sfm::ExifFocalUse::kPrior;
  o->model.points = points == "depth" ? sfm::PointSource::kDepth : sfm::PointSource::kPointMap;
  o->model.subsample = subsample == "voxel" ? sfm::Subsample::kVoxel : sfm::Subsample::kUniform;
  // Refinement shares one camera among images of one size and EXIF camera unless told to.
  if (o->model.shared_camera) o->refine_options.camera_sharing = refine::CameraSharing::kShared;
  o->refine_options.radial = refine::ParseRadialRule(refine_radial);  // checked by the parse
  try {
    if (!camera_params.empty()) o->cameras.params = sfm::ParseCameraParams(camera_params, o->model.camera_model);
    o->cameras.Check(o->model);
  } catch (const Error& e) {
    throw CLI::ValidationError(e.what());
  }
}

}  // namespace gth::tools
