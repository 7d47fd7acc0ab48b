#include "shared_flags.h"

#include "core/log.h"
#include "core/parallel.h"

namespace gth::tools {

void SharedFlags::AddModel(CLI::App& app, sfm::SfmOptions* o) {
  app.add_flag("--overwrite", o->overwrite, "Replace an existing output folder");
  app.add_flag("--text", o->text, "Write the sparse model as TXT instead of BIN");
  app.add_option("--camera-model", camera_model, "COLMAP camera model: PINHOLE or SIMPLE_PINHOLE")
      ->check(CLI::IsMember({"PINHOLE", "SIMPLE_PINHOLE"}));
  app.add_flag("--shared-camera", o->model.shared_camera, "One camera for all images (they must have one size)");
  app.add_option("--points", points, "3D points from the depth map unprojected with the predicted cameras (depth) or from the point head (pointmap)")
      ->check(CLI::IsMember({"depth", "pointmap"}));
  app.add_option("--conf-threshold", o->model.conf_threshold, "Keep pixels whose confidence is at least this (VGGT confidences are >= 1)");
  app.add_option("--conf-percentile", o->model.conf_percentile, "Drop this percentage of the least confident pixels");
  app.add_option("--max-points", o->model.max_points, "Point budget (0 = no limit)");
  app.add_option("--subsample", subsample, "How to meet the budget: voxel (most confident point per voxel) or uniform (random)")
      ->check(CLI::IsMember({"voxel", "uniform"}));
  app.add_option("--track-views", o->model.max_track_views, "Also observe each point in up to N other frames where the predicted depth agrees (0 = single-view points)");
  app.add_option("--min-track-length", o->model.min_track_length, "Points seen in fewer views stay out of sparse/0 (points.ply keeps them)");
  app.add_option("--track-depth-tolerance", o->model.track_depth_tolerance, "Relative depth agreement required for a track view");
  app.add_flag("--refine", o->refine, "Refine the model by bundle adjustment (Ceres) on SIFT tracks between related frames");
  app.add_flag("--refine-radial", refine_radial, "With --refine: always add and refine radial distortion (default: only when it lowers the median error by 10%)");
  app.add_flag("--refine-no-radial", refine_no_radial, "With --refine: never add radial distortion")->excludes("--refine-radial");
}

void SharedFlags::AddRun(CLI::App& app) {
  app.add_option("--threads", threads, "Worker threads (0 = all CPUs)");
  app.add_flag("-q,--quiet", quiet, "Only errors and warnings");
  app.add_flag("-v,--verbose", verbose, "Debug output");
}

void SharedFlags::Apply(sfm::SfmOptions* o) const {
  SetLogLevel(quiet ? LogLevel::kWarning : verbose ? LogLevel::kDebug : LogLevel::kInfo);
  SetNumThreads(threads);
  o->model.camera_model = camera_model == "PINHOLE" ? sfm::CameraModel::kPinhole : sfm::CameraModel::kSimplePinhole;
  o->model.points = points == "depth" ? sfm::PointSource::kDepth : sfm::PointSource::kPointMap;
  o->model.subsample = subsample == "voxel" ? sfm::Subsample::kVoxel : sfm::Subsample::kUniform;
  // Refinement shares one camera among images of one size and EXIF camera unless told to.
  if (o->model.shared_camera) o->refine_options.camera_sharing = refine::CameraSharing::kShared;
  o->refine_options.radial =
      refine_radial ? refine::RadialRule::kOn : refine_no_radial ? refine::RadialRule::kOff : refine::RadialRule::kAuto;
}

}  // namespace gth::tools
