// Frame descriptors and the similarity matrix that anchor selection runs on.
//
// Without MegaLoc weights we describe a frame by its DINOv2 patch tokens (the VGGT encoder's
// normalised output, computed anyway), mean-pooled and L2-normalised. DINOv2 features are strong
// for place recognition (AnyLoc aggregates the same features), and mean pooling keeps what the
// frame shows while discarding where; docs/descriptors.md measures how well this proxy
// tracks true view overlap on the real scenes.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "core/tensor.h"

namespace gth::sfm {

// [S, N, C] tokens -> [S, C] unit descriptors (mean over N, then L2).
Eigen::MatrixXf PooledDescriptors(const Tensor& tokens);
// Unit descriptors [S, D] -> S x S cosine similarity D D^T (float32, as the reference).
Eigen::MatrixXf CosineSimilarity(const Eigen::MatrixXf& descriptors);

// How well anchors cover the frames: for each frame the similarity to its most similar anchor.
struct AnchorCoverage {
  std::vector<double> per_frame;
  double mean = 0, min = 0;
};
AnchorCoverage ComputeCoverage(const Eigen::MatrixXf& similarity, const std::vector<int>& anchors);

}  // namespace gth::sfm
