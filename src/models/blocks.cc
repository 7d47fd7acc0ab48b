#include "models/blocks.h"

namespace gth::models {

nn::BlockWeights BindBlock(WeightBinder* b,
                           const std::string& p,
                           int64_t dim,
                           int64_t hidden,
                           int64_t head_dim,
                           bool qk_norm,
                           bool layer_scale) {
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

}  // namespace gth::models
