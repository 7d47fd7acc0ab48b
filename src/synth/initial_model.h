// Initial models as a feed-forward network gives them, made from a ground truth: what the
// refinement starts from in its benchmarks (tests/refine/initial_models_test, gth-synth
// --initial, tools/bench-scaling.sh), so that every bench perturbs the truth the same way.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "colmap_plugin/reconstruction.h"

namespace gth::synth {

// RMS distance of the camera centres from their centroid.
double SceneScale(const colmap::Reconstruction& rec);

// Rotates every camera by exactly `rotation_deg` about a random axis and moves its centre by
// exactly `translation` in a random direction (cam_from_world updated accordingly); a function
// of `seed` and the images' order.
void PerturbPoses(double rotation_deg, double translation, uint64_t seed, colmap::Reconstruction* rec);

// The independent errors (every frame its own) and the structured ones a feed-forward model
// makes: a drift along the sequence, the scene squashed or stretched as a whole, and the focal
// biased for every frame at once.
struct InitialModelError {
  double rotation_deg = 5;    // every rotation turned by exactly this much (after the drift)
  double center_percent = 6;  // every centre moved by exactly this share of the scene scale
  double focal_percent = 0;   // the focal length's error, the same for every image
  // The world turned for each frame by an angle growing linearly along the sequence (the images
  // in id order) from 0 to drift_deg at the last frame, about an axis that itself turns by 90
  // degrees over the sequence; the centres stay.
  double drift_deg = 0;
  // The centres moved towards their centroid along their thinnest axis (the true centres' least
  // principal direction) by this share of their distance from it; negative: stretched.
  double squash_percent = 0;
  std::string Name() const;  // e.g. "5 deg, 6%, focal +0%" (and ", drift 8 deg, squash 15%")
};

// "R:C:F" or "R:C:F:D:S" (rotation degrees, centre %, focal %, drift degrees, squash %); nullopt
// when it is not three or five numbers.
std::optional<InitialModelError> ParseInitialModelError(const std::string& text);

// One PINHOLE camera per image as gth-sfm writes them (fx = fy = `focal` times 1 + the focal
// error, the principal point at the image centre), the poses of `gt` squashed and drifted as
// `error` says and then perturbed by PerturbPoses, no points.
colmap::Reconstruction MakeInitialModel(const colmap::Reconstruction& gt, double focal, const InitialModelError& error,
                                        uint64_t seed);

}  // namespace gth::synth
