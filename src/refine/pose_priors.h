// Known camera poses as priors of the refinement (gth-sfm --pose-priors, docs/cameras.md): GPS
// positions in a local east-north-up frame, the poses of a COLMAP model, a TUM trajectory. A model
// is first brought into the priors' frame by the similarity that best maps its camera centres onto
// the priors' (the network's frame and scale are arbitrary); the adjustment then ties each image
// with a prior to it with the priors' sigmas, so that the result stays in their frame and scale
// (metres for GPS).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "core/geometry.h"

namespace gth::refine {

struct PosePrior {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // camera centre in the priors' frame
  std::optional<Eigen::Quaterniond> cam_from_world;  // the orientation, where the source has one
};

struct PosePriors {
  std::map<colmap::image_t, PosePrior> images;  // the images with a prior
  double position_sigma = 1;      // camera centre, the priors' units (metres for GPS), > 0
  double rotation_sigma_deg = 1;  // of the priors' orientations, > 0
  std::string source;             // for messages and the report
  bool empty() const { return images.empty(); }
  void Check() const;
};

// A WGS84 position.
struct Geodetic {
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;  // altitude above the ellipsoid
};
// `point` in the east-north-up frame at `origin`, metres: x east, y north, z up (both converted
// to Earth-centred coordinates on the WGS84 ellipsoid, the difference rotated into the origin's
// local frame).
Eigen::Vector3d EnuFromGeodetic(const Geodetic& point, const Geodetic& origin);

// The priors of COLMAP model folder `dir` (its images file: cam_from_world), for the model's
// images of the same name (`names`: image id -> name); images the folder does not hold get none.
std::map<colmap::image_t, PosePrior> ReadModelPosePriors(
    const std::string& dir, const std::map<colmap::image_t, std::string>& names);
// The priors of TUM trajectory `path` ("timestamp tx ty tz qx qy qz qw", camera-to-world, OpenCV
// camera axes): the i-th pose for the i-th image of `ids`, as the evaluation matches a
// trajectory (it names no image). gth::Error naming the file when the counts differ.
std::map<colmap::image_t, PosePrior> ReadTumPosePriors(const std::string& path,
                                                       const std::vector<colmap::image_t>& ids);

// The priors' frame from `rec`'s: the least-squares similarity (Umeyama, with scale) of the camera
// centres of the images with a prior onto the priors' centres. gth::Error naming the source when
// fewer than three images have one or their centres lie on a line (they fix no orientation).
Sim3d PriorFrameFromModel(const PosePriors& priors, const colmap::Reconstruction& rec);

// Where known poses come from and how far they are trusted (gth-sfm --pose-priors,
// --pose-prior-position, --pose-prior-rotation-deg; docs/cameras.md).
struct PosePriorOptions {
  // "gps" (the images' EXIF GPS), a COLMAP model folder (its images matched by name) or a TUM
  // trajectory file (matched by order); empty: none.
  std::string source;
  // Camera-centre sigma in the priors' units; 0: the source's default, kGpsPositionSigma metres
  // for GPS, kPosePriorRelativeSigma of the priors' scene scale (RMS distance of their centres
  // from their centroid) for a model or a trajectory, whose units are their own.
  double position_sigma = 0;
  double rotation_sigma_deg = 1;  // a model's or trajectory's orientations (GPS has none)
  bool gps() const { return source == "gps"; }
  void Check() const;  // gth::Error naming the option
};
constexpr double kGpsPositionSigma = 3;           // metres: a phone's or camera's GPS fix
constexpr double kPosePriorRelativeSigma = 0.01;  // of the scene scale

// The priors of `options.source` for the images `names` (image id -> file name), with its
// sigmas. GPS: `gps` holds the fixes (image id -> fix; images without one absent), converted to
// east-north-up metres at the fix of the lowest image id that has one. gth::Error naming the
// source when it cannot be read, or when fewer than three images get a prior (they could not
// place the model), before any work is done on the images.
PosePriors ReadPosePriors(const PosePriorOptions& options,
                          const std::map<colmap::image_t, std::string>& names,
                          const std::map<colmap::image_t, Geodetic>& gps);

// RMS distance of `rec`'s camera centres from their priors (the priors' units; 0 without any).
double PriorResidual(const PosePriors& priors, const colmap::Reconstruction& rec);

// Moves `rec` by the similarity new_from_old: camera centres and points mapped, orientations
// rotated (poses stay rigid, cam_from_world updated).
void TransformReconstruction(const Sim3d& new_from_old, colmap::Reconstruction* rec);

}  // namespace gth::refine
