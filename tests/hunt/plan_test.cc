#include "hunt/plan.h"

#include <gtest/gtest.h>

#include "core/check.h"

namespace gth::hunt {
namespace {

TokenGrid Grid(int64_t frames, int64_t h, int64_t w) {
  TokenGrid g;
  g.frames = frames;
  g.patch_h = h;
  g.patch_w = w;
  g.patch_start = 5;
  return g;
}

TEST(StridedTokens, KeyCountsOfTheMethodDoc) {
  // 518x392: 28 x 37 patches; sigma 3 keeps 5 + 10*13, sigma 2 keeps 5 + 14*19.
  EXPECT_EQ(StridedTokens(Grid(1, 28, 37), 3, true).size(), 135u);
  EXPECT_EQ(StridedTokens(Grid(1, 28, 37), 2, true).size(), 271u);
  // 504x378: 27 x 36: sigma 3 -> 5 + 9*12, sigma 2 -> 5 + 14*18.
  EXPECT_EQ(StridedTokens(Grid(1, 27, 36), 3, true).size(), 113u);
  EXPECT_EQ(StridedTokens(Grid(1, 27, 36), 2, true).size(), 257u);
}

TEST(StridedTokens, SlicesRowsAndColumnsFromTheOrigin) {
  std::vector<int64_t> k = StridedTokens(Grid(1, 5, 7), 2, true);
  // specials 0..4, then rows 0,2,4 x cols 0,2,4,6 of the 5x7 grid starting at token 5.
  std::vector<int64_t> expect = {0, 1, 2, 3, 4};
  for (int r : {0, 2, 4})
    for (int c : {0, 2, 4, 6}) expect.push_back(5 + r * 7 + c);
  EXPECT_EQ(k, expect);
  // Without keep_special the grid formula runs on the raw index (official quirk).
  std::vector<int64_t> raw = StridedTokens(Grid(1, 5, 7), 3, false);
  EXPECT_EQ(raw.front(), 0);
  EXPECT_EQ(raw[1], 3);
  EXPECT_EQ(raw.size(), 2u * 3u);
}

TEST(SparseLayout, SharedAnchorsGiveOneGroupAndLinearKeys) {
  TokenGrid g = Grid(10, 2, 3);  // P = 11
  FrameNeighbors nb(10, {0, 4, 9});
  nn::AttentionLayout l = SparseLayout(g, nb, {});
  ASSERT_EQ(l.groups.size(), 1u);
  EXPECT_EQ(l.groups[0].q_begin, 0);
  EXPECT_EQ(l.groups[0].q_end, 110);
  EXPECT_EQ(l.kv_tokens.size(), 33u);
  EXPECT_EQ(l.kv_tokens[11], 44);  // frame 4, token 0
  ASSERT_EQ(l.groups[0].keys.size(), 1u);
  EXPECT_EQ(l.groups[0].keys[0].count, 33);
  // Keys grow with K, not with the number of frames.
  TokenGrid g2 = Grid(40, 2, 3);
  EXPECT_EQ(SparseLayout(g2, FrameNeighbors(40, {0, 4, 9}), {}).kv_tokens.size(), 33u);
}

TEST(SparseLayout, PerRowNeighboursShareOneKvArray) {
  TokenGrid g = Grid(4, 1, 2);  // P = 7
  FrameNeighbors nb = {{0, 1}, {0, 1}, {0, 2}, {0, 3}};
  std::vector<int64_t> kept = {0, 5};  // camera token and first patch
  nn::AttentionLayout l = SparseLayout(g, nb, kept);
  EXPECT_EQ(l.kv_tokens, (std::vector<int64_t>{0, 5, 7, 12, 14, 19, 21, 26}));
  ASSERT_EQ(l.groups.size(), 3u);  // frames 0-1 merged
  EXPECT_EQ(l.groups[0].q_end, 14);
  ASSERT_EQ(l.groups[0].keys.size(), 1u);  // frames 0 and 1 are adjacent in K/V
  EXPECT_EQ(l.groups[0].keys[0].count, 4);
  ASSERT_EQ(l.groups[2].keys.size(), 2u);
  EXPECT_EQ(l.groups[2].keys[1].begin, 6);
}

TEST(HuntOptions, PaperDefaultsMakeTheLayerPlan) {
  HuntOptions o = HuntOptions::Paper();
  std::vector<LayerKind> k = o.LayerKinds(24);
  EXPECT_EQ(k[0], LayerKind::kLocal);
  EXPECT_EQ(k[1], LayerKind::kLocal);
  for (int g = 2; g < 9; ++g) EXPECT_EQ(k[g], LayerKind::kStrided) << g;
  for (int g = 9; g < 24; ++g) EXPECT_EQ(k[g], LayerKind::kFull) << g;
  EXPECT_EQ(o.frames.top_k, 25);
  EXPECT_EQ(o.token_downsample, 3);
  std::vector<LayerKind> late = HuntOptions::Paper(25, 3, 2, 9, 20).LayerKinds(24);
  EXPECT_EQ(late[19], LayerKind::kFull);
  EXPECT_EQ(late[20], LayerKind::kStrided);
  EXPECT_THROW(HuntOptions::Paper(25, 3, 5, 3), Error);
  EXPECT_THROW(HuntOptions::Paper(0, 3, 2, 9), Error);
  for (LayerKind kind : HuntOptions::Dense().LayerKinds(24)) EXPECT_EQ(kind, LayerKind::kDense);
}

TEST(HuntOptions, ParsesOfficialRunFields) {
  auto j = nlohmann::json::parse(R"({"strategy": "diverse", "top_k": 3, "include_self": false,
      "token_downsample": 2, "token_ds_layers": [2, 3, 4, 5, 6, 7, 8], "ds_keep_register": true,
      "global_as_frame_layers": [0, 1]})");
  HuntOptions o = HuntOptions::FromRunJson(j, "runs.json");
  EXPECT_TRUE(o.enabled);
  EXPECT_EQ(o.frames.top_k, 3);
  EXPECT_EQ(o.LayerKinds(24)[1], LayerKind::kLocal);
  EXPECT_EQ(o.LayerKinds(24)[8], LayerKind::kStrided);
  EXPECT_EQ(o.LayerKinds(24)[9], LayerKind::kFull);
  EXPECT_FALSE(HuntOptions::FromRunJson(nlohmann::json::parse(R"({"selector": null})"), "r").enabled);
  EXPECT_FALSE(HuntOptions::FromRunJson(nlohmann::json(nullptr), "r").enabled);
  EXPECT_THROW(HuntOptions::FromRunJson(nlohmann::json(3), "r"), Error);
  // Anchors only: sigma 1 -> full anchor tokens in every layer.
  HuntOptions a = HuntOptions::FromRunJson(nlohmann::json::parse(R"({"strategy": "diverse", "top_k": 3})"), "r");
  for (LayerKind kind : a.LayerKinds(24)) EXPECT_EQ(kind, LayerKind::kFull);
  try {
    HuntOptions::FromRunJson(nlohmann::json::parse(R"({"strategy": "diverse", "topk": 3})"), "runs.json: run 'x'");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown run field 'topk'"), std::string::npos);
  }
  EXPECT_THROW(HuntOptions::FromRunJson(nlohmann::json::parse(R"({"strategy": "diverse", "top_k": "3"})"), "r"), Error);
  HuntOptions bad = o;
  bad.local_layers.insert(30);
  EXPECT_THROW(bad.Check(24), Error);
}

// A run that omits top_k / include_self gets the official command line's defaults (10 / on, as
// FrameSelector's), not the paper's 25 / off.
TEST(HuntOptions, OmittedRunFieldsTakeTheOfficialDefaults) {
  const HuntOptions o = HuntOptions::FromRunJson(nlohmann::json::parse(R"({"strategy": "diverse"})"), "r");
  EXPECT_EQ(o.frames.top_k, 10);
  EXPECT_TRUE(o.frames.include_self);
  EXPECT_TRUE(o.ds_keep_register);
  EXPECT_EQ(o.token_downsample, 1);
  const HuntOptions given =
      HuntOptions::FromRunJson(nlohmann::json::parse(R"({"strategy": "diverse", "top_k": 4, "include_self": false})"), "r");
  EXPECT_EQ(given.frames.top_k, 4);
  EXPECT_FALSE(given.frames.include_self);
  // gth-sfm's own defaults stay the paper's.
  EXPECT_EQ(HuntOptions::Paper().frames.top_k, 25);
  EXPECT_FALSE(HuntOptions::Paper().frames.include_self);
}

TEST(AdaptivePartition, OneWayFrameThenDownsampleThenFull) {
  AdaptivePartition p(0.9, 0.6);
  // Entropy falls, rises again (the machine never goes back), falls.
  std::vector<double> ent = {0.95, 0.92, 0.8, 0.7, 0.95, 0.5, 0.99, 0.3};
  std::vector<LayerKind> kinds;
  for (double e : ent) kinds.push_back(p.Next(e));
  EXPECT_EQ(kinds, (std::vector<LayerKind>{LayerKind::kLocal, LayerKind::kLocal, LayerKind::kStrided,
                                           LayerKind::kStrided, LayerKind::kStrided, LayerKind::kFull,
                                           LayerKind::kFull, LayerKind::kFull}));
  AdaptivePartition no_frame(std::nullopt, 0.6);
  EXPECT_EQ(no_frame.Next(0.99), LayerKind::kStrided);
  EXPECT_EQ(no_frame.Next(0.1), LayerKind::kFull);
}

}  // namespace
}  // namespace gth::hunt
