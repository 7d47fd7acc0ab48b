// The DINOv2 vision transformer that VGGT, Pi3 and MegaLoc share as their encoder (VGGT's
// `aggregator.patch_embed.*`, Pi3's `encoder.*`, MegaLoc's `backbone.*`: the same key names under
// each prefix). VGGT and Pi3 use it with 4 register tokens, MegaLoc without. docs/vggt.md
// ("Encoder") describes it; ref: dinov2/models/vision_transformer.py.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/config_reader.h"
#include "models/weights.h"
#include "nn/transformer.h"

namespace gth::models {

struct DinoWeights {
  Tensor patch_w, patch_b;  // [C, 3, p, p], [C]
  Tensor cls_token;         // [1, 1, C]
  Tensor pos_embed;         // [1, 1 + G*G, C]
  Tensor register_tokens;   // [1, R, C] (undefined without registers)
  std::vector<nn::BlockWeights> blocks;
  Tensor norm_w, norm_b;
};

// The shapes to bind. `grid` is the side of the learned position-embedding grid (img_size /
// patch_size); num_register_tokens = 0 binds no register_tokens tensor (MegaLoc's DINOv2).
struct DinoShape {
  int64_t dim = 1024, mlp_hidden = 4096;
  int depth = 24, num_heads = 16, num_register_tokens = 4, patch_size = 14;
  int64_t grid = 37;
};
DinoWeights BindDino(WeightBinder* b, const std::string& prefix, const DinoShape& shape);

// How the encoder runs: heads, LayerNorm eps and the per-channel input normalisation.
struct DinoRunSpec {
  int num_heads = 16;
  float eps = 1e-6f;
  float mean[3] = {0.485f, 0.456f, 0.406f};  // ImageNet
  float std[3] = {0.229f, 0.224f, 0.225f};
  // DINOv2's interpolate_pos_encoding for grids other than the native square one: antialias =
  // true (VGGT, Pi3) resizes to (h, w) with antialiased bicubic (offset must be 0); antialias =
  // false is the original DINOv2's (MegaLoc's) scale-factor bicubic, scale (h + offset) / grid.
  double interpolate_offset = 0.0;
  bool interpolate_antialias = true;
};

// The encoder's hyper-parameters as VGGT's ("dino") and Pi3's ("encoder") config files state them.
struct DinoConfig {
  int embed_dim = 1024;
  int depth = 24;
  int num_heads = 16;  // not visible in the weights
  int mlp_hidden = 4096;
  int num_register_tokens = 4;
  float eps = 1e-6f;
  DinoShape Shape(int patch_size, int64_t grid) const {
    return {embed_dim, mlp_hidden, depth, num_heads, num_register_tokens, patch_size, grid};
  }
  // Reads `section` of a config file (its MLP width follows embed_dim x mlp_ratio, 4 by default).
  void Read(const ConfigReader& r, const std::string& section);
  // The widths and depths of the encoder under `prefix` in the checkpoint ("<prefix>cls_token",
  // "<prefix>blocks.N.", ...); a value `declared` stated (under `section`) must agree.
  void Resolve(const WeightShapes& w, const std::string& prefix, const std::string& section,
               const DinoConfig& declared);
};

// images [S, 3, H, W] in [0, 1] -> normalised patch tokens [S, h*w, C] (CLS and registers
// dropped). Patch size, grid and register count are taken from the weights' shapes.
// `cls_tokens` (may be null) receives the normalised CLS tokens [S, C].
Tensor RunDinoEncoder(const DinoWeights& d,
                      const DinoRunSpec& spec,
                      const Tensor& images,
                      Tensor* cls_tokens = nullptr);

}  // namespace gth::models
