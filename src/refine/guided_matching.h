// Matching guided by the current geometry (GuidedMatchingOptions): after an adjustment, where a
// keypoint can land in the other image of a pair is known to within a few pixels of a segment of
// its epipolar line (the segment between the nearest and the farthest depth the scene's points
// have in its camera), so its match is searched there only.
#pragma once

#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "refine/options.h"
#include "refine/types.h"

namespace gth::refine {

// For every pair, the mutual best matches inside the windows that pass the point-transfer check
// (GuidedMatchingOptions::transfer_*), as VerifiedPair with method kGuided, num_matches counting
// the window matches before the check (a pair with fewer than `min_num_matches` left, or that
// fails the check, is kRejected). Depth ranges come from
// rec's points (the observations of each image; all points when an image has none); a pair whose
// images have no point in front of them is rejected.
std::vector<VerifiedPair> GuidedMatches(const GuidedMatchingOptions& options,
                                        int min_num_matches,
                                        const colmap::Reconstruction& rec,
                                        const FeatureMap& features,
                                        const std::vector<ImagePair>& pairs);

}  // namespace gth::refine
