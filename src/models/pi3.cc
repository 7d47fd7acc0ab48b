#include "models/pi3.h"

#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "models/pi3_heads.h"
#include "nn/gemm.h"
#include "nn/rope.h"

namespace gth::models {

// ---------------------------------------------------------------------------------------------
// Weights

Pi3Model Pi3Model::Load(Pi3Config config, const WeightSource& source) {
  config.ResolveFromWeights(source);
  config.Check();
  Pi3Model m;
  m.config_ = config;
  const Pi3Config& c = m.config_;
  WeightBinder b(source);
  const int64_t dim = c.decoder.embed_dim, grid = c.img_size / c.patch_size;
  m.encoder_ =
      BindDino(&b, "encoder.",
               c.encoder.Shape(c.patch_size, grid));
  m.encoder_spec_.num_heads = c.encoder.num_heads;
  m.encoder_spec_.eps = c.encoder.eps;
  // The ImageNet normalisation buffers: constants, so an export without them is accepted; when
  // present, their values are the ones the model uses.
  Shape found;
  if (!source.synthetic() && source.Find("image_mean", &found)) {
    Tensor mean = b.Require("image_mean", {1, 3, 1, 1});
    Tensor std = b.Require("image_std", {1, 3, 1, 1});
    for (int ch = 0; ch < 3 && mean.numel() && std.numel(); ++ch) {
      GTH_USER_CHECK(std[ch] > 0) << source.label() << ": image_std[" << ch << "] is not positive";
      m.encoder_spec_.mean[ch] = mean[ch];
      m.encoder_spec_.std[ch] = std[ch];
    }
  } else if (!source.synthetic() && source.Find("image_std", &found)) {
    b.Require("image_mean", {1, 3, 1, 1});  // reported as missing: one buffer without the other
  }
  m.register_token_ = b.Require("register_token", {1, 1, c.decoder.num_register_tokens, dim});
  const int64_t head_dim = dim / c.decoder.num_heads;
  for (int i = 0; i < c.decoder.depth; ++i)
    m.decoder_.push_back(BindBlock(&b, "decoder." + std::to_string(i) + ".", dim,
                                   c.decoder.mlp_hidden, head_dim, c.decoder.qk_norm));
  m.point_decoder_ = BindPi3HeadDecoder(&b, "point_decoder.", c.point_decoder, 2 * dim);
  m.conf_decoder_ = BindPi3HeadDecoder(&b, "conf_decoder.", c.conf_decoder, 2 * dim);
  m.camera_decoder_ = BindPi3HeadDecoder(&b, "camera_decoder.", c.camera_decoder, 2 * dim);
  const int64_t pp = static_cast<int64_t>(c.patch_size) * c.patch_size;
  m.point_head_w_ = b.Require("point_head.proj.weight", {3 * pp, c.point_decoder.out_dim});
  m.point_head_b_ = b.Require("point_head.proj.bias", {3 * pp});
  m.conf_head_w_ = b.Require("conf_head.proj.weight", {pp, c.conf_decoder.out_dim});
  m.conf_head_b_ = b.Require("conf_head.proj.bias", {pp});
  m.camera_head_ = BindPi3CameraHead(&b, "camera_head.", c.camera_head.dim);
  b.Finish();
  for (const std::string& name : b.bound()) {
    if (name == "image_mean" || name == "image_std") continue;
    Shape shape;
    m.parameter_count_ += source.Find(name, &shape) ? ShapeNumel(shape) : 0;
  }
  if (source.synthetic()) m.parameter_count_ = b.synthetic_numel();
  return m;
}

// ---------------------------------------------------------------------------------------------
// Forward pass

namespace {

// Copies x [T, C] into channels [offset, offset + C) of out [T, 2C].
void StoreChannels(const Tensor& x, int64_t offset, Tensor* out) {
  const int64_t t = x.dim(0), c = x.dim(1), ld = out->dim(1);
  ParallelFor(t, 64, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r)
      std::memcpy(out->data() + r * ld + offset, x.data() + r * c, sizeof(float) * c);
  });
}

}  // namespace

namespace {

// Seconds and FLOPs per stage, accumulated into `out`.
class StageClock {
 public:
  explicit StageClock(Pi3Outputs* out) : out_(out), f0_(nn::FlopCount()) {}
  void Done(const std::string& name) {
    out_->seconds[name] += timer_.Seconds();
    out_->flops[name] += nn::FlopCount() - f0_;
    Restart();
  }
  void Restart() {
    timer_.Restart();
    f0_ = nn::FlopCount();
  }

 private:
  Pi3Outputs* out_;
  Timer timer_;
  int64_t f0_;
};

}  // namespace

TokenGrid Pi3Grid(const Pi3Config& c, int64_t frames, int64_t height, int64_t width) {
  TokenGrid g;
  g.frames = frames;
  g.patch_h = height / c.patch_size;
  g.patch_w = width / c.patch_size;
  g.patch_start = c.patch_start();
  return g;
}

Tensor RunPi3Decoder(const Pi3Model& model, const TokenGrid& g, const Tensor& patch_tokens, const Pi3DecoderHooks& hooks,
                     std::map<int, Tensor>* kept) {
  const Pi3Config& c = model.config();
  const int64_t s = g.frames, p = g.tokens_per_frame(), np = g.patch_h * g.patch_w, dim = c.decoder.embed_dim;
  const int64_t nreg = c.decoder.num_register_tokens;
  // Tokens [S*P, C], per frame [5 shared registers, patches]; no reference frame.
  Tensor x = Tensor::Empty({s * p, dim});
  for (int64_t f = 0; f < s; ++f) {
    float* row = x.data() + f * p * dim;
    std::memcpy(row, model.register_token().data(), sizeof(float) * nreg * dim);
    std::memcpy(row + nreg * dim, patch_tokens.data() + f * np * dim, sizeof(float) * np * dim);
  }
  const std::vector<int32_t> pos = TokenPositions(g);
  const nn::Rope2d rope(static_cast<int>(dim / c.decoder.num_heads), c.decoder.rope_freq);
  nn::BlockConfig bc;
  bc.heads = c.decoder.num_heads;
  bc.norm_eps = c.decoder.eps;
  bc.qk_norm_eps = c.decoder.qk_norm_eps;
  const nn::AttentionLayout frame_layout = nn::AttentionLayout::Local(s * p, p);
  // Head input: concat(block depth-2 (frame), block depth-1 (global)) along channels, no norm.
  Tensor features = Tensor::Empty({s * p, 2 * dim});
  for (int layer = 0; layer < c.decoder.depth; ++layer) {
    const nn::BlockWeights& bw = model.decoder()[layer];
    if (layer % 2 == 0) {
      nn::RunBlock(bw, bc, frame_layout, &rope, pos.data(), &x);
    } else {
      nn::RunBlock(bw, bc, hooks.global_layout(layer / 2, x, bw, rope, pos.data()), &rope, pos.data(), &x);
    }
    if (layer == c.decoder.depth - 2) StoreChannels(x, 0, &features);
    if (layer == c.decoder.depth - 1) StoreChannels(x, dim, &features);
    if (hooks.keep_layers.count(layer)) (*kept)[layer] = x.Clone().Reshape({s, p, dim});
    if (hooks.progress) hooks.progress(layer + 1, c.decoder.depth);
  }
  return features;
}

void RunPi3Heads(const Pi3Model& model, const TokenGrid& g, const Tensor& features, bool run_points, bool run_conf,
                 bool run_camera, Pi3Outputs* out) {
  const Pi3Config& c = model.config();
  const int patch = c.patch_size;
  const std::vector<int32_t> pos = TokenPositions(g);
  StageClock clock(out);
  // Float32 throughout, like the reference's autocast-free head stage; every head is per frame.
  if (run_points) {
    Tensor tokens = RunPi3HeadDecoder(model.point_decoder(), c.point_decoder, features, g, c.decoder.rope_freq, pos.data());
    out->local_points = RunPixelShuffleHead(tokens, model.point_head_w(), model.point_head_b(), g, patch, 3);
    ActivateLocalPoints(&out->local_points);
    clock.Done("point_head");
  }
  if (run_conf) {
    Tensor tokens = RunPi3HeadDecoder(model.conf_decoder(), c.conf_decoder, features, g, c.decoder.rope_freq, pos.data());
    Tensor conf = RunPixelShuffleHead(tokens, model.conf_head_w(), model.conf_head_b(), g, patch, 1);
    out->conf = conf.Reshape({g.frames, g.patch_h * patch, g.patch_w * patch});
    clock.Done("conf_head");
  }
  if (run_camera) {
    Tensor tokens =
        RunPi3HeadDecoder(model.camera_decoder(), c.camera_decoder, features, g, c.decoder.rope_freq, pos.data());
    out->camera_poses = RunPi3CameraHead(model.camera_head(), tokens);
    if (out->local_points.numel()) out->points = LocalToWorld(out->local_points, out->camera_poses);
    clock.Done("camera_head");
  }
}

Pi3Outputs RunPi3(const Pi3Model& model, const Tensor& images, const Pi3RunOptions& options) {
  const Pi3Config& c = model.config();
  GTH_CHECK_EQ(images.ndim(), 4);
  Pi3Outputs out;
  const int64_t s = images.dim(0);
  GTH_USER_CHECK(s >= 1) << "Pi3 needs at least one image";
  for (int l : options.keep_layers)
    GTH_USER_CHECK(l >= 0 && l < c.decoder.depth)
        << "no decoder layer " << l << " (Pi3 has " << c.decoder.depth << ")";
  out.grid = Pi3Grid(c, s, images.dim(2), images.dim(3));
  const TokenGrid& g = out.grid;
  StageClock clock(&out);

  // 1. Encoder: normalised patch tokens [S, h*w, C] (checks the image size).
  Tensor patch_tokens = RunDinoEncoder(model.encoder(), model.encoder_spec(), images);
  clock.Done("encoder");
  if (options.on_patch_tokens) options.on_patch_tokens(patch_tokens);
  clock.Restart();

  // 2. Decoder: the planner's layout in the global blocks (dense without one).
  Pi3DecoderHooks hooks;
  hooks.keep_layers = options.keep_layers;
  hooks.global_layout = [&](int global, const Tensor& x, const nn::BlockWeights& bw, const nn::Rope2d& rope,
                            const int32_t* pos) {
    return options.global_attention ? options.global_attention(global, g, x, bw, rope, pos)
                                    : nn::AttentionLayout::Dense(g.num_tokens());
  };
  if (options.progress) hooks.progress = [&](int step, int total) { options.progress("decoder", step, total); };
  const Tensor features = RunPi3Decoder(model, g, patch_tokens, hooks, &out.decoder_layers);
  patch_tokens = Tensor();
  clock.Done("decoder");

  // 3. Heads.
  RunPi3Heads(model, g, features, options.run_points, options.run_conf, options.run_camera, &out);
  return out;
}

}  // namespace gth::models
