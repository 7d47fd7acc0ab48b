// The refinement tests' helpers around the synthetic scenes of gth_synth (the ring of cameras,
// the textured boxes and their renders: synth/trajectory.h, synth/render.h): exact projected
// points, pose perturbation, and a private Sim(3) alignment for measuring pose errors.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "synth/initial_model.h"
#include "synth/render.h"
#include "synth/scene.h"
#include "synth/trajectory.h"

namespace gth::refine::testing {

// Adds `num_points` points uniformly in the box [-extent, extent]^2 x [0, 2 extent] with an
// observation in every image that sees them (inside the image, in front); observations get
// Gaussian pixel noise of `noise_px`. Points seen by fewer than 2 images are dropped.
void AddProjectedPoints(
    int num_points, double extent, double noise_px, uint64_t seed, colmap::Reconstruction* rec);

// Median over cameras of the distance to the nearest other camera (centres at the same point
// excluded when possible).
double MedianBaseline(const colmap::Reconstruction& rec);

// The real scenes with ground truth: $GTH_SHARED_DATA, else ../shared/data beside the sources.
std::string SharedDataDir();
// The words of environment variable `name` (whitespace-separated), or of `fallback` when unset.
std::vector<std::string> EnvWords(const char* name, const char* fallback);

struct PoseErrors {
  int num_images = 0;  // matched by name
  double scale = 1;    // of the fitted Sim(3) est -> gt
  double max_rotation_deg = 0, mean_rotation_deg = 0;
  double max_position = 0, mean_position = 0;  // gt units
  double ate_rmse = 0;
  struct PerImage {
    std::string name;
    double rotation_deg = 0, position = 0;
    double rotation_aligned_deg = 0;  // after the best rotation of the orientations alone
  };
  double mean_rotation_aligned_deg = 0, max_rotation_aligned_deg = 0;
  double mean_relative_rotation_deg = 0;  // over all pairs: gauge-free
  std::vector<PerImage> per_image;
};
// Umeyama Sim(3) of the camera centres est -> gt (images matched by name), then per-image
// rotation and centre errors in gt's frame and units.
// `align_on`: the names whose centres fit the Sim(3) and whose orientations fit the rotation of
// `rotation_aligned_deg` (empty: all).
PoseErrors ComparePoses(const colmap::Reconstruction& est,
                        const colmap::Reconstruction& gt,
                        const std::set<std::string>& align_on = {});

}  // namespace gth::refine::testing
