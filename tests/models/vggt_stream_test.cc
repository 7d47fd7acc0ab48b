// The frame-streamed VGGT (anchor pass, then the other frames in batches against the anchor
// cache) computes what the layer-major RunVggt computes with the same shared-anchor plan: every
// output within 1e-5 relative, for batches of 1, 3 and all frames, anchors at several positions,
// on the one-head (vggt_tiny) and multi-head (vggt_mh) fixtures; and the official outputs within
// the fixture tolerance.
#include "models/vggt_stream.h"

#include <gtest/gtest.h>

#include <memory>

#include "core/fs.h"
#include "core/safetensors.h"
#include "hunt/plan.h"
#include "nn/attention.h"
#include "nn/linear_bf16.h"
#include "test_util.h"
#include "vggt_fixture.h"

namespace gth::models {
namespace {

constexpr double kStreamTolerance = 1e-5;

using Fixture = VggtFixture;

void ExpectSame(const VggtOutputs& a, const VggtOutputs& b, double tol, const std::string& what) {
  EXPECT_TRUE(testing::TensorNear(a.pose_enc, b.pose_enc, tol)) << what << " pose_enc";
  EXPECT_TRUE(testing::TensorNear(a.depth, b.depth, tol)) << what << " depth";
  EXPECT_TRUE(testing::TensorNear(a.depth_conf, b.depth_conf, tol)) << what << " depth_conf";
  EXPECT_TRUE(testing::TensorNear(a.world_points, b.world_points, tol)) << what << " world_points";
  EXPECT_TRUE(testing::TensorNear(a.world_points_conf, b.world_points_conf, tol)) << what << " world_points_conf";
  for (const auto& [layer, t] : b.aggregated)
    EXPECT_TRUE(testing::TensorNear(a.aggregated.at(layer), t, tol)) << what << " agg " << layer;
}

class VggtStream : public ::testing::TestWithParam<std::string> {};

TEST_P(VggtStream, EqualsLayerMajorForEveryBatchSize) {
  const Fixture f(GetParam());
  const hunt::HuntOptions options = hunt::HuntOptions::FromRunJson(f.runs.at("hunt_k3_s2"), "hunt_k3_s2");
  const std::optional<hunt::StreamPlan> plan =
      hunt::MakeStreamPlan(options, f.similarity, f.model->config().aggregator.depth, f.Grid());
  ASSERT_TRUE(plan.has_value());
  VggtRunOptions ro;
  ro.keep_layers = {0, 9, 23};
  const VggtOutputs ref = f.LayerMajor(options, ro);
  for (int batch : {1, 3, 0}) {
    VggtStreamOptions so;
    so.keep_layers = {0, 9, 23};
    FramePassOptions pass;
    pass.batch = batch;
    const VggtOutputs got = RunVggtStreamed(*f.model, f.images, *plan, so, pass);
    ExpectSame(got, ref, kStreamTolerance, GetParam() + " batch " + std::to_string(batch));
    EXPECT_EQ(got.anchor_cache_bytes, AnchorCacheBytes(f.model->config(), *plan, f.images.dim(2), f.images.dim(3), false));
    EXPECT_GT(got.anchor_cache_bytes, 0);
  }
  // And the official outputs of that run, within the fixture tolerance.
  FramePassOptions pass;
  pass.batch = 2;
  const VggtOutputs got = RunVggtStreamed(*f.model, f.images, *plan, {}, pass);
  EXPECT_TRUE(testing::TensorNear(got.depth, f.expected->GetFloat("hunt_k3_s2/depth").Reshape(got.depth.shape()), 1e-4));
  EXPECT_TRUE(
      testing::TensorNear(got.pose_enc, f.expected->GetFloat("hunt_k3_s2/pose_enc").Reshape(got.pose_enc.shape()), 1e-4));
}

// Under bf16 the anchor cache holds its keys and values packed in bf16 (about half the bytes): a
// frame streamed against it computes what the bf16 layer-major run computes (whose attention
// packs the same float32 keys per call), and stays within the bf16 bound of float32.
TEST_P(VggtStream, Bf16PackedAnchorCache) {
  if (!nn::Bf16MatmulSupported() || !nn::Bf16AttentionRuns(64))
    GTEST_SKIP() << "this CPU lacks AVX512-BF16: the bf16 attention kernel (and its packed cache) does not run";
  const Fixture f(GetParam());
  const VggtModel bf16 = VggtModel::Load(f.model->config(), *f.source, /*bf16=*/true);
  const hunt::HuntOptions options = hunt::HuntOptions::FromRunJson(f.runs.at("hunt_k3_s2"), "hunt_k3_s2");
  const std::optional<hunt::StreamPlan> plan =
      hunt::MakeStreamPlan(options, f.similarity, f.model->config().aggregator.depth, f.Grid());
  ASSERT_TRUE(plan.has_value());
  const int64_t h = f.images.dim(2), w = f.images.dim(3);
  FramePassOptions pass;
  pass.batch = 1;
  const VggtOutputs got = RunVggtStreamed(bf16, f.images, *plan, {}, pass);
  const VggtOutputs f32 = RunVggtStreamed(*f.model, f.images, *plan, {}, pass);
  EXPECT_EQ(got.anchor_cache_bytes, AnchorCacheBytes(f.model->config(), *plan, h, w, true));
  EXPECT_EQ(f32.anchor_cache_bytes, AnchorCacheBytes(f.model->config(), *plan, h, w, false));
  // 2 bytes a value instead of 4, each layer's rows padded to the kernel's 16-key tile.
  int64_t bf16_bytes = 0, f32_bytes = 0;
  const int64_t c = f.model->config().aggregator.embed_dim;
  for (int layer = 0; layer < f.model->config().aggregator.depth; ++layer) {
    const int64_t rows = hunt::AnchorCacheRows(*plan, layer, f.Grid().tokens_per_frame());
    bf16_bytes += (rows + 15) / 16 * 16 * 2 * c * 2;
    f32_bytes += rows * 2 * c * 4;
  }
  EXPECT_EQ(got.anchor_cache_bytes, bf16_bytes);
  EXPECT_EQ(f32.anchor_cache_bytes, f32_bytes);
  // The layer-major bf16 run of the same plan.
  const auto& agg = bf16.config().aggregator;
  hunt::GlobalAttentionPlanner planner(options, f.similarity, agg.depth, nn::BlockConfig{agg.num_heads, agg.eps, agg.eps});
  VggtRunOptions ro;
  ro.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                            const nn::Rope2d& rope, const int32_t* pos) { return planner.Plan(layer, g, x, bw, rope, pos); };
  ExpectSame(got, RunVggt(bf16, f.images, ro), kStreamTolerance, GetParam() + " bf16");
  ExpectSame(got, f32, 2e-2, GetParam() + " bf16 against float32");
  EXPECT_FALSE(testing::TensorNear(got.depth, f32.depth, 1e-6)) << "the bf16 path was not used";
}

INSTANTIATE_TEST_SUITE_P(Fixtures, VggtStream, ::testing::Values("vggt_tiny", "vggt_mh"));

// Anchors anywhere (not only where FPS puts them), and every layer kind: local, strided, full,
// strided again late.
TEST(VggtStreamAnchors, AnyAnchorSetAndLayerKind) {
  const Fixture f("vggt_tiny");
  const int layers = f.model->config().aggregator.depth;
  for (const std::vector<int>& anchors : {std::vector<int>{0, 5}, std::vector<int>{0, 2, 3}, std::vector<int>{0, 1, 2, 3, 4}}) {
    // The same anchors through the layer-major planner: a similarity whose FPS picks exactly them.
    hunt::StreamPlan plan;
    plan.anchors = anchors;
    hunt::HuntOptions options = hunt::HuntOptions::Paper(static_cast<int>(anchors.size()), 2, 2, 9, 20, layers);
    plan.kinds = options.LayerKinds(layers);
    plan.strided_tokens = hunt::StridedTokens(f.Grid(), options.token_downsample, options.ds_keep_register);
    // Reference: RunVggt with a layout callback that gives every frame these anchors.
    VggtRunOptions ro;
    ro.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor&, const nn::BlockWeights&,
                              const nn::Rope2d&, const int32_t*) {
      const hunt::LayerKind kind = plan.kinds[layer];
      if (kind == hunt::LayerKind::kLocal) return nn::AttentionLayout::Local(g.num_tokens(), g.tokens_per_frame());
      nn::AttentionLayout l = hunt::SparseLayout(g, hunt::FrameNeighbors(g.frames, anchors),
                                                 kind == hunt::LayerKind::kStrided ? plan.strided_tokens
                                                                                   : std::vector<int64_t>());
      return l;
    };
    const VggtOutputs ref = RunVggt(*f.model, f.images, ro);
    for (int batch : {1, 4}) {
      FramePassOptions pass;
      pass.batch = batch;
      ExpectSame(RunVggtStreamed(*f.model, f.images, plan, {}, pass), ref, kStreamTolerance,
                 "anchors " + std::to_string(anchors.size()) + " batch " + std::to_string(batch));
    }
  }
}

// Plans without one shared anchor set keep the layer-major path.
TEST(MakeStreamPlan, OnlyForOneSharedAnchorSetAndAStaticPlan) {
  const Fixture f("vggt_tiny");
  const int layers = f.model->config().aggregator.depth;
  EXPECT_FALSE(hunt::MakeStreamPlan(hunt::HuntOptions::Dense(), f.similarity, layers, f.Grid()));
  hunt::HuntOptions self = hunt::HuntOptions::Paper(3, 2, 2, 9, -1, layers);
  self.frames.include_self = true;
  EXPECT_FALSE(hunt::MakeStreamPlan(self, f.similarity, layers, f.Grid()));
  hunt::HuntOptions adaptive = hunt::HuntOptions::Paper(3, 2, 2, 9, -1, layers);
  adaptive.adaptive_ds_threshold = 0.5;
  EXPECT_FALSE(hunt::MakeStreamPlan(adaptive, f.similarity, layers, f.Grid()));
  hunt::HuntOptions pooled = hunt::HuntOptions::Paper(3, 2, 2, 9, -1, layers);
  pooled.meanpool_layers = {5};
  EXPECT_FALSE(hunt::MakeStreamPlan(pooled, f.similarity, layers, f.Grid()));
  hunt::HuntOptions topk = hunt::HuntOptions::Paper(3, 2, 2, 9, -1, layers);
  topk.frames.strategy = hunt::FrameStrategy::kTopK;
  EXPECT_FALSE(hunt::MakeStreamPlan(topk, f.similarity, layers, f.Grid()));
  const auto plan = hunt::MakeStreamPlan(hunt::HuntOptions::Paper(3, 2, 2, 9, -1, layers), f.similarity, layers, f.Grid());
  ASSERT_TRUE(plan);
  EXPECT_EQ(plan->anchors.front(), 0);
  EXPECT_EQ(plan->anchors.size(), 3u);
}

}  // namespace
}  // namespace gth::models
