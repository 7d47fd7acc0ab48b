// Pi3's outputs -> the per-frame predictions the model builder takes (sfm/build_model.h), so
// `gth-sfm --model pi3` builds the same COLMAP model, report and files as VGGT.
//
// Pi3 predicts no intrinsics and no world-to-camera pose (docs/pi3.md §4-5):
//  * cam_from_world = inverse of the predicted camera-to-world pose [R | t]: (R^T, -R^T t).
//  * Intrinsics are fitted per frame by least squares to the local points: with (a, b) = (x/z, y/z)
//    of the local point of pixel (u, v) (integer pixel indices 0..W-1, 0..H-1, i.e. NetworkCamera's
//    pixel-index convention), the pinhole model u = fx a + cx, v = fy b + cy is fitted per axis
//    (ref: recover_intrinsic_from_rays_d in pi3/utils/geometry.py, same grid and least squares):
//      kCentredPrincipalPoint: cx = (W-1)/2, cy = (H-1)/2 fixed; fx = sum a (u - cx) / sum a^2
//                              (the reference's force_center_principal_point = True);
//      kFreePrincipalPoint:    fx, cx (and fy, cy) by ordinary linear regression of u on a.
//    Every pixel on image content (not padding) with a finite local point takes part
//    (unweighted, as the reference), unless fit_min_confidence excludes the low-confidence ones. A focal length outside the range that
//    corresponds to a field of view of [kMinFov, kMaxFov] (an untrained or failing network) is
//    clamped into it, with a warning.
//  * depth = z of the local points (> 0); world_points = Pi3's `points` (R local + t).
//  * confidence = sigmoid(conf logit) in (0, 1), Pi3's probability (the reference demo keeps
//    pixels with sigmoid > 0.1); depth_conf and points_conf both hold it.
//  * track_candidates are left empty: the caller fills them (e.g. from descriptor similarity).
#pragma once

#include <string>
#include <vector>

#include "core/tensor.h"
#include "image/preprocess.h"
#include "models/pi3.h"
#include "sfm/build_model.h"
#include "sfm/cameras.h"

namespace gth::sfm {

enum class Pi3IntrinsicsModel { kCentredPrincipalPoint, kFreePrincipalPoint };

struct Pi3ConversionOptions {
  Pi3IntrinsicsModel intrinsics = Pi3IntrinsicsModel::kCentredPrincipalPoint;
  // Pixels whose sigmoid(conf) is below this are left out of the intrinsics fit (0: every pixel,
  // the reference's choice). A frame with fewer than 16 such pixels is fitted on all of them.
  double fit_min_confidence = 0;
  // Per frame, where the image sits in the network input: only pixels on image content enter the
  // fit, not the white padding of pad mode or of a batch of mixed sizes (empty: every pixel).
  std::vector<image::ImageGeometry> content;
  int first_frame = 0;  // the index of the first frame, in messages (a run converting one at a time)
  void Check() const;  // throws gth::Error naming the option
};

// Per-frame quality of the intrinsics fit.
struct Pi3IntrinsicsFit {
  int64_t pixels = 0;    // pixels used
  double rms_px = 0;     // RMS of the residuals (u, v) - (fx a + cx, fy b + cy), pixels
  bool clamped = false;  // the focal length was clamped
};

// local_points [S, H, W, 3], points [S, H, W, 3], conf logits [S, H, W] or [S, H, W, 1],
// camera_poses [S, 4, 4] camera-to-world. A notice for each clamped focal length is appended to
// *warnings; per-frame fit quality to *fits (both may be null). Throws gth::Error on bad shapes.
FramePredictions Pi3ToFramePredictions(const Tensor& local_points,
                                       const Tensor& points,
                                       const Tensor& conf_logits,
                                       const Tensor& camera_poses,
                                       const Pi3ConversionOptions& options,
                                       std::vector<Notice>* warnings = nullptr,
                                       std::vector<Pi3IntrinsicsFit>* fits = nullptr);
// The same from a forward pass (needs the point, confidence and camera heads).
FramePredictions Pi3ToFramePredictions(const models::Pi3Outputs& outputs,
                                       const Pi3ConversionOptions& options,
                                       std::vector<Notice>* warnings = nullptr,
                                       std::vector<Pi3IntrinsicsFit>* fits = nullptr);

// Pieces exposed for tests.
// cam_from_world of a row-major 4x4 camera-to-world pose (its rotation block re-orthonormalised).
colmap::Rigid3d CamFromWorldOfPose(const float* pose);
// The least-squares pinhole of one frame's local points [H, W, 3] (mask: pixels to use, may be
// null).
NetworkCamera FitPi3Intrinsics(const float* local_points,
                               int width,
                               int height,
                               Pi3IntrinsicsModel model,
                               const std::vector<bool>* mask,
                               Pi3IntrinsicsFit* fit);

}  // namespace gth::sfm
