#include "models/vggt.h"

#include <malloc.h>  // malloc_trim (glibc)

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "models/vggt_heads.h"
#include "nn/conv.h"
#include "nn/gemm.h"
#include "nn/linear_bf16.h"
#include "nn/ops.h"

namespace gth::models {



VggtModel VggtModel::Load(VggtConfig config, const WeightSource& source, bool bf16) {
  if (bf16) {
    nn::RequireBf16Matmul("--bf16");
    const std::string slower = nn::Bf16SlowerWarning("--bf16");
    if (!slower.empty()) GTH_LOG(kWarning) << slower;
  }
  config.ResolveFromWeights(source);
  VggtModel m;
  m.config_ = config;
  const VggtConfig& c = config;
  WeightBinder b(source);
  b.Ignore("track_head.");
  const int64_t dim = c.aggregator.embed_dim;
  const int64_t grid = c.img_size / c.patch_size;
  // With bf16, each part's blocks are converted as soon as they are bound, so that the float32
  // copies of the whole model are never held at once.
  int64_t bf16_parameters = 0;
  auto to_bf16 = [&](nn::BlockWeights* w) {
    if (!bf16 || !w->qkv_w.numel() || !w->proj_w.numel() || !w->fc1_w.numel() || !w->fc2_w.numel())
      return;  // float32 runs, or a tensor missing (the binder reports it)
    bf16_parameters += w->qkv_w.numel() + w->proj_w.numel() + w->fc1_w.numel() + w->fc2_w.numel();
    nn::PrepareBf16(w);
  };
  // DINO encoder
  m.dino_ = BindDino(&b, "aggregator.patch_embed.",
                     c.dino.Shape(c.patch_size, grid));
  for (nn::BlockWeights& w : m.dino_.blocks) to_bf16(&w);
  m.camera_token_ = b.Require("aggregator.camera_token", {1, 2, 1, dim});
  m.register_token_ = b.Require("aggregator.register_token", {1, 2, c.aggregator.num_register_tokens, dim});
  const int64_t head_dim = dim / c.aggregator.num_heads;
  for (int i = 0; i < c.aggregator.depth; ++i) {
    m.frame_blocks_.push_back(BindBlock(&b, "aggregator.frame_blocks." + std::to_string(i) + ".", dim,
                                        c.aggregator.mlp_hidden, head_dim, c.aggregator.qk_norm));
    m.global_blocks_.push_back(BindBlock(&b, "aggregator.global_blocks." + std::to_string(i) + ".", dim,
                                         c.aggregator.mlp_hidden, head_dim, c.aggregator.qk_norm));
    to_bf16(&m.frame_blocks_.back());
    to_bf16(&m.global_blocks_.back());
  }
  if (c.enable_camera) {
    m.camera_head_ = BindCameraHead(&b, c);
    for (nn::BlockWeights& w : m.camera_head_.trunk) to_bf16(&w);
  } else {
    b.Ignore("camera_head.");
  }
  if (c.enable_depth) m.depth_head_ = BindDptHead(&b, c, "depth_head.", c.depth_head.output_dim);
  else b.Ignore("depth_head.");
  if (c.enable_point) m.point_head_ = BindDptHead(&b, c, "point_head.", c.point_head.output_dim);
  else b.Ignore("point_head.");
  m.depth_head_.bf16 = m.point_head_.bf16 = bf16;
  b.Finish();
  for (const std::string& name : b.bound()) {
    Shape shape;
    m.parameter_count_ += source.Find(name, &shape) ? ShapeNumel(shape) : 0;
  }
  if (source.synthetic()) m.parameter_count_ = b.synthetic_numel();
  m.weight_bytes_ = 4 * m.parameter_count_ - 2 * bf16_parameters;
  // The released float32 blocks leave holes between the bf16 copies on the heap: give their
  // pages back (measured: 0.35 GB at S=1 otherwise stayed resident for the whole run).
  if (bf16) malloc_trim(0);
  return m;
}

Tensor RunDino(const VggtModel& model, const Tensor& images) {
  const VggtConfig& c = model.config();
  DinoRunSpec spec;
  spec.num_heads = c.dino.num_heads;
  spec.eps = c.dino.eps;
  return RunDinoEncoder(model.dino(), spec, images);
}



Tensor AggregatorTokens(const VggtModel& model, const Tensor& patch_tokens, const std::vector<int>& frame_ids) {
  const VggtConfig& c = model.config();
  const int64_t b = static_cast<int64_t>(frame_ids.size()), np = patch_tokens.dim(1), dim = c.aggregator.embed_dim;
  const int64_t nreg = c.aggregator.num_register_tokens, p = 1 + nreg + np;
  GTH_CHECK(patch_tokens.dim(0) == b && patch_tokens.dim(2) == dim);
  Tensor x = Tensor::Empty({b * p, dim});
  for (int64_t i = 0; i < b; ++i) {
    const int slot = frame_ids[i] == 0 ? 0 : 1;  // frame 0 has its own camera/register tokens
    float* row = x.data() + i * p * dim;
    std::memcpy(row, model.camera_token().data() + slot * dim, sizeof(float) * dim);
    std::memcpy(row + dim, model.register_token().data() + slot * nreg * dim, sizeof(float) * nreg * dim);
    std::memcpy(row + (1 + nreg) * dim, patch_tokens.data() + i * np * dim, sizeof(float) * np * dim);
  }
  return x;
}

std::set<int> LayersToKeep(const VggtConfig& c, std::set<int> keep, bool camera, bool depth, bool point) {
  if (camera && c.enable_camera) keep.insert(c.aggregator.depth - 1);
  if ((depth && c.enable_depth) || (point && c.enable_point)) keep.insert(c.dpt.layers.begin(), c.dpt.layers.end());
  return keep;
}

void RunAggregator(const VggtModel& model, const hunt::TokenGrid& g, Tensor* x, const GlobalLayoutFn& global_layout,
                   const std::set<int>& keep, LayerStore* store, const std::function<void(int layer)>& after_layer) {
  const VggtConfig& c = model.config();
  const int64_t dim = c.aggregator.embed_dim;
  const std::vector<int32_t> pos = TokenPositions(g);
  const nn::Rope2d rope(static_cast<int>(dim / c.aggregator.num_heads), c.aggregator.rope_freq);
  nn::BlockConfig bc;
  bc.heads = c.aggregator.num_heads;
  bc.norm_eps = c.aggregator.eps;
  bc.qk_norm_eps = c.aggregator.eps;
  const nn::AttentionLayout frame_layout = nn::AttentionLayout::Local(g.num_tokens(), g.tokens_per_frame());
  nn::Workspace workspace;
  for (int layer = 0; layer < c.aggregator.depth; ++layer) {
    nn::RunBlock(model.frame_blocks()[layer], bc, frame_layout, &rope, pos.data(), x, &workspace);
    if (keep.count(layer)) store->Put(layer, 0, *x);
    const nn::AttentionLayout layout = global_layout(layer, rope, pos.data());
    nn::RunBlock(model.global_blocks()[layer], bc, layout, &rope, pos.data(), x, &workspace);
    if (keep.count(layer)) store->Put(layer, 1, *x);
    if (after_layer) after_layer(layer);
  }
}

VggtOutputs RunVggt(const VggtModel& model, const Tensor& images, const VggtRunOptions& options) {
  const VggtConfig& c = model.config();
  GTH_CHECK_EQ(images.ndim(), 4);
  VggtOutputs out;
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3);
  TokenGrid& g = out.grid;
  g.frames = s;
  g.patch_h = h / c.patch_size;
  g.patch_w = w / c.patch_size;
  g.patch_start = c.patch_start();
  const int64_t p = g.tokens_per_frame(), dim = c.aggregator.embed_dim;
  auto stage = [&](const std::string& name, Timer& t, int64_t f0) {
    out.seconds[name] += t.Seconds();
    out.flops[name] += nn::FlopCount() - f0;
  };

  // 1. DINO encoder.
  Timer timer;
  int64_t f0 = nn::FlopCount();
  Tensor patch_tokens = RunDino(model, images);
  stage("encoder", timer, f0);
  if (options.keep_dino_tokens) out.dino_patch_tokens = patch_tokens;
  if (options.on_patch_tokens) options.on_patch_tokens(patch_tokens);

  // 2. Aggregator: tokens [S*P, C] = per frame [camera, registers, patches].
  timer.Restart();
  f0 = nn::FlopCount();
  std::vector<int> frame_ids(s);
  for (int f = 0; f < s; ++f) frame_ids[f] = f;
  Tensor x = AggregatorTokens(model, patch_tokens, frame_ids);
  patch_tokens = Tensor();
  const std::set<int> keep =
      LayersToKeep(c, options.keep_layers, options.run_camera, options.run_depth, options.run_point);
  LayerStore store(options.retain, s, p, dim, options.spill_dir);
  RunAggregator(
      model, g, &x,
      [&](int layer, const nn::Rope2d& rope, const int32_t* pos) {
        return options.global_attention ? options.global_attention(layer, g, x, model.global_blocks()[layer], rope, pos)
                                        : nn::AttentionLayout::Dense(s * p);
      },
      keep, &store,
      [&](int layer) {
        if (options.progress) options.progress("aggregator", layer + 1, c.aggregator.depth);
      });
  x = Tensor();
  stage("aggregator", timer, f0);

  // 3. Heads.
  if (options.run_camera && c.enable_camera) {
    timer.Restart();
    f0 = nn::FlopCount();
    out.pose_enc_iterations = RunCameraHead(model.camera_head(), c, store.Token(c.aggregator.depth - 1, 0));
    out.pose_enc = out.pose_enc_iterations.back();
    stage("camera_head", timer, f0);
  }
  const DptFrameInput dpt_inputs = [&](int level, int64_t frame) { return store.Frame(c.dpt.layers[level], frame); };
  struct DptRun {
    bool run;
    const char* stage;
    const DptHeadWeights& weights;
    const VggtConfig::HeadOutput& head;
    Tensor* values;
    Tensor* conf;
  };
  nn::Workspace head_workspace;  // shared by the two heads
  for (const DptRun& d : {DptRun{options.run_depth && c.enable_depth, "depth_head", model.depth_head(), c.depth_head,
                                 &out.depth, &out.depth_conf},
                          DptRun{options.run_point && c.enable_point, "point_head", model.point_head(), c.point_head,
                                 &out.world_points, &out.world_points_conf}}) {
    if (!d.run) continue;
    timer.Restart();
    f0 = nn::FlopCount();
    ActivateDpt(RunDptHead(d.weights, c, dpt_inputs, g, h, w, &head_workspace), d.head, d.values, d.conf);
    stage(d.stage, timer, f0);
  }
  for (int layer : options.keep_layers) out.aggregated[layer] = store.Whole(layer);
  return out;
}

}  // namespace gth::models
