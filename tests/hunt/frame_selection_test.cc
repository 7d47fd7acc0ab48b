#include "hunt/frame_selection.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/check.h"

namespace gth::hunt {
namespace {

// The method doc's worked example: S_ij = exp(-|i - j| / 10), N = 12.
Eigen::MatrixXf ExpSimilarity(int n) {
  Eigen::MatrixXf s(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) s(i, j) = std::exp(-std::abs(i - j) / 10.0f);
  return s;
}

FrameSelectionOptions Diverse(int k, bool self) {
  FrameSelectionOptions o;
  o.strategy = FrameStrategy::kDiverse;
  o.top_k = k;
  o.include_self = self;
  return o;
}

TEST(Diverse, WorkedExampleSharedAnchors) {
  FrameNeighbors nb = SelectFrames(Diverse(4, false), ExpSimilarity(12), {});
  ASSERT_EQ(nb.size(), 12u);
  for (const auto& row : nb) EXPECT_EQ(row, (std::vector<int>{0, 5, 8, 11}));
  EXPECT_TRUE(IsShared(nb));
}

TEST(Diverse, WorkedExampleIncludeSelfReplacesLastPick) {
  FrameNeighbors nb = SelectFrames(Diverse(4, true), ExpSimilarity(12), {});
  EXPECT_EQ(nb[3], (std::vector<int>{0, 3, 5, 11}));
  EXPECT_EQ(nb[6], (std::vector<int>{0, 5, 6, 11}));
  EXPECT_EQ(nb[5], (std::vector<int>{0, 5, 8, 11}));  // already an anchor: unchanged
  EXPECT_FALSE(IsShared(nb));
}

TEST(Diverse, TiesGoToTheLowestIndexAndFrameZeroIsFirst) {
  // All off-diagonal similarities equal: every step is a tie.
  Eigen::MatrixXf s = Eigen::MatrixXf::Constant(6, 6, 0.5f);
  s.diagonal().setOnes();
  std::vector<int> picks = FarthestPointSampling(s.cast<double>().maxCoeff() - s.cast<double>().array(), 3,
                                                 std::vector<double>(6, INFINITY), std::vector<bool>(6, true));
  EXPECT_EQ(picks, (std::vector<int>{0, 1, 2}));
}

TEST(Diverse, PicksTheLeastSimilarFrameSecond) {
  Eigen::MatrixXf s = Eigen::MatrixXf::Constant(5, 5, 0.9f);
  s.diagonal().setOnes();
  s(0, 3) = s(3, 0) = 0.1f;
  std::vector<int> picks = FarthestPointSampling(s.cast<double>().maxCoeff() - s.cast<double>().array(), 2,
                                                 std::vector<double>(5, INFINITY), std::vector<bool>(5, true));
  EXPECT_EQ(picks, (std::vector<int>{0, 3}));
}

TEST(Diverse, KAtLeastNGivesAllFrames) {
  for (int k : {5, 7}) {
    FrameNeighbors nb = SelectFrames(Diverse(k, false), ExpSimilarity(5), {});
    for (const auto& row : nb) EXPECT_EQ(row, (std::vector<int>{0, 1, 2, 3, 4}));
  }
  EXPECT_THROW(SelectFrames(Diverse(0, false), ExpSimilarity(5), {}), Error);
}

TEST(Diverse, MaskRestrictsCandidatesAndMayShortenRows) {
  CandidateMask mask = CandidateMask::Constant(6, 6, true);
  mask.col(0).setConstant(false);  // nobody may pick frame 0
  for (int i = 0; i < 6; ++i) mask(i, 5) = i < 3;
  FrameNeighbors nb = SelectFrames(Diverse(3, false), ExpSimilarity(6), mask);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(nb[i].size(), 3u);
    for (int f : nb[i]) EXPECT_NE(f, 0);
    if (i >= 3) {
      for (int f : nb[i]) EXPECT_NE(f, 5);
    }
  }
  CandidateMask tight = CandidateMask::Constant(6, 6, false);
  tight(2, 4) = true;
  EXPECT_EQ(SelectFrames(Diverse(3, false), ExpSimilarity(6), tight)[2], (std::vector<int>{4}));
}

TEST(DiverseSelf, SeededByTheQuery) {
  FrameSelectionOptions o = Diverse(3, true);
  o.strategy = FrameStrategy::kDiverseSelf;
  FrameNeighbors nb = SelectFrames(o, ExpSimilarity(12), {});
  // Distance grows with |i - j|. Query 0: itself, the farthest frame (11), then the frame farthest
  // from both: min(j, 11 - j) peaks at 5 and 6, the tie goes to 5.
  EXPECT_EQ(nb[0], (std::vector<int>{0, 5, 11}));
  EXPECT_EQ(nb[11], (std::vector<int>{0, 5, 11}));  // 0 first, then again 5 over 6
  o.include_self = false;
  nb = SelectFrames(o, ExpSimilarity(12), {});
  // Query 0 without itself, but seeded by its distances: 11, 5, then 8 (min(8, 3, 3) = 3 is the best).
  EXPECT_EQ(nb[0], (std::vector<int>{5, 8, 11}));
}

TEST(Even, LinspaceOverTheCandidates) {
  FrameSelectionOptions o;
  o.strategy = FrameStrategy::kEven;
  o.top_k = 4;
  FrameNeighbors nb = SelectFrames(o, ExpSimilarity(10), {});
  EXPECT_EQ(nb[7], (std::vector<int>{0, 3, 6, 9}));  // linspace(0, 9, 4) = 0, 3, 6, 9
  o.include_self = true;
  nb = SelectFrames(o, ExpSimilarity(10), {});
  // Others of frame 4 are [0,1,2,3,5,6,7,8,9]; linspace(0, 8, 3) = 0, 4, 8 -> frames 0, 5, 9.
  EXPECT_EQ(nb[4], (std::vector<int>{0, 4, 5, 9}));
}

TEST(Closest, HalfBeforeHalfAfterWithSpillover) {
  FrameSelectionOptions o;
  o.strategy = FrameStrategy::kClosest;
  o.top_k = 4;
  FrameNeighbors nb = SelectFrames(o, ExpSimilarity(10), {});
  EXPECT_EQ(nb[5], (std::vector<int>{3, 4, 6, 7}));
  EXPECT_EQ(nb[0], (std::vector<int>{1, 2, 3, 4}));  // nothing before: all after
  EXPECT_EQ(nb[9], (std::vector<int>{5, 6, 7, 8}));
  o.include_self = true;
  nb = SelectFrames(o, ExpSimilarity(10), {});
  EXPECT_EQ(nb[5], (std::vector<int>{4, 5, 6, 7}));  // self + 1 before + 2 after
}

TEST(Random, SeededAndReproducible) {
  FrameSelectionOptions o;
  o.strategy = FrameStrategy::kRandom;
  o.top_k = 3;
  o.seed = 7;
  FrameNeighbors a = SelectFrames(o, ExpSimilarity(20), {}), b = SelectFrames(o, ExpSimilarity(20), {});
  EXPECT_EQ(a, b);
  o.seed = 8;
  EXPECT_NE(SelectFrames(o, ExpSimilarity(20), {}), a);
  o.include_self = true;
  FrameNeighbors c = SelectFrames(o, ExpSimilarity(20), {});
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(c[i].size(), 3u);
    EXPECT_NE(std::find(c[i].begin(), c[i].end(), i), c[i].end());
  }
}

TEST(TopK, HighestScoresAndSelfFirst) {
  Eigen::MatrixXd scores(4, 4);
  scores << 9, 1, 5, 3,
            2, 9, 2, 8,
            1, 1, 9, 1,
            0, 7, 7, 9;
  FrameSelectionOptions o;
  o.strategy = FrameStrategy::kTopK;
  o.top_k = 2;
  FrameNeighbors nb = SelectTopK(o, scores, {});
  EXPECT_EQ(nb[0], (std::vector<int>{0, 2}));
  EXPECT_EQ(nb[2], (std::vector<int>{0, 2}));  // tie among 0, 1, 3 -> lowest index
  o.include_self = true;
  nb = SelectTopK(o, scores, {});
  EXPECT_EQ(nb[3], (std::vector<int>{1, 3}));  // self + best other (tie 1/2 -> 1)
}

TEST(EnsureFirstFrame, ReplacesTheLargestEntry) {
  FrameNeighbors nb = {{2, 5, 7}, {0, 4, 9}};
  EnsureFirstFrame(&nb);
  EXPECT_EQ(nb[0], (std::vector<int>{0, 2, 5}));
  EXPECT_EQ(nb[1], (std::vector<int>{0, 4, 9}));
}

TEST(CovisibilityMask, PercentileOfEachRowWithDiagonalKept) {
  Eigen::MatrixXf s(5, 5);
  s << 1.0f, 0.9f, 0.1f, 0.5f, 0.2f,
       0.9f, 1.0f, 0.3f, 0.4f, 0.8f,
       0.1f, 0.3f, 1.0f, 0.7f, 0.6f,
       0.5f, 0.4f, 0.7f, 1.0f, 0.2f,
       0.2f, 0.8f, 0.6f, 0.2f, 1.0f;
  CandidateMask m = CovisibilityMask(s, 50);
  // Row 0 with the diagonal zeroed: [0, .9, .1, .5, .2]; median = 0.2 -> keep .9, .5, .2 and self.
  EXPECT_TRUE(m(0, 0) && m(0, 1) && m(0, 3) && m(0, 4));
  EXPECT_FALSE(m(0, 2));
  EXPECT_THROW(CovisibilityMask(s, 120), Error);
}

TEST(Strategies, NamesRoundTrip) {
  for (const char* n : {"diverse", "diverse_self", "even", "closest", "random", "topk", "topk_mean", "incvggt_max",
                        "incvggt_mean"})
    EXPECT_STREQ(FrameStrategyName(ParseFrameStrategy(n)), n);
  EXPECT_THROW(ParseFrameStrategy("fancy"), Error);
  EXPECT_TRUE(IsPerLayer(FrameStrategy::kTopKMean));
  EXPECT_FALSE(IsPerLayer(FrameStrategy::kDiverse));
}

}  // namespace
}  // namespace gth::hunt
