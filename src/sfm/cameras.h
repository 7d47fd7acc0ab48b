// From the network's camera predictions to COLMAP cameras and poses.
//
// VGGT's pose encoding (docs/vggt.md §8): [t (3), quaternion x y z w (4), fov_h, fov_w]
// of the camera-from-world transform in OpenCV axes; intrinsics fx = (W/2) / tan(fov_w/2),
// fy = (H/2) / tan(fov_h/2), principal point (W/2, H/2), where (W, H) is the network input size.
// VGGT's own unprojection uses integer pixel indices u, v with that K, so K maps camera points to
// pixel-index coordinates; in COLMAP's convention (pixel centre at +0.5) the same camera has
// principal point (W/2 + 0.5, H/2 + 0.5). Mapping to the original photograph then undoes the
// resize, the crop and the padding (image/preprocess.h, NetworkToOriginal).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "core/log.h"
#include "core/tensor.h"
#include "image/preprocess.h"

namespace gth::sfm {

struct NetworkCamera {
  colmap::Rigid3d cam_from_world;
  // Pixel-index convention of the network input (see above).
  double fx = 0, fy = 0, cx = 0, cy = 0;
};

// pose_enc [S, 9] at network size (width, height) -> one camera per frame. The quaternion is
// normalised as the reference's conversion does (R from s = 2 / |q|^2). A field of view outside
// [kMinFov, kMaxFov] (an untrained or failing network) is clamped into it, with one notice per
// such frame appended to *warnings (may be null).
constexpr double kMinFov = 0.0175;           // 1 degree
constexpr double kMaxFov = 3.14159265 - kMinFov;  // 179 degrees
std::vector<NetworkCamera> DecodePoseEncoding(const Tensor& pose_enc, int width, int height,
                                              std::vector<Notice>* warnings = nullptr);

// COLMAP PINHOLE parameters (fx, fy, cx, cy) in ORIGINAL image pixels for a network camera.
Eigen::Vector4d PinholeInOriginal(const NetworkCamera& camera, const image::ImageGeometry& geometry);

// World point of network pixel (u, v) (integer indices) at depth d, VGGT's unprojection:
// X_cam = ((u - cx) d / fx, (v - cy) d / fy, d), X_world = R^T (X_cam - t).
Eigen::Vector3d UnprojectPixel(const NetworkCamera& camera, int u, int v, double depth);

// Network pixel (u, v) (integer indices) -> the corresponding point in the original image
// (COLMAP convention): the centre of the network pixel, mapped back.
Eigen::Vector2d NetworkPixelToOriginal(const image::ImageGeometry& geometry, int u, int v);

// What is known of an image's camera before the network runs (docs/cameras.md), in ORIGINAL
// pixels: the whole camera (--camera-params, --cameras), or its focal length alone (EXIF), which
// then replaces the network's in a camera of the chosen model.
struct KnownIntrinsics {
  std::optional<colmap::Camera> camera;  // its camera_id is the model's: images of one id share it
  double focal = 0;                      // pixels; 0: not known
  bool fixed = false;                    // held by the refinement (else the focal is a prior)
  std::string source;                    // for the report: "--camera-params", "EXIF ..."
  bool known() const { return camera.has_value() || focal > 0; }
};

// The COLMAP camera models a known camera may have (those the refinement handles), and what
// their parameters are, as COLMAP's ImageReader.camera_params lists them: "f,cx,cy" for
// SIMPLE_PINHOLE, "fx,fy,cx,cy" for PINHOLE, "f,cx,cy,k" SIMPLE_RADIAL, "f,cx,cy,k1,k2" RADIAL,
// "fx,fy,cx,cy,k1,k2,p1,p2" OPENCV.
std::string CameraParamNames(colmap::CameraModelId model);  // empty for another model
// --camera-params as typed: comma-separated numbers ("1520.4, 1525.9, 302.32, 246.87"), checked
// against the model (count, finite, positive focal lengths). gth::Error starting with `what`
// (the option, or the camera of a --cameras model).
std::vector<double> ParseCameraParams(const std::string& text, colmap::CameraModelId model);
void CheckCameraParams(const std::vector<double>& params, colmap::CameraModelId model,
                       const std::string& what = "--camera-params");

// The known focal length against the network's (original pixels): above this relative
// difference (either way: max(known / network, network / known) - 1) the run warns, once.
constexpr double kFocalDisagreementBound = 0.2;
struct FocalComparison {
  int known = 0;        // images with a known focal
  int over = 0;         // of them, beyond the bound
  double largest = 0;   // the largest relative difference
  int at = -1;          // its image (-1: none known)
};
// `focals`: per image {known, network} (known 0: none known).
FocalComparison CompareFocals(const std::vector<std::pair<double, double>>& focals);
// One line when some image is beyond the bound, naming how many and the largest; empty when none.
std::string FocalDisagreementWarning(const std::vector<std::pair<double, double>>& focals,
                                     const std::vector<std::string>& names);

}  // namespace gth::sfm
