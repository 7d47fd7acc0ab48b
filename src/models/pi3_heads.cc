#include "models/pi3_heads.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/ops.h"
#include "nn/rope.h"

namespace gth::models {

Pi3HeadDecoderWeights BindPi3HeadDecoder(WeightBinder* b,
                                         const std::string& p,
                                         const Pi3Config::HeadDecoder& c,
                                         int64_t in_dim) {
  Pi3HeadDecoderWeights w;
  const int64_t d = c.embed_dim;
  w.projects_w = b->Require(p + "projects.weight", {d, in_dim});
  w.projects_b = b->Require(p + "projects.bias", {d});
  // ref: transformer_head.py: BlockRope without QK-norm and without LayerScale (init_values None).
  for (int i = 0; i < c.depth; ++i)
    w.blocks.push_back(BindBlock(b, p + "blocks." + std::to_string(i) + ".", d, c.mlp_hidden,
                                 d / c.num_heads,
                                 /*qk_norm=*/false, /*layer_scale=*/false));
  w.linear_out_w = b->Require(p + "linear_out.weight", {c.out_dim, d});
  w.linear_out_b = b->Require(p + "linear_out.bias", {c.out_dim});
  return w;
}

Pi3CameraHeadWeights BindPi3CameraHead(WeightBinder* b, const std::string& p, int64_t dim) {
  Pi3CameraHeadWeights w;
  for (int i = 0; i < 2; ++i) {
    const std::string q = p + "res_conv." + std::to_string(i) + ".res_conv";
    Pi3CameraHeadWeights::ResConv r;
    r.w1 = b->Require(q + "1.weight", {dim, dim});
    r.b1 = b->Require(q + "1.bias", {dim});
    r.w2 = b->Require(q + "2.weight", {dim, dim});
    r.b2 = b->Require(q + "2.bias", {dim});
    r.w3 = b->Require(q + "3.weight", {dim, dim});
    r.b3 = b->Require(q + "3.bias", {dim});
    w.res_conv.push_back(r);
  }
  w.mlp0_w = b->Require(p + "more_mlps.0.weight", {dim, dim});
  w.mlp0_b = b->Require(p + "more_mlps.0.bias", {dim});
  w.mlp2_w = b->Require(p + "more_mlps.2.weight", {dim, dim});
  w.mlp2_b = b->Require(p + "more_mlps.2.bias", {dim});
  w.fc_t_w = b->Require(p + "fc_t.weight", {3, dim});
  w.fc_t_b = b->Require(p + "fc_t.bias", {3});
  w.fc_rot_w = b->Require(p + "fc_rot.weight", {9, dim});
  w.fc_rot_b = b->Require(p + "fc_rot.bias", {9});
  return w;
}

Tensor RunPi3HeadDecoder(const Pi3HeadDecoderWeights& w,
                         const Pi3Config::HeadDecoder& c,
                         const Tensor& features,
                         const TokenGrid& grid,
                         float rope_freq,
                         const int32_t* pos) {
  const int64_t p = grid.tokens_per_frame(), t = grid.num_tokens(),
                np = grid.patch_h * grid.patch_w;
  GTH_CHECK(features.ndim() == 2 && features.dim(0) == t) << ShapeToString(features.shape());
  Tensor x = nn::Linear(features, w.projects_w, w.projects_b);  // [T, D]
  const nn::Rope2d rope(c.embed_dim / c.num_heads, rope_freq);
  nn::BlockConfig bc;
  bc.heads = c.num_heads;
  bc.norm_eps = c.eps;
  const nn::AttentionLayout layout =
      nn::AttentionLayout::Local(t, p);  // per frame, registers included
  for (const nn::BlockWeights& blk : w.blocks) nn::RunBlock(blk, bc, layout, &rope, pos, &x);
  // linear_out on the patch tokens only (the registers are dropped right after it in the
  // reference).
  const int64_t d = x.dim(1), out = w.linear_out_w.dim(0);
  Tensor y = Tensor::Empty({grid.frames, np, out});
  for (int64_t f = 0; f < grid.frames; ++f)
    nn::LinearRaw(x.data() + (f * p + grid.patch_start) * d, np, d, d, w.linear_out_w.data(),
                  w.linear_out_b.data(), out, y.data() + f * np * out, out);
  return y;
}

Tensor RunPixelShuffleHead(const Tensor& tokens,
                           const Tensor& w,
                           const Tensor& b,
                           const TokenGrid& grid,
                           int patch,
                           int channels) {
  const int64_t s = grid.frames, hp = grid.patch_h, wp = grid.patch_w, np = hp * wp;
  const int64_t pp = static_cast<int64_t>(patch) * patch;
  GTH_CHECK(tokens.ndim() == 3 && tokens.dim(0) == s && tokens.dim(1) == np)
      << ShapeToString(tokens.shape());
  GTH_CHECK_EQ(w.dim(0), channels * pp);
  const Tensor proj = nn::Linear(tokens, w, b);  // [S, np, C*p*p]
  const int64_t height = hp * patch, width = wp * patch;
  Tensor out = Tensor::Empty({s, height, width, channels});
  ParallelFor(s * np, 16, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const int64_t f = i / np, n = i % np, py = n / wp, px = n % wp;
      const float* src = proj.data() + i * channels * pp;
      for (int64_t r = 0; r < patch; ++r)
        for (int64_t col = 0; col < patch; ++col) {
          float* dst =
              out.data() + ((f * height + py * patch + r) * width + px * patch + col) * channels;
          for (int ch = 0; ch < channels; ++ch) dst[ch] = src[ch * pp + r * patch + col];
        }
    }
  });
  return out;
}

void ActivateLocalPoints(Tensor* raw) {
  GTH_CHECK_EQ(raw->dim(-1), 3);
  float* d = raw->data();
  ParallelFor(raw->numel() / 3, 4096, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      float* v = d + 3 * i;
      const float z = std::exp(v[2]);  // ref: pi3.py, no clamp in Pi3 (Pi3X clamps at 15)
      v[0] *= z;
      v[1] *= z;
      v[2] = z;
    }
  });
}

Eigen::Matrix3d OrthogonaliseRotation(const float m[9]) {
  Eigen::Matrix3d a;
  for (int r = 0; r < 3; ++r) {
    double n = 0;
    for (int c = 0; c < 3; ++c) n += static_cast<double>(m[3 * r + c]) * m[3 * r + c];
    const double scale = 1.0 / std::max(std::sqrt(n), 1e-12);  // F.normalize(dim=-1)
    for (int c = 0; c < 3; ++c) a(r, c) = m[3 * r + c] * scale;
  }
  // Singular values come sorted in decreasing order, so the sign fix lands on the smallest.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d u = svd.matrixU(), v = svd.matrixV();
  Eigen::Vector3d diag(1.0, 1.0, (u * v.transpose()).determinant() < 0 ? -1.0 : 1.0);
  return u * diag.asDiagonal() * v.transpose();
}

Tensor RunPi3CameraHead(const Pi3CameraHeadWeights& w, const Tensor& tokens) {
  GTH_CHECK_EQ(tokens.ndim(), 3);
  const int64_t s = tokens.dim(0), np = tokens.dim(1), dim = tokens.dim(2);
  Tensor x = tokens.Clone().Reshape({s * np, dim});
  // Residual MLP blocks per token: r += relu(L3(relu(L2(relu(L1(r)))))).
  for (const Pi3CameraHeadWeights::ResConv& rc : w.res_conv) {
    Tensor y = nn::Linear(x, rc.w1, rc.b1);
    nn::ReluInPlace(&y);
    y = nn::Linear(y, rc.w2, rc.b2);
    nn::ReluInPlace(&y);
    y = nn::Linear(y, rc.w3, rc.b3);
    nn::ReluInPlace(&y);
    nn::AddInPlace(&x, y);
  }
  // Adaptive average pool over the patch tokens of each frame.
  Tensor pooled = Tensor::Empty({s, dim});
  for (int64_t f = 0; f < s; ++f)
    for (int64_t c = 0; c < dim; ++c) {
      double sum = 0;
      for (int64_t n = 0; n < np; ++n) sum += x[(f * np + n) * dim + c];
      pooled[f * dim + c] = static_cast<float>(sum / np);
    }
  Tensor h = nn::Linear(pooled, w.mlp0_w, w.mlp0_b);
  nn::ReluInPlace(&h);
  h = nn::Linear(h, w.mlp2_w, w.mlp2_b);
  nn::ReluInPlace(&h);
  const Tensor t = nn::Linear(h, w.fc_t_w, w.fc_t_b);        // [S, 3]
  const Tensor rot = nn::Linear(h, w.fc_rot_w, w.fc_rot_b);  // [S, 9], row-major 3x3
  Tensor poses({s, 4, 4});
  for (int64_t f = 0; f < s; ++f) {
    const Eigen::Matrix3d r = OrthogonaliseRotation(rot.data() + 9 * f);
    float* pm = poses.data() + 16 * f;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) pm[4 * i + j] = static_cast<float>(r(i, j));
      pm[4 * i + 3] = t[3 * f + i];
    }
    pm[15] = 1.0f;
  }
  return poses;
}

Tensor LocalToWorld(const Tensor& local, const Tensor& poses) {
  GTH_CHECK(local.ndim() == 4 && local.dim(3) == 3) << ShapeToString(local.shape());
  const int64_t s = local.dim(0), hw = local.dim(1) * local.dim(2);
  GTH_CHECK(poses.shape() == (Shape{s, 4, 4})) << ShapeToString(poses.shape());
  Tensor out = Tensor::Empty(local.shape());
  ParallelFor(s * hw, 4096, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const float* m = poses.data() + 16 * (i / hw);
      const float* p = local.data() + 3 * i;
      float* q = out.data() + 3 * i;
      for (int r = 0; r < 3; ++r)
        q[r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
    }
  });
  return out;
}

}  // namespace gth::models
