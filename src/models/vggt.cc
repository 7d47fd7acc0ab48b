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

nn::BlockWeights BindBlock(WeightBinder* b, const std::string& p, int64_t dim, int64_t hidden,
                           int64_t head_dim, bool qk_norm, bool layer_scale) {
  nn::BlockWeights w;
  w.norm1_w = b->Require(p + "norm1.weight", {dim});
  w.norm1_b = b->Require(p + "norm1.bias", {dim});
  w.qkv_w = b->Require(p + "attn.qkv.weight", {3 * dim, dim});
  w.qkv_b = b->Require(p + "attn.qkv.bias", {3 * dim});
  if (qk_norm) {
    w.q_norm_w = b->Require(p + "attn.q_norm.weight", {head_dim});
    w.q_norm_b = b->Require(p + "attn.q_norm.bias", {head_dim});
    w.k_norm_w = b->Require(p + "attn.k_norm.weight", {head_dim});
    w.k_norm_b = b->Require(p + "attn.k_norm.bias", {head_dim});
  }
  w.proj_w = b->Require(p + "attn.proj.weight", {dim, dim});
  w.proj_b = b->Require(p + "attn.proj.bias", {dim});
  if (layer_scale) w.ls1 = b->Require(p + "ls1.gamma", {dim});
  w.norm2_w = b->Require(p + "norm2.weight", {dim});
  w.norm2_b = b->Require(p + "norm2.bias", {dim});
  w.fc1_w = b->Require(p + "mlp.fc1.weight", {hidden, dim});
  w.fc1_b = b->Require(p + "mlp.fc1.bias", {hidden});
  w.fc2_w = b->Require(p + "mlp.fc2.weight", {dim, hidden});
  w.fc2_b = b->Require(p + "mlp.fc2.bias", {dim});
  if (layer_scale) w.ls2 = b->Require(p + "ls2.gamma", {dim});
  return w;
}

DinoWeights BindDino(WeightBinder* b, const std::string& p, const DinoShape& sh) {
  const int64_t dd = sh.dim;
  DinoWeights d;
  d.patch_w = b->Require(p + "patch_embed.proj.weight", {dd, 3, sh.patch_size, sh.patch_size});
  d.patch_b = b->Require(p + "patch_embed.proj.bias", {dd});
  d.cls_token = b->Require(p + "cls_token", {1, 1, dd});
  d.pos_embed = b->Require(p + "pos_embed", {1, 1 + sh.grid * sh.grid, dd});
  if (sh.num_register_tokens > 0)
    d.register_tokens = b->Require(p + "register_tokens", {1, sh.num_register_tokens, dd});
  b->Optional(p + "mask_token", {1, dd});  // training only
  for (int i = 0; i < sh.depth; ++i)
    d.blocks.push_back(BindBlock(b, p + "blocks." + std::to_string(i) + ".", dd, sh.mlp_hidden, dd / sh.num_heads, false));
  d.norm_w = b->Require(p + "norm.weight", {dd});
  d.norm_b = b->Require(p + "norm.bias", {dd});
  return d;
}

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
                     DinoShape{c.dino.embed_dim, c.dino.mlp_hidden, c.dino.depth, c.dino.num_heads,
                               c.dino.num_register_tokens, c.patch_size, grid});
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

Tensor RunDinoEncoder(const DinoWeights& d, const DinoRunSpec& spec, const Tensor& images,
                      Tensor* cls_tokens) {
  GTH_CHECK_EQ(images.ndim(), 4);
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3), ps = d.patch_w.dim(2);
  GTH_USER_CHECK(images.dim(1) == 3) << "images must have 3 channels";
  GTH_USER_CHECK(h % ps == 0 && w % ps == 0)
      << "image size " << w << "x" << h << " is not a multiple of the patch size " << ps;
  const int64_t hp = h / ps, wp = w / ps, np = hp * wp, dim = d.patch_w.dim(0);
  const int64_t nreg = d.register_tokens.numel() ? d.register_tokens.dim(1) : 0;
  const int64_t ptok = 1 + nreg + np;
  const int64_t grid = static_cast<int64_t>(std::lround(std::sqrt(static_cast<double>(d.pos_embed.dim(1) - 1))));
  GTH_CHECK_EQ(grid * grid + 1, d.pos_embed.dim(1));
  // Position embedding for this patch grid: bicubic (antialiased) resize of the learned grid,
  // skipped only for the square native size (ref: DINOv2 interpolate_pos_encoding).
  Tensor patch_pos;  // [np, dim]
  {
    Tensor grid_img = Tensor::Empty({dim, grid, grid});
    const float* pe = d.pos_embed.data() + dim;  // skip the cls entry
    for (int64_t t = 0; t < grid * grid; ++t)
      for (int64_t ch = 0; ch < dim; ++ch) grid_img[ch * grid * grid + t] = pe[t * dim + ch];
    GTH_CHECK(!spec.interpolate_antialias || spec.interpolate_offset == 0.0);
    const double sy = (hp + spec.interpolate_offset) / grid;
    const double sx = (wp + spec.interpolate_offset) / grid;
    Tensor resized = (np == grid * grid && h == w) ? grid_img
                     : spec.interpolate_antialias ? nn::ResizeBicubicAntialias(grid_img, hp, wp)
                                                  : nn::ResizeBicubicScaleFactor(grid_img, sy, sx);
    GTH_CHECK(resized.dim(1) == hp && resized.dim(2) == wp);
    patch_pos = nn::Transpose2d(resized.Reshape({dim, np}));
  }
  Tensor out = Tensor::Empty({s, np, dim});
  if (cls_tokens) *cls_tokens = Tensor::Empty({s, dim});
  const int64_t kpatch = 3 * ps * ps;
  nn::BlockConfig bc;
  bc.heads = spec.num_heads;
  bc.norm_eps = spec.eps;
  nn::Workspace workspace;
  for (int64_t f = 0; f < s; ++f) {
    // Normalise and cut into patches: row n = patch (n / wp, n % wp), column (ch, i, j).
    Tensor patches = Tensor::Empty({np, kpatch});
    const float* img = images.data() + f * 3 * h * w;
    ParallelFor(np, 8, [&](int64_t n0, int64_t n1) {
      for (int64_t n = n0; n < n1; ++n) {
        const int64_t py = n / wp, px = n % wp;
        float* row = patches.data() + n * kpatch;
        for (int ch = 0; ch < 3; ++ch)
          for (int64_t i = 0; i < ps; ++i)
            for (int64_t j = 0; j < ps; ++j)
              row[(ch * ps + i) * ps + j] =
                  (img[(ch * h + py * ps + i) * w + px * ps + j] - spec.mean[ch]) / spec.std[ch];
      }
    });
    Tensor x = Tensor::Empty({ptok, dim});
    nn::LinearRaw(patches.data(), np, kpatch, kpatch, d.patch_w.data(), d.patch_b.data(), dim,
                  x.data() + (1 + nreg) * dim, dim);
    // [cls + pos0, registers, patches + pos]
    for (int64_t ch = 0; ch < dim; ++ch) x[ch] = d.cls_token[ch] + d.pos_embed[ch];
    if (nreg) std::memcpy(x.data() + dim, d.register_tokens.data(), sizeof(float) * nreg * dim);
    float* px = x.data() + (1 + nreg) * dim;
    for (int64_t i = 0; i < np * dim; ++i) px[i] += patch_pos[i];
    const nn::AttentionLayout layout = nn::AttentionLayout::Local(ptok, ptok);
    for (const nn::BlockWeights& blk : d.blocks) nn::RunBlock(blk, bc, layout, nullptr, nullptr, &x, &workspace);
    for (int64_t n = 0; n < np; ++n) {
      float* dst = out.data() + (f * np + n) * dim;
      std::memcpy(dst, x.data() + (1 + nreg + n) * dim, sizeof(float) * dim);
      nn::LayerNormRow(dst, dim, d.norm_w.data(), d.norm_b.data(), spec.eps);
    }
    if (cls_tokens) {
      float* dst = cls_tokens->data() + f * dim;
      std::memcpy(dst, x.data(), sizeof(float) * dim);
      nn::LayerNormRow(dst, dim, d.norm_w.data(), d.norm_b.data(), spec.eps);
    }
  }
  return out;
}

// RoPE positions of every aggregator token: patches (row + 1, col + 1), special tokens (0, 0).
std::vector<int32_t> TokenPositions(const TokenGrid& g) {
  std::vector<int32_t> pos(2 * g.num_tokens(), 0);
  const int64_t p = g.tokens_per_frame();
  for (int64_t f = 0; f < g.frames; ++f)
    for (int64_t n = 0; n < g.patch_h * g.patch_w; ++n) {
      const int64_t t = f * p + g.patch_start + n;
      pos[2 * t] = static_cast<int32_t>(n / g.patch_w + 1);
      pos[2 * t + 1] = static_cast<int32_t>(n % g.patch_w + 1);
    }
  return pos;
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
