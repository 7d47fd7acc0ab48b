#include "models/vggt_heads.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <cstring>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/conv.h"
#include "nn/gemm.h"
#include "nn/ops.h"
#include "nn/workspace.h"

namespace gth::models {

CameraHeadWeights BindCameraHead(WeightBinder* b, const VggtConfig& c) {
  const std::string p = "camera_head.";
  const int64_t d = c.camera_head.dim_in;
  CameraHeadWeights w;
  w.empty_pose_tokens = b->Require(p + "empty_pose_tokens", {1, 1, 9});
  w.embed_pose_w = b->Require(p + "embed_pose.weight", {d, 9});
  w.embed_pose_b = b->Require(p + "embed_pose.bias", {d});
  w.modulation_w = b->Require(p + "poseLN_modulation.1.weight", {3 * d, d});
  w.modulation_b = b->Require(p + "poseLN_modulation.1.bias", {3 * d});
  for (int i = 0; i < c.camera_head.trunk_depth; ++i)
    w.trunk.push_back(BindBlock(b, p + "trunk." + std::to_string(i) + ".", d, c.camera_head.mlp_hidden,
                                d / c.camera_head.num_heads, false));
  w.token_norm_w = b->Require(p + "token_norm.weight", {d});
  w.token_norm_b = b->Require(p + "token_norm.bias", {d});
  w.trunk_norm_w = b->Require(p + "trunk_norm.weight", {d});
  w.trunk_norm_b = b->Require(p + "trunk_norm.bias", {d});
  const int64_t hb = c.camera_head.branch_hidden;
  w.branch_fc1_w = b->Require(p + "pose_branch.fc1.weight", {hb, d});
  w.branch_fc1_b = b->Require(p + "pose_branch.fc1.bias", {hb});
  w.branch_fc2_w = b->Require(p + "pose_branch.fc2.weight", {9, hb});
  w.branch_fc2_b = b->Require(p + "pose_branch.fc2.bias", {9});
  return w;
}

DptHeadWeights BindDptHead(WeightBinder* b, const VggtConfig& c, const std::string& p, int output_dim) {
  DptHeadWeights w;
  const int64_t din = 2 * c.aggregator.embed_dim, f = c.dpt.features;
  const auto& oc = c.dpt.out_channels;
  w.norm_w = b->Require(p + "norm.weight", {din});
  w.norm_b = b->Require(p + "norm.bias", {din});
  for (int i = 0; i < 4; ++i) {
    const std::string q = p + "projects." + std::to_string(i) + ".";
    w.projects[i] = {b->Require(q + "weight", {oc[i], din, 1, 1}), b->Require(q + "bias", {oc[i]})};
  }
  w.resize0 = {b->Require(p + "resize_layers.0.weight", {oc[0], oc[0], 4, 4}),
               b->Require(p + "resize_layers.0.bias", {oc[0]})};
  w.resize1 = {b->Require(p + "resize_layers.1.weight", {oc[1], oc[1], 2, 2}),
               b->Require(p + "resize_layers.1.bias", {oc[1]})};
  w.resize3 = {b->Require(p + "resize_layers.3.weight", {oc[3], oc[3], 3, 3}),
               b->Require(p + "resize_layers.3.bias", {oc[3]})};
  for (int i = 0; i < 4; ++i)
    w.layer_rn[i] = {b->Require(p + "scratch.layer" + std::to_string(i + 1) + "_rn.weight", {f, oc[i], 3, 3}), Tensor()};
  auto conv = [&](const std::string& q, int64_t out, int64_t in, int64_t k) {
    return Conv{b->Require(q + ".weight", {out, in, k, k}), b->Require(q + ".bias", {out})};
  };
  for (int i = 0; i < 4; ++i) {
    const std::string q = p + "scratch.refinenet" + std::to_string(i + 1) + ".";
    DptHeadWeights::Fusion& fu = w.refinenet[i];
    fu.has_rcu1 = i != 3;  // refinenet4 has no first residual unit
    if (fu.has_rcu1) fu.rcu1 = {conv(q + "resConfUnit1.conv1", f, f, 3), conv(q + "resConfUnit1.conv2", f, f, 3)};
    fu.rcu2 = {conv(q + "resConfUnit2.conv1", f, f, 3), conv(q + "resConfUnit2.conv2", f, f, 3)};
    fu.out_conv = conv(q + "out_conv", f, f, 1);
  }
  w.output_conv1 = conv(p + "scratch.output_conv1", f / 2, f, 3);
  w.output_conv2a = conv(p + "scratch.output_conv2.0", 32, f / 2, 3);
  w.output_conv2b = conv(p + "scratch.output_conv2.2", output_dim, 32, 1);
  return w;
}

std::vector<Tensor> RunCameraHead(const CameraHeadWeights& w, const VggtConfig& c, const Tensor& camera_tokens) {
  const int64_t s = camera_tokens.dim(0), d = c.camera_head.dim_in;
  GTH_CHECK(camera_tokens.shape() == (Shape{s, d}));
  // Normalised once (fixed across iterations).
  Tensor tokens = camera_tokens.Clone();
  nn::LayerNormInPlace(&tokens, w.token_norm_w, w.token_norm_b, 1e-5f);
  Tensor normed = nn::LayerNorm(tokens, Tensor(), Tensor(), 1e-6f);  // adaln_norm, no affine
  nn::BlockConfig bc;
  bc.heads = c.camera_head.num_heads;
  bc.norm_eps = 1e-5f;
  const nn::AttentionLayout layout = nn::AttentionLayout::Dense(s);
  std::vector<Tensor> results;
  Tensor enc;  // accumulated raw encoding [S, 9]
  for (int it = 0; it < c.camera_head.iterations; ++it) {
    Tensor in = Tensor::Empty({s, 9});
    for (int64_t f = 0; f < s; ++f)
      std::memcpy(in.data() + f * 9, it == 0 ? w.empty_pose_tokens.data() : enc.data() + f * 9, sizeof(float) * 9);
    Tensor u = nn::Linear(in, w.embed_pose_w, w.embed_pose_b);
    nn::SiluInPlace(&u);
    Tensor mod = nn::Linear(u, w.modulation_w, w.modulation_b);  // shift | scale | gate
    Tensor x = Tensor::Empty({s, d});
    for (int64_t f = 0; f < s; ++f) {
      const float* shift = mod.data() + f * 3 * d;
      const float* scale = shift + d;
      const float* gate = shift + 2 * d;
      for (int64_t i = 0; i < d; ++i) {
        const float v = normed[f * d + i] * (1.0f + scale[i]) + shift[i];
        x[f * d + i] = gate[i] * v + tokens[f * d + i];
      }
    }
    for (const nn::BlockWeights& blk : w.trunk) nn::RunBlock(blk, bc, layout, nullptr, nullptr, &x);
    nn::LayerNormInPlace(&x, w.trunk_norm_w, w.trunk_norm_b, 1e-5f);
    Tensor hdn = nn::Linear(x, w.branch_fc1_w, w.branch_fc1_b);
    nn::GeluInPlace(&hdn);
    Tensor delta = nn::Linear(hdn, w.branch_fc2_w, w.branch_fc2_b);
    if (it == 0) enc = delta;
    else nn::AddInPlace(&enc, delta);
    // Activation: translation and quaternion linear, field of view ReLU.
    Tensor act = enc.Clone();
    for (int64_t f = 0; f < s; ++f)
      for (int k = 7; k < 9; ++k) act[f * 9 + k] = std::max(0.0f, act[f * 9 + k]);
    results.push_back(act);
  }
  return results;
}

void AddDptPositionEmbedding(Tensor* x, double aspect, int64_t full_h, int64_t row0) {
  const int64_t h = x->dim(0), w = x->dim(1), c = x->dim(2);
  if (full_h < 0) full_h = h;
  GTH_CHECK(c % 4 == 0) << "DPT position embedding needs channels divisible by 4";
  GTH_CHECK(row0 >= 0 && row0 + h <= full_h);
  const double diag = std::sqrt(aspect * aspect + 1.0);
  const double sx = aspect / diag, sy = 1.0 / diag;
  // linspace(-s (n-1)/n, +s (n-1)/n, n) in float32, as the reference builds its grid.
  auto coord = [](int64_t i, int64_t n, double s) -> double {
    const float span = static_cast<float>(s * (n - 1) / n);
    if (n == 1) return -span;
    const float step = (2 * span) / static_cast<float>(n - 1);
    return static_cast<float>(-span + step * static_cast<float>(i));
  };
  const int64_t q = c / 4;
  std::vector<double> omega(q);
  for (int64_t k = 0; k < q; ++k) omega[k] = 1.0 / std::pow(100.0, static_cast<double>(k) / q);
  // The x terms depend on (column, k) only and the y terms on (row, k): tabulated once.
  std::vector<float> col_sin(w * q), col_cos(w * q), row_sin(h * q), row_cos(h * q);
  for (int64_t k = 0; k < q; ++k) {
    for (int64_t j = 0; j < w; ++j) {
      const double v = coord(j, w, sx) * omega[k];
      col_sin[j * q + k] = 0.1f * static_cast<float>(std::sin(v));
      col_cos[j * q + k] = 0.1f * static_cast<float>(std::cos(v));
    }
    for (int64_t i = 0; i < h; ++i) {
      const double v = coord(row0 + i, full_h, sy) * omega[k];
      row_sin[i * q + k] = 0.1f * static_cast<float>(std::sin(v));
      row_cos[i * q + k] = 0.1f * static_cast<float>(std::cos(v));
    }
  }
  float* d = x->data();
  ParallelFor(h, 1, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i)
      for (int64_t j = 0; j < w; ++j) {
        float* px = d + (i * w + j) * c;
        for (int64_t k = 0; k < q; ++k) {
          px[k] += col_sin[j * q + k];
          px[q + k] += col_cos[j * q + k];
          px[2 * q + k] += row_sin[i * q + k];
          px[3 * q + k] += row_cos[i * q + k];
        }
      }
  });
}

namespace {

// Workspace slots of the DPT head's maps (all channels-last); each is reserved once at its
// largest use (SlotFloats) and reused by every level, frame and call.
enum Slot : int { kTokens, kProjected, kResized, kFeature0, kFeature1, kFeature2, kFeature3, kHidden, kFused,
                  kOutConv1, kFullRes, kOutConv2, kNumSlots };

// The full-resolution tail of a head (upsampling, position embedding, 3x3 and 1x1 convolutions)
// runs in equal bands of at most kDptBandRows rows: its maps would be 130 MB at 518x392 (their
// first touch cost as much as the convolutions on a VM), a band's are 33 MB; bands of 64 rows
// were 2% slower a frame once the maps were touched.
int64_t BandRows(int64_t image_h, int64_t max_rows = kDptBandRows) {
  const int64_t bands = (image_h + max_rows - 1) / max_rows;
  return (image_h + bands - 1) / bands;
}

// Floats each slot needs for an image of h x w: the largest map it holds (level l's feature map
// is 4, 2, 1 and 1/2 times the patch grid per side; the fusions upsample to 8x).
std::array<int64_t, kNumSlots> SlotFloats(const VggtConfig& c, int64_t h, int64_t w) {
  const int64_t hp = h / c.patch_size, wp = w / c.patch_size, np = hp * wp;
  const int64_t f = c.dpt.features;
  const auto& oc = c.dpt.out_channels;
  const int64_t half = nn::ConvOutputSize(hp, 3, 2, 1) * nn::ConvOutputSize(wp, 3, 2, 1);
  std::array<int64_t, kNumSlots> n{};
  n[kTokens] = np * 2 * c.aggregator.embed_dim;
  n[kProjected] = np * *std::max_element(oc.begin(), oc.end());
  n[kResized] = std::max({16 * np * oc[0], 4 * np * oc[1], half * oc[3]});
  n[kFeature0] = 16 * np * f;
  n[kFeature1] = 4 * np * f;
  n[kFeature2] = np * f;
  n[kFeature3] = half * f;
  n[kHidden] = 16 * np * f;
  n[kFused] = 64 * np * f;
  n[kOutConv1] = 64 * np * (f / 2);
  n[kFullRes] = (BandRows(h) + 2) * w * (f / 2);
  n[kOutConv2] = BandRows(h) * w * 32;
  return n;
}

Tensor Map(nn::Workspace* ws, int slot, int64_t h, int64_t w, int64_t c) {
  return Tensor::View(ws->Get(slot, h * w * c), {h, w, c}, nullptr);
}

// ResidualConvUnit in place on x, with the checkpoint's in-place ReLU quirk: the skip adds
// relu(x), not x. `also_add` (may be null) joins the skip, so the fusion block's sum costs no
// extra pass.
void Rcu(const DptHeadWeights::Rcu& u, bool bf16, Tensor* x, const Tensor* also_add, nn::Workspace* ws) {
  nn::ReluInPlace(x);
  Tensor hidden = Map(ws, kHidden, x->dim(0), x->dim(1), u.conv1.w.dim(0));
  nn::Conv2d(*x, u.conv1.w, u.conv1.b, 1, 1, {false, true, bf16}, &hidden);
  if (also_add) nn::AddInPlace(x, *also_add);
  nn::Conv2d(hidden, u.conv2.w, u.conv2.b, 1, 1, {true, false, bf16}, x);
}

// FeatureFusionBlock: out_conv(upsample(RCU2(a + RCU1(b)))) -> the kFused slot. Works in place on
// `b`'s map (or on `a`'s when there is no b); `a` may be the kFused slot itself, read before it
// is overwritten.
Tensor Fuse(const DptHeadWeights::Fusion& f, bool bf16, Tensor a, Tensor* b, int64_t out_h, int64_t out_w,
            nn::Workspace* ws) {
  Tensor x = a;
  if (b) {
    Rcu(f.rcu1, bf16, b, &a, ws);
    x = *b;
  }
  Rcu(f.rcu2, bf16, &x, nullptr, ws);
  // out_conv is 1x1 and each upsampled value a weighted mean (weights summing to 1): the two
  // commute, so the convolution runs before the upsampling, on a quarter of the pixels, and no
  // map holds the upsampled input (68 MB at 518x392, its first touch included).
  Tensor low = Map(ws, kHidden, x.dim(0), x.dim(1), f.out_conv.w.dim(0));
  nn::Conv2d(x, f.out_conv.w, f.out_conv.b, 1, 0, {false, false, bf16}, &low);
  Tensor fused = Map(ws, kFused, out_h, out_w, low.dim(2));
  nn::ResizeBilinearAlignCorners(low, &fused);
  return fused;
}

}  // namespace

int64_t DptWorkspaceBytes(const VggtConfig& config, int64_t image_h, int64_t image_w) {
  const std::array<int64_t, kNumSlots> floats = SlotFloats(config, image_h, image_w);
  return 4 * std::accumulate(floats.begin(), floats.end(), int64_t{0});
}

Tensor RunDptHead(const DptHeadWeights& w, const VggtConfig& c, const DptFrameInput& input, const TokenGrid& grid,
                  int64_t image_h, int64_t image_w, nn::Workspace* workspace, int64_t max_band_rows) {
  GTH_CHECK(max_band_rows >= 1);
  nn::Workspace local;
  nn::Workspace* ws = workspace ? workspace : &local;
  const std::array<int64_t, kNumSlots> floats = SlotFloats(c, image_h, image_w);
  for (int slot = 0; slot < kNumSlots; ++slot) ws->Get(slot, floats[slot]);  // once: no map grows later
  const int64_t s = grid.frames, p = grid.tokens_per_frame(), hp = grid.patch_h, wp = grid.patch_w;
  const int64_t np = hp * wp, din = 2 * c.aggregator.embed_dim;
  const double aspect = static_cast<double>(image_w) / image_h;
  const Conv& last = w.output_conv2b;
  const int64_t out_dim = last.w.dim(0), last_in = last.w.dim(1), hw = image_h * image_w;
  Tensor out = Tensor::Empty({s, out_dim, image_h, image_w});
  // Maps are channels-last [h, w, C] throughout (nn/conv.h); the output is [S, D, H, W].
  for (int64_t f = 0; f < s; ++f) {
    Tensor feats[4];
    for (int l = 0; l < 4; ++l) {
      // Patch tokens of this frame, normalised by the shared norm: already a [hp, wp, din] map.
      const Tensor frame = input(l, f);
      GTH_CHECK(frame.shape() == (Shape{p, din}));
      Tensor z = Tensor::View(ws->Get(kTokens, np * din), {np, din}, nullptr);
      std::memcpy(z.data(), frame.data() + grid.patch_start * din, sizeof(float) * np * din);
      nn::LayerNormInPlace(&z, w.norm_w, w.norm_b, 1e-5f);
      const Conv& project = w.projects[l];
      const int64_t oc = project.w.dim(0);
      Tensor proj = Map(ws, kProjected, hp, wp, oc);
      for (int64_t t = 0; t < np; ++t) std::memcpy(proj.data() + t * oc, project.b.data(), sizeof(float) * oc);
      // proj[np, oc] = z [np, din] * W^T
      nn::Gemm(false, true, np, oc, din, 1.0f, z.data(), din, project.w.data(), din, 1.0f, proj.data(), oc);
      AddDptPositionEmbedding(&proj, aspect);
      Tensor r = proj;
      if (l != 2) {
        const Conv& rs = l == 0 ? w.resize0 : l == 1 ? w.resize1 : w.resize3;
        const int64_t k = rs.w.dim(2);
        if (l < 2) {  // transposed convolutions, kernel = stride (4, 2)
          r = Map(ws, kResized, nn::ConvTransposeOutputSize(hp, k, static_cast<int>(k), 0),
                  nn::ConvTransposeOutputSize(wp, k, static_cast<int>(k), 0), rs.w.dim(1));
          nn::ConvTranspose2d(proj, rs.w, rs.b, static_cast<int>(k), 0, &r);
        } else {  // 3x3, stride 2, padding 1
          r = Map(ws, kResized, nn::ConvOutputSize(hp, k, 2, 1), nn::ConvOutputSize(wp, k, 2, 1), rs.w.dim(0));
          nn::Conv2d(proj, rs.w, rs.b, 2, 1, {false, false, w.bf16}, &r);
        }
      }
      feats[l] = Map(ws, kFeature0 + l, r.dim(0), r.dim(1), w.layer_rn[l].w.dim(0));
      nn::Conv2d(r, w.layer_rn[l].w, Tensor(), 1, 1, {false, false, w.bf16}, &feats[l]);
    }
    Tensor o = Fuse(w.refinenet[3], w.bf16, feats[3], nullptr, feats[2].dim(0), feats[2].dim(1), ws);
    o = Fuse(w.refinenet[2], w.bf16, o, &feats[2], feats[1].dim(0), feats[1].dim(1), ws);
    o = Fuse(w.refinenet[1], w.bf16, o, &feats[1], feats[0].dim(0), feats[0].dim(1), ws);
    o = Fuse(w.refinenet[0], w.bf16, o, &feats[0], 2 * feats[0].dim(0), 2 * feats[0].dim(1), ws);
    Tensor o1 = Map(ws, kOutConv1, o.dim(0), o.dim(1), w.output_conv1.w.dim(0));
    nn::Conv2d(o, w.output_conv1.w, w.output_conv1.b, 1, 1, {false, false, w.bf16}, &o1);
    float* dst = out.data() + f * out_dim * hw;
    for (int64_t d = 0; d < out_dim; ++d) std::fill(dst + d * hw, dst + (d + 1) * hw, last.b[d]);
    const int64_t band_rows = BandRows(image_h, max_band_rows);
    for (int64_t r0 = 0; r0 < image_h; r0 += band_rows) {
      // Output rows [r0, r1) need the full-resolution rows [a, b): one more on each side but at
      // the map's edges, where the 3x3 convolution pads instead.
      const int64_t r1 = std::min(image_h, r0 + band_rows);
      const int64_t a = std::max<int64_t>(0, r0 - 1), b = std::min(image_h, r1 + 1);
      Tensor full = Map(ws, kFullRes, b - a, image_w, o1.dim(2));
      nn::ResizeBilinearAlignCorners(o1, &full, image_h, a);
      AddDptPositionEmbedding(&full, aspect, image_h, a);
      Tensor o2 = Map(ws, kOutConv2, r1 - r0, image_w, w.output_conv2a.w.dim(0));
      const nn::ConvPadding pad{r0 == 0 ? 1 : 0, r1 == image_h ? 1 : 0, 1};
      nn::Conv2d(full, w.output_conv2a.w, w.output_conv2a.b, 1, pad, {false, true, w.bf16}, &o2);
      // The last 1x1 convolution writes channel-first: out[D, rows] = W [D, Cin] * o2[rows, Cin]^T + b.
      nn::Gemm(false, true, out_dim, (r1 - r0) * image_w, last_in, 1.0f, last.w.data(), last_in, o2.data(), last_in,
               1.0f, dst + r0 * image_w, hw);
    }
  }
  return out;
}

void ActivateDpt(const Tensor& raw, const VggtConfig::HeadOutput& head, Tensor* values, Tensor* conf) {
  const int64_t s = raw.dim(0), d = raw.dim(1), h = raw.dim(2), w = raw.dim(3), hw = h * w;
  const int64_t nv = d - 1;
  *values = nv == 1 ? Tensor::Empty({s, h, w}) : Tensor::Empty({s, h, w, nv});
  *conf = Tensor::Empty({s, h, w});
  const std::string& act = head.activation;
  const std::string& cact = head.conf_activation;
  ParallelFor(s * hw, 4096, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const int64_t f = i / hw, px = i % hw;
      const float* src = raw.data() + f * d * hw + px;
      // norm_exp and norm work on the whole value vector.
      double norm = 0;
      for (int64_t k = 0; k < nv; ++k) norm += static_cast<double>(src[k * hw]) * src[k * hw];
      norm = std::sqrt(norm);
      for (int64_t k = 0; k < nv; ++k) {
        float v = src[k * hw];
        float r;
        if (act == "exp") r = std::exp(v);
        else if (act == "inv_log") r = (v >= 0 ? 1.0f : -1.0f) * std::expm1(std::fabs(v));
        else if (act == "relu") r = std::max(0.0f, v);
        else if (act == "sigmoid") r = 1.0f / (1.0f + std::exp(-v));
        else if (act == "norm_exp") r = static_cast<float>(v / std::max(norm, 1e-8) * std::expm1(norm));
        else if (act == "norm") r = static_cast<float>(v / std::max(norm, 1e-8));
        else r = v;  // linear
        values->data()[i * nv + k] = r;
      }
      const float cv = src[nv * hw];
      float cr;
      if (cact == "expp1") cr = 1.0f + std::exp(cv);
      else if (cact == "expp0") cr = std::exp(cv);
      else cr = 1.0f / (1.0f + std::exp(-cv));
      conf->data()[i] = cr;
    }
  });
}

}  // namespace gth::models
