#include "refine/database.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace gth::refine {

colmap::Descriptors DescriptorsToUnsignedByte(const DescriptorMatrix& d) {
  colmap::Descriptors out(d.rows(), d.cols());
  for (Eigen::Index r = 0; r < d.rows(); ++r)
    for (Eigen::Index c = 0; c < d.cols(); ++c)
      out(r, c) = static_cast<uint8_t>(std::clamp(std::round(512.0f * d(r, c)), 0.0f, 255.0f));
  return out;
}

namespace {

std::vector<colmap::FeatureMatch> ToColmap(const std::vector<FeatureMatch>& matches) {
  std::vector<colmap::FeatureMatch> out;
  out.reserve(matches.size());
  for (const FeatureMatch& m : matches) out.push_back({m.idx1, m.idx2});
  return out;
}

}  // namespace

colmap::Database RefinementDatabase(const colmap::Reconstruction& rec, const RefineMatches& m) {
  colmap::DatabaseFromReconstructionOptions options;
  options.matches_from_tracks = false;  // the refinement's own matches instead
  colmap::Database db = colmap::DatabaseFromReconstruction(rec, options);
  for (const auto& [id, features] : m.features) {
    if (!db.images.count(id)) continue;
    GTH_CHECK_EQ(static_cast<size_t>(db.keypoints.at(id).rows()), features.keypoints.size())
        << "image " << id << ": the model's points2D are not the refinement's keypoints";
    db.descriptors[id] = DescriptorsToUnsignedByte(features.descriptors);
  }
  for (const PairMatches& p : m.matches)
    if (!p.matches.empty()) db.SetMatches(p.pair.image_id1, p.pair.image_id2, ToColmap(p.matches));
  for (const VerifiedPair& v : m.verified) {
    if (v.num_matches == 0) continue;
    const image_t id1 = v.pair.image_id1, id2 = v.pair.image_id2;
    colmap::TwoViewGeometry geometry;
    geometry.config = static_cast<int>(colmap::TwoViewConfig::kDegenerate);
    if (v.method != VerificationMethod::kRejected && v.has_relative_pose) {
      colmap::Rigid3d rel;
      rel.rotation = Eigen::Quaterniond(v.relative_rotation).normalized();
      rel.translation = v.relative_translation;
      geometry = colmap::CalibratedTwoViewGeometry(rec.cameras.at(rec.images.at(id1).camera_id),
                                                   rec.cameras.at(rec.images.at(id2).camera_id),
                                                   rel, ToColmap(v.inliers));
    }
    db.SetTwoViewGeometry(id1, id2, std::move(geometry));
  }
  return db;
}

}  // namespace gth::refine
