// Pair selection: pose neighbours (distance, viewing angle), co-located cameras, descriptor
// similarity.
#include "refine/pairs.h"

#include <gtest/gtest.h>

#include <random>
#include <set>

#include "core/check.h"
#include "refine/camera_models.h"
#include "synthetic_scene.h"

namespace gth::refine {
namespace {

std::set<std::pair<image_t, image_t>> AsSet(const std::vector<ImagePair>& pairs) {
  std::set<std::pair<image_t, image_t>> s;
  for (const ImagePair& p : pairs) {
    EXPECT_LT(p.image_id1, p.image_id2);
    s.insert({p.image_id1, p.image_id2});
  }
  EXPECT_EQ(s.size(), pairs.size()) << "a pair was listed twice";
  return s;
}

TEST(SelectPairs, RingNeighboursByPose) {
  synth::RingOptions ring;
  ring.num_images = 12;
  ring.target_jitter = 0;
  ring.height_jitter = 0;
  const colmap::Reconstruction rec = synth::MakeRing(ring);
  PairSelectionOptions options;
  options.num_pose_neighbors = 2;
  options.num_similar_images = 0;
  const auto pairs = AsSet(SelectPairs(options, rec, {}));
  // Exactly the 12 ring edges.
  ASSERT_EQ(pairs.size(), 12u);
  for (image_t i = 1; i <= 12; ++i) {
    const image_t next = i % 12 + 1;
    EXPECT_TRUE(pairs.count({std::min(i, next), std::max(i, next)})) << i << "-" << next;
  }
}

TEST(SelectPairs, ViewingAngleExcludesCamerasFacingAway) {
  // Camera 2 sits next to camera 1 but looks the other way; camera 3 is farther but parallel.
  colmap::Reconstruction rec = synth::MakeRing(synth::RingOptions());
  colmap::Reconstruction three;
  three.cameras = rec.cameras;
  for (image_t id : {1u, 2u, 3u}) three.images[id] = rec.images.at(1);
  for (auto& [id, image] : three.images) {
    image.image_id = id;
    image.camera_id = 1;
  }
  const Eigen::Vector3d c1 = CameraCenter(three.images.at(1).cam_from_world);
  auto place = [&](image_t id, const Eigen::Quaterniond& q, const Eigen::Vector3d& center) {
    three.images.at(id).cam_from_world.rotation = q;
    three.images.at(id).cam_from_world.translation = -(q * center);
  };
  const Eigen::Quaterniond q1 = three.images.at(1).cam_from_world.rotation;
  place(2, Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())) * q1,
        c1 + Eigen::Vector3d(0.1, 0, 0));
  place(3, q1, c1 + Eigen::Vector3d(0, 0, 1.0));
  PairSelectionOptions options;
  options.num_pose_neighbors = 1;
  options.num_similar_images = 0;
  options.max_view_angle_deg = 90;
  const auto pairs = AsSet(SelectPairs(options, three, {}));
  EXPECT_TRUE(pairs.count({1, 3}));
  EXPECT_FALSE(pairs.count({1, 2}));
}

TEST(SelectPairs, CoLocatedCamerasAreRankedByViewingAngle) {
  // All centres at one point (a rotating camera): distances are all zero.
  colmap::Reconstruction rec = synth::MakeRing(synth::RingOptions());
  colmap::Reconstruction spin;
  spin.cameras = rec.cameras;
  for (image_t id = 1; id <= 8; ++id) {
    colmap::Image image = rec.images.at(1);
    image.image_id = id;
    image.camera_id = 1;
    image.cam_from_world.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(id * 20 * M_PI / 180, Eigen::Vector3d::UnitY()));
    image.cam_from_world.translation = Eigen::Vector3d::Zero();
    spin.images[id] = image;
  }
  PairSelectionOptions options;
  options.num_pose_neighbors = 2;
  options.num_similar_images = 0;
  const auto pairs = AsSet(SelectPairs(options, spin, {}));
  // Each camera's two nearest in angle: the 7 neighbours 20 degrees apart, and for the two end
  // cameras the one 40 degrees away.
  std::set<std::pair<image_t, image_t>> expected = {{1, 3}, {6, 8}};
  for (image_t a = 1; a < 8; ++a) expected.insert({a, a + 1});
  EXPECT_EQ(pairs, expected);
}

TEST(SelectPairs, SimilarDescriptorsArePaired) {
  // Pose neighbours off; images 1 and 4 share their descriptors, 2 and 3 are unrelated noise.
  colmap::Reconstruction rec = synth::MakeRing(synth::RingOptions());
  while (rec.images.size() > 4) rec.images.erase(std::prev(rec.images.end()));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  auto random_features = [&](int n) {
    ImageFeatures f;
    f.descriptors.resize(n, 128);
    for (int r = 0; r < n; ++r) {
      // Clustered descriptors: a few prototypes plus noise, like real SIFT words.
      for (int c = 0; c < 128; ++c) f.descriptors(r, c) = u(rng) * u(rng);
      f.descriptors.row(r).normalize();
    }
    f.keypoints.assign(n, Eigen::Vector2d::Zero());
    return f;
  };
  FeatureMap features;
  features[1] = random_features(400);
  features[2] = random_features(400);
  features[3] = random_features(400);
  features[4] = features[1];
  PairSelectionOptions options;
  options.num_pose_neighbors = 0;
  options.num_similar_images = 1;
  options.vocabulary_size = 16;
  const auto histograms = VisualWordHistograms(options, features);
  ASSERT_EQ(histograms.size(), 4u);
  const std::vector<ImagePair> pairs = SelectPairs(options, rec, features);
  bool found = false;
  for (const ImagePair& p : pairs) {
    if (p.image_id1 == 1 && p.image_id2 == 4) {
      found = true;
      EXPECT_TRUE(p.by_similarity);
      EXPECT_NEAR(p.similarity, 1.0, 1e-5);
    }
  }
  EXPECT_TRUE(found);
}

TEST(SelectPairs, EmptyInputsGiveNoPairs) {
  EXPECT_TRUE(SelectPairs(PairSelectionOptions(), colmap::Reconstruction(), {}).empty());
  colmap::Reconstruction one = synth::MakeRing(synth::RingOptions());
  while (one.images.size() > 1) one.images.erase(std::prev(one.images.end()));
  EXPECT_TRUE(SelectPairs(PairSelectionOptions(), one, {}).empty());
  PairSelectionOptions bad;
  bad.max_view_angle_deg = 0;
  EXPECT_THROW(SelectPairs(bad, one, {}), gth::Error);
}

}  // namespace
}  // namespace gth::refine
