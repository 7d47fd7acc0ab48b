#include "models/vggt_config.h"

#include <set>

#include "core/check.h"
#include "core/fs.h"
#include "models/config_reader.h"
#include "models/weights.h"

namespace gth::models {

VggtConfig VggtConfig::FromJsonFile(const std::string& path) {
  return FromJsonText(ReadTextFile(path), path);
}

VggtConfig VggtConfig::FromJsonText(const std::string& text, const std::string& label) {
  VggtConfig c;
  const ConfigReader r(text, label, "vggt", &c.declared);
  r.Read("", "patch_size", &c.patch_size);
  r.Read("", "img_size", &c.img_size);
  // Hugging Face config.json: flat constructor kwargs.
  if (r.Read("", "embed_dim", &c.aggregator.embed_dim)) {
    c.dino.embed_dim = c.aggregator.embed_dim;
    c.camera_head.dim_in = 2 * c.aggregator.embed_dim;
  }
  r.Read("", "enable_camera", &c.enable_camera);
  r.Read("", "enable_depth", &c.enable_depth);
  r.Read("", "enable_point", &c.enable_point);
  c.dino.Read(r, "dino");
  if (r.HasSection("aggregator")) {
    r.Read("aggregator", "embed_dim", &c.aggregator.embed_dim);
    r.Read("aggregator", "depth", &c.aggregator.depth);
    r.Read("aggregator", "num_heads", &c.aggregator.num_heads);
    r.Read("aggregator", "num_register_tokens", &c.aggregator.num_register_tokens);
    r.Read("aggregator", "qk_norm", &c.aggregator.qk_norm);
    r.Read("aggregator", "rope_freq", &c.aggregator.rope_freq);
    r.Read("aggregator", "layernorm_eps", &c.aggregator.eps);
    r.ReadMlpRatio("aggregator", c.aggregator.embed_dim, &c.aggregator.mlp_hidden);
    c.camera_head.dim_in = 2 * c.aggregator.embed_dim;
  }
  r.Read("camera_head", "dim_in", &c.camera_head.dim_in);
  r.Read("camera_head", "trunk_depth", &c.camera_head.trunk_depth);
  r.Read("camera_head", "num_heads", &c.camera_head.num_heads);
  r.Read("camera_head", "iterations", &c.camera_head.iterations);
  r.ReadMlpRatio("camera_head", c.camera_head.dim_in, &c.camera_head.mlp_hidden);
  c.camera_head.branch_hidden = c.camera_head.dim_in / 2;
  r.Read("dpt_head", "features", &c.dpt.features);
  r.Read("dpt_head", "out_channels", &c.dpt.out_channels);
  r.Read("dpt_head", "intermediate_layer_idx", &c.dpt.layers);
  for (auto [name, out] : {std::pair{"depth_head", &c.depth_head}, {"point_head", &c.point_head}}) {
    r.Read(name, "output_dim", &out->output_dim);
    r.Read(name, "activation", &out->activation);
    r.Read(name, "conf_activation", &out->conf_activation);
  }
  r.LogUnknownKeys({"model", "patch_size", "img_size", "embed_dim", "enable_camera", "enable_depth", "enable_point",
                    "enable_track", "dino", "aggregator", "camera_head", "dpt_head", "depth_head", "point_head"});
  CheckConfig(c, label);
  return c;
}

void VggtConfig::ResolveFromWeights(const WeightSource& source) {
  if (source.synthetic()) return;
  const VggtConfig d = *this;  // the values the file declared
  const WeightShapes w(source, d.declared);
  dino.Resolve(w, "aggregator.patch_embed.", "dino", d.dino);
  patch_size = w.Dim("aggregator.patch_embed.patch_embed.proj.weight", 4, 2);
  aggregator.embed_dim = w.Dim("aggregator.camera_token", 4, 3);
  aggregator.num_register_tokens = w.Dim("aggregator.register_token", 4, 2);
  aggregator.depth = w.CountBlocks("aggregator.frame_blocks.");
  aggregator.mlp_hidden = w.Dim("aggregator.frame_blocks.0.mlp.fc1.weight", 2, 0);
  aggregator.qk_norm = w.Has("aggregator.frame_blocks.0.attn.q_norm.weight");
  img_size = w.PosEmbedGrid("aggregator.patch_embed.pos_embed") * patch_size;
  enable_camera = enable_camera && w.Has("camera_head.token_norm.weight");
  enable_depth = enable_depth && w.Has("depth_head.norm.weight");
  enable_point = enable_point && w.Has("point_head.norm.weight");
  if (enable_camera) {
    camera_head.dim_in = w.Dim("camera_head.token_norm.weight", 1, 0);
    camera_head.trunk_depth = w.CountBlocks("camera_head.trunk.");
    camera_head.mlp_hidden = w.Dim("camera_head.trunk.0.mlp.fc1.weight", 2, 0);
    camera_head.branch_hidden = w.Dim("camera_head.pose_branch.fc1.weight", 2, 0);
  }
  const char* dpt_prefix = enable_depth ? "depth_head." : enable_point ? "point_head." : nullptr;
  if (dpt_prefix) {
    const std::string p = dpt_prefix;
    dpt.features = w.Dim(p + "scratch.layer1_rn.weight", 4, 0);
    for (int i = 0; i < 4; ++i) dpt.out_channels[i] = w.Dim(p + "projects." + std::to_string(i) + ".weight", 4, 0);
  }
  if (enable_depth) depth_head.output_dim = w.Dim("depth_head.scratch.output_conv2.2.weight", 4, 0);
  if (enable_point) point_head.output_dim = w.Dim("point_head.scratch.output_conv2.2.weight", 4, 0);
  w.Agree("patch_size", d.patch_size, patch_size);
  w.Agree("embed_dim", d.aggregator.embed_dim, aggregator.embed_dim);
  w.Agree("aggregator.embed_dim", d.aggregator.embed_dim, aggregator.embed_dim);
  w.Agree("aggregator.depth", d.aggregator.depth, aggregator.depth);
  w.Agree("aggregator.mlp_ratio", d.aggregator.mlp_hidden, aggregator.mlp_hidden);
  w.Agree("aggregator.num_register_tokens", d.aggregator.num_register_tokens, aggregator.num_register_tokens);
  w.Agree("aggregator.qk_norm", d.aggregator.qk_norm, aggregator.qk_norm);
  if (enable_camera) {
    w.Agree("camera_head.dim_in", d.camera_head.dim_in, camera_head.dim_in);
    w.Agree("camera_head.trunk_depth", d.camera_head.trunk_depth, camera_head.trunk_depth);
    w.Agree("camera_head.mlp_ratio", d.camera_head.mlp_hidden, camera_head.mlp_hidden);
  }
  if (dpt_prefix) {
    w.Agree("dpt_head.features", d.dpt.features, dpt.features);
    for (int i = 0; i < 4; ++i) w.Agree("dpt_head.out_channels", d.dpt.out_channels[i], dpt.out_channels[i]);
  }
  if (enable_depth) w.Agree("depth_head.output_dim", d.depth_head.output_dim, depth_head.output_dim);
  if (enable_point) w.Agree("point_head.output_dim", d.point_head.output_dim, point_head.output_dim);
  CheckConfig(*this, source.label());
}

void VggtConfig::Check() const {
  auto positive = [](int v) { return v > 0; };
  GTH_USER_CHECK(positive(patch_size) && positive(img_size)) << "config: patch_size and img_size must be positive";
  GTH_USER_CHECK(positive(dino.num_heads) && dino.embed_dim % dino.num_heads == 0)
      << "config: dino.num_heads (" << dino.num_heads << ") must divide dino.embed_dim (" << dino.embed_dim << ")";
  GTH_USER_CHECK(positive(aggregator.num_heads) && aggregator.embed_dim % aggregator.num_heads == 0 &&
                 (aggregator.embed_dim / aggregator.num_heads) % 4 == 0)
      << "config: aggregator.num_heads (" << aggregator.num_heads
      << ") must divide aggregator.embed_dim into head widths divisible by 4";
  GTH_USER_CHECK(dino.embed_dim == aggregator.embed_dim)
      << "config: DINO width " << dino.embed_dim << " differs from the aggregator width " << aggregator.embed_dim;
  GTH_USER_CHECK(dino.num_register_tokens == aggregator.num_register_tokens)
      << "config: DINO and aggregator register token counts differ";
  GTH_USER_CHECK(camera_head.dim_in == 2 * aggregator.embed_dim)
      << "config: camera_head.dim_in must be 2 x aggregator.embed_dim";
  GTH_USER_CHECK(positive(camera_head.num_heads) && camera_head.dim_in % camera_head.num_heads == 0)
      << "config: camera_head.num_heads must divide dim_in";
  GTH_USER_CHECK(positive(camera_head.iterations)) << "config: camera_head.iterations must be positive";
  for (int l : dpt.layers)
    GTH_USER_CHECK(l >= 0 && l < aggregator.depth)
        << "config: DPT layer " << l << " is outside the aggregator's " << aggregator.depth << " layers";
  for (const HeadOutput* h : {&depth_head, &point_head}) {
    static const std::set<std::string> acts = {"exp", "inv_log", "linear", "relu", "sigmoid", "norm_exp", "norm"};
    static const std::set<std::string> confs = {"expp1", "expp0", "sigmoid"};
    GTH_USER_CHECK(acts.count(h->activation)) << "config: unsupported head activation '" << h->activation << "'";
    GTH_USER_CHECK(confs.count(h->conf_activation)) << "config: unsupported confidence activation '" << h->conf_activation << "'";
    GTH_USER_CHECK(h->output_dim >= 2) << "config: head output_dim must be at least 2";
  }
}

}  // namespace gth::models
