#include "models/vggt_stream.h"

#include <algorithm>
#include <cstring>

#include "core/check.h"
#include "core/timer.h"
#include "models/layer_store.h"
#include "models/vggt_heads.h"
#include "nn/gemm.h"

namespace gth::models {

namespace {

bool AttendsToAnchors(hunt::LayerKind kind) {
  GTH_CHECK(kind == hunt::LayerKind::kLocal || kind == hunt::LayerKind::kStrided || kind == hunt::LayerKind::kFull)
      << "a stream plan has local, strided and full layers only, not " << hunt::LayerKindName(kind);
  return kind != hunt::LayerKind::kLocal;
}

int64_t KeptPerAnchor(const hunt::StreamPlan& plan, hunt::LayerKind kind, int64_t tokens_per_frame) {
  return kind == hunt::LayerKind::kStrided ? static_cast<int64_t>(plan.strided_tokens.size()) : tokens_per_frame;
}

// What one batch leaves behind.
struct BatchOutputs {
  Tensor camera_tokens;  // [B, 2C] at the last layer
  Tensor depth, depth_conf, world_points, world_points_conf;
  std::map<int, Tensor> kept;  // keep_layers: [B, P, 2C]
};

class Streamer {
 public:
  Streamer(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan, const VggtStreamOptions& o,
           VggtOutputs* out)
      : m_(model), c_(model.config()), images_(images), plan_(plan), o_(o), out_(out) {
    h_ = images.dim(2);
    w_ = images.dim(3);
    grid_.patch_h = h_ / c_.patch_size;
    grid_.patch_w = w_ / c_.patch_size;
    grid_.patch_start = c_.patch_start();
    p_ = grid_.tokens_per_frame();
    dim_ = c_.aggregator.embed_dim;
    cache_.resize(c_.aggregator.depth);
  }

  // Runs `frames` (ascending) as one batch. capture: the anchor pass (they attend to each other
  // and fill the cache); otherwise they attend to the cache.
  BatchOutputs Run(const std::vector<int>& frames, bool capture) {
    const int64_t b = static_cast<int64_t>(frames.size());
    hunt::TokenGrid g = grid_;
    g.frames = b;
    const int64_t np = g.patch_h * g.patch_w;
    // 1. Encoder (or the tokens given), then [camera, registers, patches] per frame.
    Timer timer;
    int64_t f0 = nn::FlopCount();
    Tensor tokens;
    if (o_.patch_tokens) {
      tokens = Tensor::Empty({b, np, dim_});
      for (int64_t i = 0; i < b; ++i)
        std::memcpy(tokens.data() + i * np * dim_, o_.patch_tokens->data() + frames[i] * np * dim_,
                    sizeof(float) * np * dim_);
    } else {
      Tensor batch = Tensor::Empty({b, 3, h_, w_});
      for (int64_t i = 0; i < b; ++i)
        std::memcpy(batch.data() + i * 3 * h_ * w_, images_.data() + frames[i] * 3 * h_ * w_,
                    sizeof(float) * 3 * h_ * w_);
      tokens = RunDino(m_, batch);
    }
    Stage("encoder", timer, f0);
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
    Stage("aggregator", timer, f0);
    // 3. This batch's share of the heads: its camera tokens, its depth and point maps.
    BatchOutputs r;
    if (o_.run_camera && c_.enable_camera) r.camera_tokens = store.Token(last, 0);
    const DptFrameInput input = [&](int level, int64_t frame) { return store.Frame(c_.dpt.layers[level], frame); };
    if (o_.run_depth && c_.enable_depth) {
      timer.Restart();
      f0 = nn::FlopCount();
      ActivateDpt(RunDptHead(m_.depth_head(), c_, input, g, h_, w_), c_.depth_head, &r.depth, &r.depth_conf);
      Stage("depth_head", timer, f0);
    }
    if (o_.run_point && c_.enable_point) {
      timer.Restart();
      f0 = nn::FlopCount();
      ActivateDpt(RunDptHead(m_.point_head(), c_, input, g, h_, w_), c_.point_head, &r.world_points,
                  &r.world_points_conf);
      Stage("point_head", timer, f0);
    }
    for (int layer : o_.keep_layers) r.kept[layer] = store.Whole(layer);
    return r;
  }

  int64_t CacheBytes() const {
    int64_t bytes = 0;
    for (const Tensor& t : cache_) bytes += t.numel() * static_cast<int64_t>(sizeof(float));
    return bytes;
  }

 private:
  // Global layer `layer` for a batch: own frame (local), or the anchors' kept tokens, computed
  // from the batch itself and cached (anchor pass) or read from the cache (frame pass).
  nn::AttentionLayout GlobalLayout(int layer, const hunt::TokenGrid& g, bool capture) {
    const hunt::LayerKind kind = plan_.kinds[layer];
    if (!AttendsToAnchors(kind)) return nn::AttentionLayout::Local(g.num_tokens(), p_);
    nn::AttentionLayout layout;
    if (capture) {
      const hunt::FrameNeighbors all(g.frames, [&] {
        std::vector<int> row(g.frames);
        for (int i = 0; i < static_cast<int>(g.frames); ++i) row[i] = i;
        return row;
      }());
      layout = hunt::SparseLayout(g, all, kind == hunt::LayerKind::kStrided ? plan_.strided_tokens
                                                                            : std::vector<int64_t>());
      layout.capture_kv = &cache_[layer];
    } else {
      const Tensor& kv = cache_[layer];
      GTH_CHECK(kv.numel() > 0) << "global layer " << layer << ": no anchor keys cached";
      GTH_CHECK_EQ(kv.dim(0), static_cast<int64_t>(plan_.anchors.size()) * KeptPerAnchor(plan_, kind, p_));
      layout.external_kv = &kv;
      layout.groups.push_back({0, g.num_tokens(), {{0, kv.dim(0)}}});
    }
    return layout;
  }

  void Stage(const std::string& name, Timer& t, int64_t f0) {
    out_->seconds[name] += t.Seconds();
    out_->flops[name] += nn::FlopCount() - f0;
  }

  const VggtModel& m_;
  const VggtConfig& c_;
  const Tensor& images_;
  const hunt::StreamPlan& plan_;
  const VggtStreamOptions& o_;
  VggtOutputs* out_;
  hunt::TokenGrid grid_;
  int64_t h_ = 0, w_ = 0, p_ = 0, dim_ = 0;
  std::vector<Tensor> cache_;  // per global layer: [K * kept, 2C] keys | values, or empty
};

// Copies frame i of a batch tensor [B, ...] to frame f of the whole tensor [S, ...].
void Scatter(const Tensor& part, int64_t i, Tensor* whole, int64_t f, const Shape& whole_shape) {
  if (part.numel() == 0) return;
  if (whole->numel() == 0) *whole = Tensor::Empty(whole_shape);
  const int64_t per = part.numel() / part.dim(0);
  std::memcpy(whole->data() + f * per, part.data() + i * per, sizeof(float) * per);
}

}  // namespace

int64_t AnchorCacheBytes(const VggtConfig& c, const hunt::StreamPlan& plan, int64_t height, int64_t width) {
  const int64_t p = c.patch_start() + (height / c.patch_size) * (width / c.patch_size);
  int64_t rows = 0;
  for (hunt::LayerKind kind : plan.kinds)
    if (AttendsToAnchors(kind)) rows += static_cast<int64_t>(plan.anchors.size()) * KeptPerAnchor(plan, kind, p);
  return rows * 2 * c.aggregator.embed_dim * static_cast<int64_t>(sizeof(float));
}

VggtOutputs RunVggtStreamed(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan,
                            const VggtStreamOptions& o) {
  const VggtConfig& c = model.config();
  GTH_CHECK_EQ(images.ndim(), 4);
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3);
  GTH_CHECK_EQ(static_cast<int>(plan.kinds.size()), c.aggregator.depth);
  GTH_CHECK(!plan.anchors.empty() && plan.anchors[0] == 0 && std::is_sorted(plan.anchors.begin(), plan.anchors.end()))
      << "stream plan: the anchors must be ascending and start with frame 0";
  GTH_CHECK(plan.anchors.back() < s);
  VggtOutputs out;
  out.grid.frames = s;
  out.grid.patch_h = h / c.patch_size;
  out.grid.patch_w = w / c.patch_size;
  out.grid.patch_start = c.patch_start();
  const int64_t p = out.grid.tokens_per_frame(), dim = c.aggregator.embed_dim;
  Streamer streamer(model, images, plan, o, &out);
  Tensor camera_tokens;
  auto collect = [&](const std::vector<int>& frames, const BatchOutputs& r) {
    for (size_t i = 0; i < frames.size(); ++i) {
      const int64_t f = frames[i];
      Scatter(r.camera_tokens, i, &camera_tokens, f, {s, 2 * dim});
      Scatter(r.depth, i, &out.depth, f, {s, h, w});
      Scatter(r.depth_conf, i, &out.depth_conf, f, {s, h, w});
      Scatter(r.world_points, i, &out.world_points, f, {s, h, w, 3});
      Scatter(r.world_points_conf, i, &out.world_points_conf, f, {s, h, w});
      for (const auto& [layer, t] : r.kept) Scatter(t, i, &out.aggregated[layer], f, {s, p, 2 * dim});
    }
  };
  // 1. Anchors.
  const int anchors = static_cast<int>(plan.anchors.size());
  if (o.progress) o.progress("anchors", 0, anchors);
  collect(plan.anchors, streamer.Run(plan.anchors, /*capture=*/true));
  if (o.progress) o.progress("anchors", anchors, anchors);
  // 2. Every other frame, batch by batch.
  std::vector<int> rest;
  for (int f = 0; f < s; ++f)
    if (!std::binary_search(plan.anchors.begin(), plan.anchors.end(), f)) rest.push_back(f);
  const size_t batch = o.batch > 0 ? static_cast<size_t>(o.batch) : std::max<size_t>(1, rest.size());
  for (size_t b0 = 0; b0 < rest.size(); b0 += batch) {
    const std::vector<int> frames(rest.begin() + b0, rest.begin() + std::min(rest.size(), b0 + batch));
    collect(frames, streamer.Run(frames, /*capture=*/false));
    if (o.progress) o.progress("frames", static_cast<int>(std::min(rest.size(), b0 + batch)), static_cast<int>(rest.size()));
  }
  // 3. Camera head over all frames.
  if (o.run_camera && c.enable_camera) {
    Timer timer;
    const int64_t f0 = nn::FlopCount();
    out.pose_enc_iterations = RunCameraHead(model.camera_head(), c, camera_tokens);
    out.pose_enc = out.pose_enc_iterations.back();
    out.seconds["camera_head"] += timer.Seconds();
    out.flops["camera_head"] += nn::FlopCount() - f0;
  }
  out.anchor_cache_bytes = streamer.CacheBytes();
  return out;
}

}  // namespace gth::models
