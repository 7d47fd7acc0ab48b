// Resection: one image's pose from its matches to the points of the adjusted images, for a frame
// that an adjustment left without enough inlier observations (see ResectionOptions).
#pragma once

#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/options.h"
#include "refine/types.h"

namespace gth::refine {

struct Resection {
  bool ok = false;                  // the options' thresholds met
  colmap::Rigid3d cam_from_world;   // the estimate (the prior when nothing was estimated)
  int num_correspondences = 0;      // keypoints of the image matched to a point
  int num_inliers = 0;
  double rotation_change_deg = 0;   // from the prior
};

// The 2D-3D correspondences are the inliers of `verified` between `image_id` and other images
// whose keypoint carries a point3D_id in `rec` (one per keypoint of `image_id`: the point most
// of its matches name). `prior` is the pose the rotation change is measured from. Deterministic.
Resection ResectImage(const ResectionOptions& options,
                      colmap::image_t image_id,
                      const colmap::Rigid3d& prior,
                      const std::vector<VerifiedPair>& verified,
                      const FeatureMap& features,
                      const colmap::Reconstruction& rec);

}  // namespace gth::refine
