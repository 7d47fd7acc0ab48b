#include "models/vggt_stream.h"

#include <algorithm>
#include <cstring>

#include "core/check.h"
#include "models/frame_rows.h"
#include "core/timer.h"
#include "models/layer_store.h"
#include "models/vggt_heads.h"
#include "nn/gemm.h"

namespace gth::models {

VggtStreamer::VggtStreamer(const VggtModel& model, const hunt::StreamPlan& plan, int64_t height, int64_t width,
                           VggtStreamOptions options)
    : m_(model), c_(model.config()), plan_(plan), o_(std::move(options)), h_(height), w_(width) {
  GTH_CHECK_EQ(static_cast<int>(plan_.kinds.size()), c_.aggregator.depth);
  GTH_CHECK(!plan_.anchors.empty() && plan_.anchors[0] == 0 &&
            std::is_sorted(plan_.anchors.begin(), plan_.anchors.end()))
      << "stream plan: the anchors must be ascending and start with frame 0";
  grid_.patch_h = h_ / c_.patch_size;
  grid_.patch_w = w_ / c_.patch_size;
  grid_.patch_start = c_.patch_start();
  p_ = grid_.tokens_per_frame();
  dim_ = c_.aggregator.embed_dim;
  packed_heads_ = hunt::AnchorCachePackedHeads(m_.bf16(), c_.aggregator.num_heads, dim_);
  cache_.resize(c_.aggregator.depth);
}

std::vector<FrameRecord> VggtStreamer::RunAnchors(const Tensor& images) {
  return Run(plan_.anchors, images, /*capture=*/true);
}

std::vector<FrameRecord> VggtStreamer::RunFrames(const std::vector<int>& frames, const Tensor& images) {
  for (int f : frames)
    GTH_CHECK(!std::binary_search(plan_.anchors.begin(), plan_.anchors.end(), f)) << "frame " << f << " is an anchor";
  return Run(frames, images, /*capture=*/false);
}

std::vector<Tensor> VggtStreamer::RunCameraHead(const Tensor& camera_tokens) {
  Timer timer;
  const int64_t f0 = nn::FlopCount();
  std::vector<Tensor> out = models::RunCameraHead(m_.camera_head(), c_, camera_tokens);
  seconds_["camera_head"] += timer.Seconds();
  flops_["camera_head"] += nn::FlopCount() - f0;
  return out;
}

void VggtStreamer::AllocateAnchorCache() { cache_ = hunt::AllocateAnchorCache(plan_, p_, dim_, packed_heads_); }

std::vector<FrameRecord> VggtStreamer::Run(const std::vector<int>& frames, const Tensor& images, bool capture) {
  const int64_t b = static_cast<int64_t>(frames.size());
  GTH_CHECK(images.ndim() == 4 && images.dim(0) == b && images.dim(2) == h_ && images.dim(3) == w_)
      << "streamed batch: " << ShapeToString(images.shape()) << " for " << b << " frames of " << w_ << "x" << h_;
  hunt::TokenGrid g = grid_;
  g.frames = b;
  auto stage = [&](const std::string& name, const Timer& t, int64_t f0) {
    seconds_[name] += t.Seconds();
    flops_[name] += nn::FlopCount() - f0;
  };
  // 1. Encoder, then [camera, registers, patches] per frame.
  Timer timer;
  int64_t f0 = nn::FlopCount();
  Tensor tokens = RunDino(m_, images);
  stage("encoder", timer, f0);
  timer.Restart();
  f0 = nn::FlopCount();
  Tensor x = AggregatorTokens(m_, tokens, frames);
  tokens = Tensor();
  // 2. Aggregator.
  const int last = c_.aggregator.depth - 1;
  const std::set<int> keep = LayersToKeep(c_, o_.keep_layers, o_.run_camera, o_.run_depth, o_.run_point);
  LayerStore store(LayerStore::Backend::kMemory, b, p_, dim_, "");
  RunAggregator(
      m_, g, &x, [&](int layer, const nn::Rope2d&, const int32_t*) { return GlobalLayout(layer, g, capture); }, keep,
      &store, {});
  x = Tensor();
  stage("aggregator", timer, f0);
  // 3. This batch's share of the heads: its camera tokens, its depth and point maps.
  Tensor camera_tokens, depth, depth_conf, world_points, world_points_conf;
  if (o_.run_camera && c_.enable_camera) camera_tokens = store.Token(last, 0);
  const DptFrameInput input = [&](int level, int64_t frame) { return store.Frame(c_.dpt.layers[level], frame); };
  if (o_.run_depth && c_.enable_depth) {
    timer.Restart();
    f0 = nn::FlopCount();
    ActivateDpt(RunDptHead(m_.depth_head(), c_, input, g, h_, w_, &head_workspace_), c_.depth_head, &depth, &depth_conf);
    stage("depth_head", timer, f0);
  }
  if (o_.run_point && c_.enable_point) {
    timer.Restart();
    f0 = nn::FlopCount();
    ActivateDpt(RunDptHead(m_.point_head(), c_, input, g, h_, w_, &head_workspace_), c_.point_head, &world_points, &world_points_conf);
    stage("point_head", timer, f0);
  }
  std::map<int, Tensor> kept;
  for (int layer : o_.keep_layers) kept[layer] = store.Whole(layer);
  std::vector<FrameRecord> out(b);
  for (int64_t i = 0; i < b; ++i) {
    FrameRecord& r = out[i];
    r.frame = frames[i];
    r.arrays = {{"camera_token", FrameOf(camera_tokens, i)},
                {"depth", FrameOf(depth, i)},
                {"depth_conf", FrameOf(depth_conf, i)},
                {"world_points", FrameOf(world_points, i)},
                {"world_points_conf", FrameOf(world_points_conf, i)}};
    for (const auto& [layer, t] : kept) r.arrays[KeptLayerName(layer)] = FrameOf(t, i);
  }
  return out;
}

nn::AttentionLayout VggtStreamer::GlobalLayout(int layer, const hunt::TokenGrid& g, bool capture) {
  return hunt::StreamLayout(plan_, layer, g, capture, &cache_[layer], packed_heads_);
}

int64_t AnchorCacheBytes(const VggtConfig& c, const hunt::StreamPlan& plan, int64_t height, int64_t width,
                         bool bf16) {
  const int64_t p = c.patch_start() + (height / c.patch_size) * (width / c.patch_size);
  return hunt::AnchorCacheBytes(plan, p, c.aggregator.embed_dim,
                                hunt::AnchorCachePackedHeads(bf16, c.aggregator.num_heads, c.aggregator.embed_dim));
}

VggtOutputs RunVggtStreamed(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan,
                            const VggtStreamOptions& o, const FramePassOptions& pass) {
  const VggtConfig& c = model.config();
  GTH_CHECK_EQ(images.ndim(), 4);
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3);
  VggtOutputs out;
  out.grid.frames = s;
  out.grid.patch_h = h / c.patch_size;
  out.grid.patch_w = w / c.patch_size;
  out.grid.patch_start = c.patch_start();
  VggtStreamer streamer(model, plan, h, w, o);
  FramesInMemory frames;
  const FramePassStats stats = RunFramePass(
      static_cast<int>(s), [&](const std::vector<int>& f) { return GatherFrames(images, f); }, plan, &streamer,
      &frames, pass);
  out.depth = frames.Stacked("depth", s);
  out.depth_conf = frames.Stacked("depth_conf", s);
  out.world_points = frames.Stacked("world_points", s);
  out.world_points_conf = frames.Stacked("world_points_conf", s);
  for (int layer : o.keep_layers) out.aggregated[layer] = frames.Stacked(KeptLayerName(layer), s);
  // 3. Camera head over all frames.
  if (o.run_camera && c.enable_camera) {
    out.pose_enc_iterations = streamer.RunCameraHead(frames.Stacked("camera_token", s));
    out.pose_enc = out.pose_enc_iterations.back();
  }
  out.seconds = streamer.seconds();
  out.flops = streamer.flops();
  out.anchor_cache_bytes = stats.anchor_cache_bytes;
  return out;
}

}  // namespace gth::models
