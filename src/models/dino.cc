#include "models/dino.h"

#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/parallel.h"
#include "models/blocks.h"
#include "nn/conv.h"
#include "nn/ops.h"

namespace gth::models {

void DinoConfig::Read(const ConfigReader& r, const std::string& section) {
  if (!r.HasSection(section)) return;
  r.Read(section, "embed_dim", &embed_dim);
  r.Read(section, "depth", &depth);
  r.Read(section, "num_heads", &num_heads);
  r.Read(section, "num_register_tokens", &num_register_tokens);
  r.Read(section, "layernorm_eps", &eps);
  mlp_hidden = 4 * embed_dim;
  r.ReadMlpRatio(section, embed_dim, &mlp_hidden);
  // VGGT's and Pi3's DINOv2 interpolate the position embedding one way (dino.h).
  r.RequireIfPresent(section, "interpolate_antialias", true);
  r.RequireIfPresent(section, "interpolate_offset", 0.0);
}

void DinoConfig::Resolve(const WeightShapes& w, const std::string& prefix, const std::string& section,
                         const DinoConfig& declared) {
  embed_dim = w.Dim(prefix + "cls_token", 3, 2);
  depth = w.CountBlocks(prefix + "blocks.");
  mlp_hidden = w.Dim(prefix + "blocks.0.mlp.fc1.weight", 2, 0);
  num_register_tokens = w.Dim(prefix + "register_tokens", 3, 1);
  w.Agree(section + ".embed_dim", declared.embed_dim, embed_dim);
  w.Agree(section + ".depth", declared.depth, depth);
  w.Agree(section + ".mlp_ratio", declared.mlp_hidden, mlp_hidden);
  w.Agree(section + ".num_register_tokens", declared.num_register_tokens, num_register_tokens);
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
    d.blocks.push_back(BindBlock(b, p + "blocks." + std::to_string(i) + ".", dd, sh.mlp_hidden,
                                 dd / sh.num_heads, false));
  d.norm_w = b->Require(p + "norm.weight", {dd});
  d.norm_b = b->Require(p + "norm.bias", {dd});
  return d;
}

Tensor RunDinoEncoder(const DinoWeights& d,
                      const DinoRunSpec& spec,
                      const Tensor& images,
                      Tensor* cls_tokens) {
  GTH_CHECK_EQ(images.ndim(), 4);
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3), ps = d.patch_w.dim(2);
  GTH_USER_CHECK(images.dim(1) == 3) << "images must have 3 channels";
  GTH_USER_CHECK(h % ps == 0 && w % ps == 0)
      << "image size " << w << "x" << h << " is not a multiple of the patch size " << ps;
  const int64_t hp = h / ps, wp = w / ps, np = hp * wp, dim = d.patch_w.dim(0);
  const int64_t nreg = d.register_tokens.numel() ? d.register_tokens.dim(1) : 0;
  const int64_t ptok = 1 + nreg + np;
  const int64_t grid =
      static_cast<int64_t>(std::lround(std::sqrt(static_cast<double>(d.pos_embed.dim(1) - 1))));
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
                     : spec.interpolate_antialias  ? nn::ResizeBicubicAntialias(grid_img, hp, wp)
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
    for (const nn::BlockWeights& blk : d.blocks)
      nn::RunBlock(blk, bc, layout, nullptr, nullptr, &x, &workspace);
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

}  // namespace gth::models
