// The COLMAP database of a refinement, which COLMAP's own mapper and point_triangulator carry on
// from without a matching step of their own: the refined model's cameras and images (the same
// ids), every image's SIFT keypoints (its points2D in the refined model, in order) and
// descriptors in COLMAP's layout (uint8, 128 values, scaled as COLMAP's extractor scales its
// normalised descriptors), the raw matches of the pairs the refinement matched, and their last
// verification as two-view geometries (CALIBRATED, with E, F and cam2_from_cam1, for the pairs
// verified by a relative pose; DEGENERATE with no inliers for the rejected ones).
//
// The descriptors are OpenCV's SIFT (its bin order): they match each other, not descriptors that
// COLMAP's own extractor adds to the same database later.
#pragma once

#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction.h"
#include "refine/types.h"

namespace gth::refine {

// What the refinement matched (RefineReconstruction fills it on request).
struct RefineMatches {
  FeatureMap features;
  std::vector<PairMatches> matches;    // the first matching, raw
  std::vector<VerifiedPair> verified;  // its last verification (in the adjusted geometry)
};

// `refined`: the model RefineReconstruction left (its points2D are the features' keypoints).
colmap::Database RefinementDatabase(const colmap::Reconstruction& refined,
                                    const RefineMatches& matches);

// COLMAP's uint8 form of normalised SIFT descriptors: round(512 x), at most 255.
colmap::Descriptors DescriptorsToUnsignedByte(const DescriptorMatrix& descriptors);

}  // namespace gth::refine
