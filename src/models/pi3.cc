#include "models/pi3.h"

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "models/config_json.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "models/pi3_heads.h"
#include "models/vggt_heads.h"  // BindBlock
#include "nn/gemm.h"
#include "nn/rope.h"

namespace gth::models {

namespace {

using nlohmann::json;

const char* const kHeadSections[3] = {"point_decoder", "conf_decoder", "camera_decoder"};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Configuration

Pi3Config Pi3Config::FromJsonFile(const std::string& path) {
  return FromJsonText(ReadTextFile(path), path);
}

Pi3Config Pi3Config::FromJsonText(const std::string& text, const std::string& label) {
  const json j = ParseModelConfig(text, label, "pi3");
  Pi3Config c;
  std::set<std::string>& set = c.declared;
  // The Hugging Face config.json of yyfz233/Pi3: the constructor kwargs (docs/pi3_arch.md §9).
  if (j.contains("pos_type")) {
    std::string pos;
    ReadConfigKey(j, "", "pos_type", &pos, label, &set);
    GTH_USER_CHECK(pos.rfind("rope", 0) == 0 && pos.size() > 4 &&
                   pos.find_first_not_of("0123456789.", 4) == std::string::npos)
        << label << ": pos_type '" << pos << "' is not 'rope<base>'";
    c.decoder.rope_freq = std::stof(pos.substr(4));
  }
  if (j.contains("decoder_size")) {
    GTH_USER_CHECK(j["decoder_size"] == "large")
        << label << ": decoder_size " << j["decoder_size"].dump()
        << " is not supported (only \"large\": the official small/base variants are not "
           "shape-consistent)";
  }
  ReadConfigKey(j, "", "patch_size", &c.patch_size, label, &set);
  ReadConfigKey(j, "", "img_size", &c.img_size, label, &set);
  auto section = [&](const char* name) -> const json* {
    auto it = j.find(name);
    if (it == j.end()) return nullptr;
    GTH_USER_CHECK(it->is_object()) << label << ": '" << name << "' is not an object";
    return &*it;
  };
  auto mlp = [&](const json& s, const std::string& sec, int embed, int* hidden) {
    if (!s.contains("mlp_ratio")) return;
    double r = 0;
    ReadConfigKey(s, sec, "mlp_ratio", &r, label, &set);
    GTH_USER_CHECK(r > 0) << label << ": " << sec << ".mlp_ratio must be positive";
    *hidden = static_cast<int>(std::lround(embed * r));
  };
  if (const json* s = section("encoder")) {
    ReadConfigKey(*s, "encoder", "embed_dim", &c.encoder.embed_dim, label, &set);
    ReadConfigKey(*s, "encoder", "depth", &c.encoder.depth, label, &set);
    ReadConfigKey(*s, "encoder", "num_heads", &c.encoder.num_heads, label, &set);
    ReadConfigKey(*s, "encoder", "num_register_tokens", &c.encoder.num_register_tokens, label, &set);
    ReadConfigKey(*s, "encoder", "layernorm_eps", &c.encoder.eps, label, &set);
    c.encoder.mlp_hidden = 4 * c.encoder.embed_dim;
    mlp(*s, "encoder", c.encoder.embed_dim, &c.encoder.mlp_hidden);
    if (s->contains("interpolate_antialias")) {
      GTH_USER_CHECK((*s)["interpolate_antialias"] == true)
          << label << ": only interpolate_antialias=true is supported";
    }
    if (s->contains("interpolate_offset")) {
      GTH_USER_CHECK((*s)["interpolate_offset"] == 0.0)
          << label << ": only interpolate_offset=0 is supported";
    }
  }
  if (const json* s = section("decoder")) {
    ReadConfigKey(*s, "decoder", "embed_dim", &c.decoder.embed_dim, label, &set);
    ReadConfigKey(*s, "decoder", "depth", &c.decoder.depth, label, &set);
    ReadConfigKey(*s, "decoder", "num_heads", &c.decoder.num_heads, label, &set);
    ReadConfigKey(*s, "decoder", "num_register_tokens", &c.decoder.num_register_tokens, label, &set);
    ReadConfigKey(*s, "decoder", "qk_norm", &c.decoder.qk_norm, label, &set);
    ReadConfigKey(*s, "decoder", "qk_norm_eps", &c.decoder.qk_norm_eps, label, &set);
    ReadConfigKey(*s, "decoder", "rope_freq", &c.decoder.rope_freq, label, &set);
    ReadConfigKey(*s, "decoder", "layernorm_eps", &c.decoder.eps, label, &set);
    c.decoder.mlp_hidden = 4 * c.decoder.embed_dim;
    mlp(*s, "decoder", c.decoder.embed_dim, &c.decoder.mlp_hidden);
    // "global_layers" is a description ("decoder layer 2g+1 is global layer g"), not a setting.
  }
  HeadDecoder* heads[3] = {&c.point_decoder, &c.conf_decoder, &c.camera_decoder};
  for (int i = 0; i < 3; ++i) {
    if (const json* s = section(kHeadSections[i])) {
      const std::string sec = kHeadSections[i];
      HeadDecoder& h = *heads[i];
      ReadConfigKey(*s, sec, "embed_dim", &h.embed_dim, label, &set);
      ReadConfigKey(*s, sec, "depth", &h.depth, label, &set);
      ReadConfigKey(*s, sec, "num_heads", &h.num_heads, label, &set);
      ReadConfigKey(*s, sec, "out_dim", &h.out_dim, label, &set);
      ReadConfigKey(*s, sec, "layernorm_eps", &h.eps, label, &set);
      h.mlp_hidden = 4 * h.embed_dim;
      mlp(*s, sec, h.embed_dim, &h.mlp_hidden);
    }
  }
  if (const json* s = section("camera_head")) {
    ReadConfigKey(*s, "camera_head", "dim", &c.camera_head.dim, label, &set);
  }
  static const std::set<std::string> known = {
      "model",   "patch_size",    "img_size",     "pos_type",       "decoder_size", "encoder",
      "decoder", "point_decoder", "conf_decoder", "camera_decoder", "camera_head"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (known.count(it.key())) continue;
    GTH_LOG(kDebug) << label << ": ignoring config key '" << it.key() << "'";
  }
  try {
    c.Check();
  } catch (const Error& e) {
    GTH_FAIL() << label << ": " << e.what();
  }
  return c;
}

void Pi3Config::ResolveFromWeights(const WeightSource& source) {
  if (source.synthetic()) return;
  const std::string& w = source.label();
  auto count_blocks = [&](const std::string& prefix) {
    int n = 0;
    Shape s;
    while (source.Find(prefix + std::to_string(n) + ".norm1.weight", &s)) ++n;
    return n;
  };
  const Pi3Config d = *this;  // the values the file declared
  encoder.embed_dim = static_cast<int>(RequireShape(source, "encoder.cls_token", 3)[2]);
  patch_size = static_cast<int>(RequireShape(source, "encoder.patch_embed.proj.weight", 4)[2]);
  encoder.depth = count_blocks("encoder.blocks.");
  encoder.mlp_hidden =
      static_cast<int>(RequireShape(source, "encoder.blocks.0.mlp.fc1.weight", 2)[0]);
  encoder.num_register_tokens =
      static_cast<int>(RequireShape(source, "encoder.register_tokens", 3)[1]);
  const Shape pe = RequireShape(source, "encoder.pos_embed", 3);
  int grid = 0;
  while ((grid + 1) * (grid + 1) <= pe[1] - 1) ++grid;
  GTH_USER_CHECK(grid * grid == pe[1] - 1)
      << w << ": encoder.pos_embed length " << pe[1] << " is not 1 + a square grid";
  img_size = grid * patch_size;
  const Shape reg = RequireShape(source, "register_token", 4);
  decoder.num_register_tokens = static_cast<int>(reg[2]);
  decoder.embed_dim = static_cast<int>(reg[3]);
  decoder.depth = count_blocks("decoder.");
  decoder.mlp_hidden = static_cast<int>(RequireShape(source, "decoder.0.mlp.fc1.weight", 2)[0]);
  Shape qn;
  decoder.qk_norm = source.Find("decoder.0.attn.q_norm.weight", &qn);
  HeadDecoder* heads[3] = {&point_decoder, &conf_decoder, &camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const std::string p = std::string(kHeadSections[i]) + ".";
    heads[i]->embed_dim = static_cast<int>(RequireShape(source, p + "projects.weight", 2)[0]);
    heads[i]->depth = count_blocks(p + "blocks.");
    heads[i]->mlp_hidden =
        static_cast<int>(RequireShape(source, p + "blocks.0.mlp.fc1.weight", 2)[0]);
    heads[i]->out_dim = static_cast<int>(RequireShape(source, p + "linear_out.weight", 2)[0]);
  }
  camera_head.dim = static_cast<int>(RequireShape(source, "camera_head.fc_t.weight", 2)[1]);
  auto agree = [&](const std::string& key, double from_config, double from_weights) {
    GTH_USER_CHECK(!declared.count(key) || from_config == from_weights)
        << w << ": the config says " << key << " = " << from_config << " but the weights have "
        << from_weights << " (config and weights belong to different models)";
  };
  agree("patch_size", d.patch_size, patch_size);
  agree("img_size", d.img_size, img_size);
  agree("encoder.embed_dim", d.encoder.embed_dim, encoder.embed_dim);
  agree("encoder.depth", d.encoder.depth, encoder.depth);
  agree("encoder.mlp_ratio", d.encoder.mlp_hidden, encoder.mlp_hidden);
  agree("encoder.num_register_tokens", d.encoder.num_register_tokens, encoder.num_register_tokens);
  agree("decoder.embed_dim", d.decoder.embed_dim, decoder.embed_dim);
  agree("decoder.depth", d.decoder.depth, decoder.depth);
  agree("decoder.mlp_ratio", d.decoder.mlp_hidden, decoder.mlp_hidden);
  agree("decoder.num_register_tokens", d.decoder.num_register_tokens, decoder.num_register_tokens);
  agree("decoder.qk_norm", d.decoder.qk_norm, decoder.qk_norm);
  const HeadDecoder* declared_heads[3] = {&d.point_decoder, &d.conf_decoder, &d.camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const std::string sec = kHeadSections[i];
    agree(sec + ".embed_dim", declared_heads[i]->embed_dim, heads[i]->embed_dim);
    agree(sec + ".depth", declared_heads[i]->depth, heads[i]->depth);
    agree(sec + ".mlp_ratio", declared_heads[i]->mlp_hidden, heads[i]->mlp_hidden);
    agree(sec + ".out_dim", declared_heads[i]->out_dim, heads[i]->out_dim);
  }
  agree("camera_head.dim", d.camera_head.dim, camera_head.dim);
  try {
    Check();
  } catch (const Error& e) {
    GTH_FAIL() << w << ": " << e.what();
  }
}

void Pi3Config::Check() const {
  auto divides = [](int heads, int dim) { return heads > 0 && dim > 0 && dim % heads == 0; };
  GTH_USER_CHECK(patch_size > 0 && img_size > 0 && img_size % patch_size == 0)
      << "config: img_size (" << img_size << ") must be a positive multiple of patch_size ("
      << patch_size << ")";
  GTH_USER_CHECK(divides(encoder.num_heads, encoder.embed_dim))
      << "config: encoder.num_heads (" << encoder.num_heads << ") must divide encoder.embed_dim ("
      << encoder.embed_dim << ")";
  GTH_USER_CHECK(encoder.depth > 0 && encoder.mlp_hidden > 0 && encoder.num_register_tokens >= 0)
      << "config: encoder depth, MLP width and register count must be positive";
  GTH_USER_CHECK(divides(decoder.num_heads, decoder.embed_dim) &&
                 (decoder.embed_dim / decoder.num_heads) % 4 == 0)
      << "config: decoder.num_heads (" << decoder.num_heads
      << ") must divide decoder.embed_dim into head widths divisible by 4 (2-D RoPE)";
  GTH_USER_CHECK(decoder.depth >= 2 && decoder.depth % 2 == 0)
      << "config: decoder.depth (" << decoder.depth
      << ") must be even (frame/global pairs); blocks 34 and 35 of 36 "
      << "feed the heads";
  GTH_USER_CHECK(decoder.mlp_hidden > 0 && decoder.num_register_tokens >= 0)
      << "config: decoder MLP width must be positive";
  GTH_USER_CHECK(encoder.embed_dim == decoder.embed_dim)
      << "config: encoder width " << encoder.embed_dim << " differs from the decoder width "
      << decoder.embed_dim << " (Pi3 has no projection between them)";
  GTH_USER_CHECK(decoder.rope_freq > 0) << "config: decoder.rope_freq must be positive";
  const HeadDecoder* heads[3] = {&point_decoder, &conf_decoder, &camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const HeadDecoder& h = *heads[i];
    GTH_USER_CHECK(divides(h.num_heads, h.embed_dim) && (h.embed_dim / h.num_heads) % 4 == 0)
        << "config: " << kHeadSections[i] << ".num_heads (" << h.num_heads
        << ") must divide its embed_dim (" << h.embed_dim << ") into head widths divisible by 4";
    GTH_USER_CHECK(h.depth >= 0 && h.mlp_hidden > 0 && h.out_dim > 0)
        << "config: " << kHeadSections[i] << " depth, MLP width and out_dim must be positive";
  }
  GTH_USER_CHECK(camera_head.dim == camera_decoder.out_dim)
      << "config: camera_head.dim (" << camera_head.dim << ") must equal camera_decoder.out_dim ("
      << camera_decoder.out_dim << ")";
}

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
               DinoShape{c.encoder.embed_dim, c.encoder.mlp_hidden, c.encoder.depth,
                         c.encoder.num_heads, c.encoder.num_register_tokens, c.patch_size, grid});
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
