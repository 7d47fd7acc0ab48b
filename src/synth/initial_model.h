// Initial models as a feed-forward network gives them, made from a ground truth: what the
// refinement starts from in its benchmarks (tests/refine/initial_models_test, gth-synth
// --initial, tools/bench-scaling.sh), so that every bench perturbs the truth the same way.
#pragma once

#include <cstdint>

#include "colmap_plugin/reconstruction.h"

namespace gth::synth {

// RMS distance of the camera centres from their centroid.
double SceneScale(const colmap::Reconstruction& rec);

// Rotates every camera by exactly `rotation_deg` about a random axis and moves its centre by
// exactly `translation` in a random direction (cam_from_world updated accordingly); a function
// of `seed` and the images' order.
void PerturbPoses(double rotation_deg, double translation, uint64_t seed, colmap::Reconstruction* rec);

struct InitialModelError {
  double rotation_deg = 5;    // every rotation turned by exactly this much
  double center_percent = 6;  // every centre moved by exactly this share of the scene scale
  double focal_percent = 0;   // the focal length's error, the same for every image
};

// One PINHOLE camera per image as gth-sfm writes them (fx = fy = `focal` times 1 + the focal
// error, the principal point at the image centre), the poses of `gt` perturbed by PerturbPoses,
// no points.
colmap::Reconstruction MakeInitialModel(const colmap::Reconstruction& gt, double focal, const InitialModelError& error,
                                        uint64_t seed);

}  // namespace gth::synth
