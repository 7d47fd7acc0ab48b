#include "models/pi3_config.h"

#include <string>

#include "core/check.h"
#include "core/fs.h"
#include "models/config_reader.h"
#include "models/weights.h"

namespace gth::models {

namespace {

const char* const kHeadSections[3] = {"point_decoder", "conf_decoder", "camera_decoder"};

}  // namespace

Pi3Config Pi3Config::FromJsonFile(const std::string& path) {
  return FromJsonText(ReadTextFile(path), path);
}

Pi3Config Pi3Config::FromJsonText(const std::string& text, const std::string& label) {
  Pi3Config c;
  const ConfigReader r(text, label, "pi3", &c.declared);
  // The Hugging Face config.json of yyfz233/Pi3: the constructor kwargs (docs/pi3.md).
  std::string pos;
  if (r.Read("", "pos_type", &pos)) {
    GTH_USER_CHECK(pos.rfind("rope", 0) == 0 && pos.size() > 4 &&
                   pos.find_first_not_of("0123456789.", 4) == std::string::npos)
        << label << ": pos_type '" << pos << "' is not 'rope<base>'";
    c.decoder.rope_freq = std::stof(pos.substr(4));
  }
  std::string size;
  if (r.Read("", "decoder_size", &size))
    GTH_USER_CHECK(size == "large")
        << label << ": decoder_size \"" << size
        << "\" is not supported (only \"large\": the official small/base variants are "
           "not shape-consistent)";
  r.Read("", "patch_size", &c.patch_size);
  r.Read("", "img_size", &c.img_size);
  c.encoder.Read(r, "encoder");
  if (r.HasSection("decoder")) {
    r.Read("decoder", "embed_dim", &c.decoder.embed_dim);
    r.Read("decoder", "depth", &c.decoder.depth);
    r.Read("decoder", "num_heads", &c.decoder.num_heads);
    r.Read("decoder", "num_register_tokens", &c.decoder.num_register_tokens);
    r.Read("decoder", "qk_norm", &c.decoder.qk_norm);
    r.Read("decoder", "qk_norm_eps", &c.decoder.qk_norm_eps);
    r.Read("decoder", "rope_freq", &c.decoder.rope_freq);
    r.Read("decoder", "layernorm_eps", &c.decoder.eps);
    c.decoder.mlp_hidden = 4 * c.decoder.embed_dim;
    r.ReadMlpRatio("decoder", c.decoder.embed_dim, &c.decoder.mlp_hidden);
    // "global_layers" is a description ("decoder layer 2g+1 is global layer g"), not a setting.
  }
  HeadDecoder* heads[3] = {&c.point_decoder, &c.conf_decoder, &c.camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const std::string sec = kHeadSections[i];
    if (!r.HasSection(sec)) continue;
    HeadDecoder& h = *heads[i];
    r.Read(sec, "embed_dim", &h.embed_dim);
    r.Read(sec, "depth", &h.depth);
    r.Read(sec, "num_heads", &h.num_heads);
    r.Read(sec, "out_dim", &h.out_dim);
    r.Read(sec, "layernorm_eps", &h.eps);
    h.mlp_hidden = 4 * h.embed_dim;
    r.ReadMlpRatio(sec, h.embed_dim, &h.mlp_hidden);
  }
  r.Read("camera_head", "dim", &c.camera_head.dim);
  r.LogUnknownKeys({"model", "patch_size", "img_size", "pos_type", "decoder_size", "encoder",
                    "decoder", "point_decoder", "conf_decoder", "camera_decoder", "camera_head"});
  CheckConfig(c, label);
  return c;
}

void Pi3Config::ResolveFromWeights(const WeightSource& source) {
  if (source.synthetic()) return;
  const Pi3Config d = *this;  // the values the file declared
  const WeightShapes w(source, d.declared);
  encoder.Resolve(w, "encoder.", "encoder", d.encoder);
  patch_size = w.Dim("encoder.patch_embed.proj.weight", 4, 2);
  img_size = w.PosEmbedGrid("encoder.pos_embed") * patch_size;
  decoder.num_register_tokens = w.Dim("register_token", 4, 2);
  decoder.embed_dim = w.Dim("register_token", 4, 3);
  decoder.depth = w.CountBlocks("decoder.");
  decoder.mlp_hidden = w.Dim("decoder.0.mlp.fc1.weight", 2, 0);
  decoder.qk_norm = w.Has("decoder.0.attn.q_norm.weight");
  HeadDecoder* heads[3] = {&point_decoder, &conf_decoder, &camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const std::string p = std::string(kHeadSections[i]) + ".";
    heads[i]->embed_dim = w.Dim(p + "projects.weight", 2, 0);
    heads[i]->depth = w.CountBlocks(p + "blocks.");
    heads[i]->mlp_hidden = w.Dim(p + "blocks.0.mlp.fc1.weight", 2, 0);
    heads[i]->out_dim = w.Dim(p + "linear_out.weight", 2, 0);
  }
  camera_head.dim = w.Dim("camera_head.fc_t.weight", 2, 1);
  w.Agree("patch_size", d.patch_size, patch_size);
  w.Agree("img_size", d.img_size, img_size);
  w.Agree("encoder.embed_dim", d.encoder.embed_dim, encoder.embed_dim);
  w.Agree("encoder.depth", d.encoder.depth, encoder.depth);
  w.Agree("encoder.mlp_ratio", d.encoder.mlp_hidden, encoder.mlp_hidden);
  w.Agree("encoder.num_register_tokens", d.encoder.num_register_tokens,
          encoder.num_register_tokens);
  w.Agree("decoder.embed_dim", d.decoder.embed_dim, decoder.embed_dim);
  w.Agree("decoder.depth", d.decoder.depth, decoder.depth);
  w.Agree("decoder.mlp_ratio", d.decoder.mlp_hidden, decoder.mlp_hidden);
  w.Agree("decoder.num_register_tokens", d.decoder.num_register_tokens,
          decoder.num_register_tokens);
  w.Agree("decoder.qk_norm", d.decoder.qk_norm, decoder.qk_norm);
  const HeadDecoder* declared_heads[3] = {&d.point_decoder, &d.conf_decoder, &d.camera_decoder};
  for (int i = 0; i < 3; ++i) {
    const std::string sec = kHeadSections[i];
    w.Agree(sec + ".embed_dim", declared_heads[i]->embed_dim, heads[i]->embed_dim);
    w.Agree(sec + ".depth", declared_heads[i]->depth, heads[i]->depth);
    w.Agree(sec + ".mlp_ratio", declared_heads[i]->mlp_hidden, heads[i]->mlp_hidden);
    w.Agree(sec + ".out_dim", declared_heads[i]->out_dim, heads[i]->out_dim);
  }
  w.Agree("camera_head.dim", d.camera_head.dim, camera_head.dim);
  CheckConfig(*this, source.label());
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

}  // namespace gth::models
