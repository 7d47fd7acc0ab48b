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
#include <string>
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

}  // namespace gth::sfm
