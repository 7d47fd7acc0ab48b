// The interactive 3D view in report.html: the point cloud and every camera's frustum (anchor
// frames in red, the others in blue), orbit (drag), pan (shift-drag or right-drag), zoom (wheel),
// reset (double-click), and a full-window mode (the report's #view3d link). Everything is inline:
// the data (positions as base64 float32, colours as base64 bytes) and our own small canvas-2D
// renderer, so the page works offline and from any folder.
//
// After drawing, the canvas element carries data-cameras (cameras in the data), data-drawn-cameras
// (frusta in front of the eye in the last frame), data-anchors and data-points, so a headless
// browser can check what it drew.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::sfm {

// At most this many points are embedded (evenly decimated in point-id order).
constexpr int64_t kViewerPointBudget = 30000;

// `cameras`: the images and cameras to draw (anchors: frame indices, image id - 1); `points`: the
// cloud (may be the same model).
std::string PointCloudViewerHtml(const colmap::Reconstruction& cameras, const colmap::Reconstruction& points,
                                 const std::vector<int>& anchors, int64_t max_points = kViewerPointBudget);

// Standard base64 (RFC 4648, with padding), for the embedded arrays.
std::string Base64(const uint8_t* data, size_t size);

}  // namespace gth::sfm
