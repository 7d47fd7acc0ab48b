// Rendering a TexturedScene through a COLMAP camera: every sample is the exact ray cast
// (synth::Intersect), made fast by culling: the image is cut into tiles, and each tile tests only
// the rectangles whose projection can reach it (a conservative bound, so no hit is lost: the
// render equals the brute-force ray cast bit for bit).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "synth/scene.h"

namespace gth::synth {

struct RenderedView {
  int width = 0, height = 0;
  // Row-major 8-bit BGR: 2x2 rays a pixel (at its quarter points), averaged (anti-aliasing).
  std::vector<uint8_t> bgr;
  // Camera z (metres) of the surface hit by the ray through each pixel's centre (COLMAP's
  // convention: (col + 0.5, row + 0.5)); 0 where it hits nothing. Empty unless asked for.
  std::vector<float> depth;
};

// Any camera model of refine/camera_models.h (distortion included).
RenderedView Render(const TexturedScene& scene,
                    const colmap::Camera& camera,
                    const colmap::Rigid3d& cam_from_world,
                    bool with_depth);

// PNG via OpenCV; gth::Error naming the file when it cannot be written.
void WritePng(const RenderedView& view, const std::string& path);

// Renders the images of `rec` (at their camera size) into `dir` as PNG, named as in the model.
void RenderTexturedScene(const TexturedScene& scene,
                         const colmap::Reconstruction& rec,
                         const std::string& dir);

}  // namespace gth::synth
