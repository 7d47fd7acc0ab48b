// Data passed between the refinement stages (features -> pairs -> matches -> verified matches ->
// tracks -> points). Everything is keyed by COLMAP image id; a feature is addressed by its index in
// ImageFeatures::keypoints, which becomes its POINT2D_IDX in the written model.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::refine {

using colmap::image_t;

// SIFT descriptors, one row per keypoint (row-major float32, 128 columns).
using DescriptorMatrix = Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor>;

struct ImageFeatures {
  // Keypoint positions in the CAMERA's pixel frame, COLMAP convention (the top-left corner of the
  // top-left pixel is (0, 0)): OpenCV's centre-origin positions + 0.5, then scaled from the image
  // file's resolution to the camera's.
  std::vector<Eigen::Vector2d> keypoints;
  DescriptorMatrix descriptors;
  // RGB colour of the image at each keypoint (for the points' colours).
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;
  // Size of the image file as decoded.
  int image_width = 0;
  int image_height = 0;
};
using FeatureMap = std::map<image_t, ImageFeatures>;

// An unordered pair, stored with image_id1 < image_id2.
struct ImagePair {
  image_t image_id1 = 0;
  image_t image_id2 = 0;
  bool by_pose = false;        // chosen as a pose neighbour
  bool by_similarity = false;  // chosen by descriptor similarity
  double similarity = 0;       // cosine similarity of the visual-word histograms, [0, 1]
};

struct FeatureMatch {
  uint32_t idx1 = 0;  // keypoint index in image_id1
  uint32_t idx2 = 0;  // keypoint index in image_id2
};

struct PairMatches {
  ImagePair pair;
  std::vector<FeatureMatch> matches;
};

// kGuided: found by guided matching in the adjusted geometry (guided_matching.h).
enum class VerificationMethod { kRejected, kInitialPose, kRefinedPose, kRansac, kGuided };
const char* VerificationMethodName(VerificationMethod method);

struct VerifiedPair {
  ImagePair pair;
  VerificationMethod method = VerificationMethod::kRejected;
  int num_matches = 0;                   // before verification
  double initial_pose_inlier_ratio = 0;  // fraction explained by the initial relative pose
  std::vector<FeatureMatch> inliers;     // empty when rejected
  // The relative pose cam2_from_cam1 that explains the inliers (translation of unit norm): the
  // initial, re-estimated or guided-matching pose, or the decomposition of RANSAC's essential
  // matrix.
  bool has_relative_pose = false;
  Eigen::Matrix3d relative_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d relative_translation = Eigen::Vector3d::Zero();
};

// One physical point seen in several images: at most one keypoint per image, sorted by image id.
struct Track {
  std::vector<colmap::TrackElement> elements;
};

}  // namespace gth::refine
