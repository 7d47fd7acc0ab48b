#include "models/megaloc.h"

#include <algorithm>
#include <cfenv>
#include <cmath>
#include <cstring>
#include <vector>

#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/timer.h"
#include "models/config_reader.h"
#include "nn/conv.h"
#include "nn/gemm.h"
#include "nn/ops.h"

namespace gth::models {

namespace {

// Python's round() of a non-negative double: to nearest, halves to even (the default IEEE rounding
// mode of nearbyint).
int64_t RoundHalfEven(double x) {
  const int saved = std::fegetround();
  std::fesetround(FE_TONEAREST);
  const double r = std::nearbyint(x);
  std::fesetround(saved);
  return static_cast<int64_t>(r);
}

// 1x1 convolution [out, in, 1, 1] as a linear weight [out, in] (shares storage).
Tensor AsLinear(const Tensor& conv) {
  if (!conv.numel()) return conv;
  return conv.Reshape({conv.dim(0), conv.dim(1)});
}

// F.normalize(v, dim): v / max(||v||, 1e-12) over n values with stride `stride`.
void L2Normalize(float* v, int64_t n, int64_t stride) {
  double sq = 0;
  for (int64_t i = 0; i < n; ++i) sq += static_cast<double>(v[i * stride]) * v[i * stride];
  const double inv = 1.0 / std::max(std::sqrt(sq), 1e-12);
  for (int64_t i = 0; i < n; ++i) v[i * stride] = static_cast<float>(v[i * stride] * inv);
}

// Two-layer MLP with ReLU between (SALAD's 1x1-conv stacks and token MLP): x [rows, in].
Tensor Mlp2(
    const Tensor& x, const Tensor& w1, const Tensor& b1, const Tensor& w2, const Tensor& b2) {
  Tensor h = nn::Linear(x, w1, b1);
  nn::ReluInPlace(&h);
  return nn::Linear(h, w2, b2);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Configuration

MegalocConfig MegalocConfig::FromJsonFile(const std::string& path) {
  return FromJsonText(ReadTextFile(path), path);
}

MegalocConfig MegalocConfig::FromJsonText(const std::string& text, const std::string& label) {
  MegalocConfig c;
  const ConfigReader r(text, label, "megaloc", &c.declared);
  Backbone& b = c.backbone;
  r.Read("backbone", "embed_dim", &b.embed_dim);
  r.Read("backbone", "depth", &b.depth);
  r.Read("backbone", "num_heads", &b.num_heads);
  r.Read("backbone", "patch_size", &b.patch_size);
  r.Read("backbone", "img_size", &b.img_size);
  r.Read("backbone", "layernorm_eps", &b.eps);
  r.Read("backbone", "interpolate_offset", &b.interpolate_offset);
  r.Read("backbone", "interpolate_antialias", &b.interpolate_antialias);
  r.ReadMlpRatio("backbone", b.embed_dim, &b.mlp_hidden);
  Salad& a = c.salad;
  r.Read("salad", "num_clusters", &a.num_clusters);
  r.Read("salad", "cluster_dim", &a.cluster_dim);
  r.Read("salad", "token_dim", &a.token_dim);
  r.Read("salad", "mlp_dim", &a.mlp_dim);
  r.Read("salad", "sinkhorn_iters", &a.sinkhorn_iters);
  r.Read("", "feat_dim", &c.feat_dim);
  r.LogUnknownKeys({"model", "backbone", "salad", "feat_dim", "input"});
  CheckConfig(c, label);
  return c;
}

void MegalocConfig::Check() const {
  const Backbone& b = backbone;
  GTH_USER_CHECK(b.patch_size > 0 && b.img_size > 0 && b.img_size % b.patch_size == 0)
      << "backbone.img_size (" << b.img_size
      << ") must be a positive multiple of backbone.patch_size (" << b.patch_size << ")";
  GTH_USER_CHECK(b.num_heads > 0 && b.embed_dim > 0 && b.embed_dim % b.num_heads == 0)
      << "backbone.num_heads (" << b.num_heads << ") must divide backbone.embed_dim ("
      << b.embed_dim << ")";
  GTH_USER_CHECK(b.depth > 0 && b.mlp_hidden > 0)
      << "backbone.depth and the MLP width must be positive";
  GTH_USER_CHECK(b.eps > 0) << "backbone.layernorm_eps must be positive";
  GTH_USER_CHECK(!b.interpolate_antialias)
      << "backbone.interpolate_antialias = true is not supported (MegaLoc's DINOv2 interpolates "
         "without antialias)";
  GTH_USER_CHECK(b.interpolate_offset >= 0 && b.interpolate_offset < 1)
      << "backbone.interpolate_offset must be in [0, 1)";
  GTH_USER_CHECK(salad.num_clusters > 0 && salad.cluster_dim > 0 && salad.token_dim > 0 &&
                 salad.mlp_dim > 0)
      << "salad widths must be positive";
  GTH_USER_CHECK(salad.sinkhorn_iters > 0) << "salad.sinkhorn_iters must be positive";
  GTH_USER_CHECK(feat_dim > 0) << "feat_dim must be positive";
}

// ---------------------------------------------------------------------------------------------
// Weights

MegalocModel MegalocModel::Load(const std::string& weights_path, const std::string& config_path) {
  auto source = OpenSafetensorsSource(weights_path);
  return Load(*source,
              config_path.empty() ? MegalocConfig() : MegalocConfig::FromJsonFile(config_path));
}

MegalocModel MegalocModel::Load(const WeightSource& source, MegalocConfig config) {
  MegalocModel m;
  const std::string& label = source.label();
  Shape shape;
  m.backbone_prefix_ =
      source.Find("backbone.model.cls_token", &shape) ? "backbone.model." : "backbone.";
  const std::string bp = m.backbone_prefix_;
  const std::string sp = "aggregator.agg.";
  MegalocConfig::Backbone& b = config.backbone;
  MegalocConfig::Salad& a = config.salad;
  if (!source.synthetic()) {
    // Widths from the tensor shapes; what the config file declared must agree.
    const MegalocConfig d = config;
    const WeightShapes w(source, d.declared);
    GTH_USER_CHECK(w.Has(bp + "cls_token"))
        << label << ": no tensor 'backbone.cls_token' or 'backbone.model.cls_token' (not a MegaLoc checkpoint?)";
    b.embed_dim = w.Dim(bp + "cls_token", 3, 2);
    b.patch_size = w.Dim(bp + "patch_embed.proj.weight", 4, 2);
    b.depth = w.CountBlocks(bp + "blocks.");
    b.mlp_hidden = w.Dim(bp + "blocks.0.mlp.fc1.weight", 2, 0);
    b.img_size = w.PosEmbedGrid(bp + "pos_embed") * b.patch_size;
    a.mlp_dim = w.Dim(sp + "score.0.weight", 4, 0);
    a.num_clusters = w.Dim(sp + "score.3.weight", 4, 0);
    a.cluster_dim = w.Dim(sp + "cluster_features.3.weight", 4, 0);
    a.token_dim = w.Dim(sp + "token_features.2.weight", 2, 0);
    config.feat_dim = w.Dim("aggregator.linear.weight", 2, 0);
    w.Agree("backbone.embed_dim", d.backbone.embed_dim, b.embed_dim);
    w.Agree("backbone.depth", d.backbone.depth, b.depth);
    w.Agree("backbone.mlp_ratio", d.backbone.mlp_hidden, b.mlp_hidden);
    w.Agree("backbone.patch_size", d.backbone.patch_size, b.patch_size);
    w.Agree("backbone.img_size", d.backbone.img_size, b.img_size);
    w.Agree("salad.num_clusters", d.salad.num_clusters, a.num_clusters);
    w.Agree("salad.cluster_dim", d.salad.cluster_dim, a.cluster_dim);
    w.Agree("salad.token_dim", d.salad.token_dim, a.token_dim);
    w.Agree("salad.mlp_dim", d.salad.mlp_dim, a.mlp_dim);
    w.Agree("feat_dim", d.feat_dim, config.feat_dim);
  }
  CheckConfig(config, label);
  m.config_ = config;

  WeightBinder binder(source);
  DinoShape ds;
  ds.dim = b.embed_dim;
  ds.mlp_hidden = b.mlp_hidden;
  ds.depth = b.depth;
  ds.num_heads = b.num_heads;
  ds.num_register_tokens = 0;  // MegaLoc's DINOv2 has none
  ds.patch_size = b.patch_size;
  ds.grid = b.img_size / b.patch_size;
  m.backbone_ = BindDino(&binder, bp, ds);

  SaladWeights& w = m.salad_;
  const int64_t c = b.embed_dim, mlp = a.mlp_dim;
  w.cluster1_w = AsLinear(binder.Require(sp + "cluster_features.0.weight", {mlp, c, 1, 1}));
  w.cluster1_b = binder.Require(sp + "cluster_features.0.bias", {mlp});
  w.cluster2_w =
      AsLinear(binder.Require(sp + "cluster_features.3.weight", {a.cluster_dim, mlp, 1, 1}));
  w.cluster2_b = binder.Require(sp + "cluster_features.3.bias", {a.cluster_dim});
  w.score1_w = AsLinear(binder.Require(sp + "score.0.weight", {mlp, c, 1, 1}));
  w.score1_b = binder.Require(sp + "score.0.bias", {mlp});
  w.score2_w = AsLinear(binder.Require(sp + "score.3.weight", {a.num_clusters, mlp, 1, 1}));
  w.score2_b = binder.Require(sp + "score.3.bias", {a.num_clusters});
  w.token1_w = binder.Require(sp + "token_features.0.weight", {mlp, c});
  w.token1_b = binder.Require(sp + "token_features.0.bias", {mlp});
  w.token2_w = binder.Require(sp + "token_features.2.weight", {a.token_dim, mlp});
  w.token2_b = binder.Require(sp + "token_features.2.bias", {a.token_dim});
  const Tensor dust = binder.Require(sp + "dust_bin", {});
  if (dust.numel() == 1) w.dust_bin = dust[0];
  w.linear_w = binder.Require("aggregator.linear.weight", {config.feat_dim, config.salad_dim()});
  w.linear_b = binder.Require("aggregator.linear.bias", {config.feat_dim});
  binder.Finish();
  for (const std::string& name : binder.bound())
    m.parameter_count_ += source.Find(name, &shape) ? ShapeNumel(shape) : 0;
  if (source.synthetic()) m.parameter_count_ = binder.synthetic_numel();
  return m;
}

// ---------------------------------------------------------------------------------------------
// Forward pass

void MegalocInputSize(const MegalocConfig& config,
                      int64_t height,
                      int64_t width,
                      const std::string& label,
                      int64_t* run_height,
                      int64_t* run_width) {
  const int64_t p = config.backbone.patch_size, m = config.salad.num_clusters;
  GTH_USER_CHECK(height > 0 && width > 0)
      << label << ": empty image (" << width << "x" << height << ")";
  // ref: MegaLoc.forward: sizes that are not multiples of 14 are resized to round(side / 14) * 14.
  int64_t h = height, w = width;
  if (h % p != 0 || w % p != 0) {
    h = RoundHalfEven(static_cast<double>(height) / p) * p;
    w = RoundHalfEven(static_cast<double>(width) / p) * p;
  }
  const int64_t n = (h / p) * (w / p);
  // Sinkhorn's dustbin marginal is log(n - m): n == m gives -inf and NaNs, n < m a domain error.
  const int64_t min_side =
      static_cast<int64_t>(std::ceil(std::sqrt(static_cast<double>(m + 1)))) * p;
  GTH_USER_CHECK(n > m) << label << ": a " << width << "x" << height << " input runs at " << w
                        << "x" << h << ", " << w / p << "x" << h / p << " = " << n
                        << " patches, but MegaLoc needs more than " << m
                        << " patches (its cluster count); the smallest square input is " << min_side
                        << "x" << min_side;
  *run_height = h;
  *run_width = w;
}

Tensor SinkhornAssignment(
    const float* scores, int64_t m, int64_t n, float dust_bin, int iterations) {
  GTH_CHECK_GT(n, m);
  // ref: get_matching_probs / log_otp_solver, regularisation 1, in double.
  const int64_t rows = m + 1;
  std::vector<double> M(rows * n);
  for (int64_t k = 0; k < m; ++k)
    for (int64_t j = 0; j < n; ++j) M[k * n + j] = scores[k * n + j];
  for (int64_t j = 0; j < n; ++j) M[m * n + j] = dust_bin;
  const double norm = -std::log(static_cast<double>(n + m));
  std::vector<double> log_a(rows, norm), log_b(n, norm);
  log_a[m] += std::log(static_cast<double>(n - m));
  std::vector<double> u(rows, 0.0), v(n, 0.0), col_max(n), col_sum(n);
  for (int it = 0; it < iterations; ++it) {
    for (int64_t k = 0; k < rows; ++k) {
      const double* r = M.data() + k * n;
      double mx = -INFINITY;
      for (int64_t j = 0; j < n; ++j) mx = std::max(mx, r[j] + v[j]);
      double s = 0;
      for (int64_t j = 0; j < n; ++j) s += std::exp(r[j] + v[j] - mx);
      u[k] = log_a[k] - (mx + std::log(s));
    }
    std::fill(col_max.begin(), col_max.end(), -INFINITY);
    for (int64_t k = 0; k < rows; ++k)
      for (int64_t j = 0; j < n; ++j) col_max[j] = std::max(col_max[j], M[k * n + j] + u[k]);
    std::fill(col_sum.begin(), col_sum.end(), 0.0);
    for (int64_t k = 0; k < rows; ++k)
      for (int64_t j = 0; j < n; ++j) col_sum[j] += std::exp(M[k * n + j] + u[k] - col_max[j]);
    for (int64_t j = 0; j < n; ++j) v[j] = log_b[j] - (col_max[j] + std::log(col_sum[j]));
  }
  Tensor p = Tensor::Empty({m, n});
  for (int64_t k = 0; k < m; ++k)
    for (int64_t j = 0; j < n; ++j)
      p[k * n + j] = static_cast<float>(std::exp(M[k * n + j] + u[k] + v[j] - norm));
  return p;
}

Tensor SaladAggregate(const SaladWeights& w,
                      const MegalocConfig& config,
                      const float* patch_tokens,
                      int64_t n,
                      const float* cls_token) {
  const int64_t c = config.backbone.embed_dim, m = config.salad.num_clusters,
                l = config.salad.cluster_dim;
  const int64_t g = config.salad.token_dim;
  const Tensor x = Tensor::View(const_cast<float*>(patch_tokens), {n, c}, nullptr);
  const Tensor cls = Tensor::View(const_cast<float*>(cls_token), {1, c}, nullptr);
  // ref: FeatureAggregator.forward (dropout is inactive at inference).
  const Tensor f = Mlp2(x, w.cluster1_w, w.cluster1_b, w.cluster2_w, w.cluster2_b);  // [n, l]
  const Tensor s =
      nn::Transpose2d(Mlp2(x, w.score1_w, w.score1_b, w.score2_w, w.score2_b));  // [m, n]
  const Tensor t = Mlp2(cls, w.token1_w, w.token1_b, w.token2_w, w.token2_b);    // [1, g]
  const Tensor p = SinkhornAssignment(s.data(), m, n, w.dust_bin, config.salad.sinkhorn_iters);
  Tensor out = Tensor::Empty({g + m * l});
  std::memcpy(out.data(), t.data(), sizeof(float) * g);
  L2Normalize(out.data(), g, 1);
  // V[c, k] = sum_j f[j, c] P[k, j], stored at g + c * m + k (channel-major flatten).
  float* v = out.data() + g;
  nn::Gemm(true, true, l, m, n, 1.0f, f.data(), l, p.data(), n, 0.0f, v, m);
  for (int64_t k = 0; k < m; ++k) L2Normalize(v + k, l, m);  // each cluster over its channels
  L2Normalize(out.data(), g + m * l, 1);
  return out;
}

MegalocOutputs RunMegaloc(const MegalocModel& model,
                          const Tensor& normalized_images,
                          const MegalocRunOptions& options) {
  const MegalocConfig& c = model.config();
  const Tensor& images = normalized_images;
  GTH_USER_CHECK(images.ndim() == 4 && images.dim(1) == 3)
      << options.label << ": images have shape " << ShapeToString(images.shape())
      << ", expected [S, 3, H, W]";
  const int64_t s = images.dim(0), h = images.dim(2), w = images.dim(3);
  MegalocOutputs out;
  MegalocInputSize(c, h, w, options.label, &out.run_height, &out.run_width);
  const int64_t rh = out.run_height, rw = out.run_width, ps = c.backbone.patch_size;
  const int64_t np = (rh / ps) * (rw / ps), dim = c.backbone.embed_dim;
  if (rh != h || rw != w)
    GTH_LOG(kDebug) << options.label << ": resizing " << w << "x" << h << " to " << rw << "x" << rh
                    << " (MegaLoc's multiple-of-" << ps << " rule)";
  DinoRunSpec spec;
  spec.num_heads = c.backbone.num_heads;
  spec.eps = c.backbone.eps;
  // The input is already normalised: identity normalisation ((x - 0) / 1 is exact).
  for (int ch = 0; ch < 3; ++ch) spec.mean[ch] = 0.0f, spec.std[ch] = 1.0f;
  spec.interpolate_offset = c.backbone.interpolate_offset;
  spec.interpolate_antialias = c.backbone.interpolate_antialias;
  if (options.keep_backbone) {
    out.patch_features = Tensor::Empty({s, dim, rh / ps, rw / ps});
    out.cls_token = Tensor::Empty({s, dim});
  }
  Tensor pooled = Tensor::Empty({s, c.salad_dim()});
  auto stage = [&](const char* name, const Timer& t, int64_t f0) {
    out.seconds[name] += t.Seconds();
    out.flops[name] += nn::FlopCount() - f0;
  };
  for (int64_t f = 0; f < s; ++f) {
    Timer timer;
    int64_t f0 = nn::FlopCount();
    Tensor x = images.Narrow0(f, f + 1);
    if (rh != h || rw != w) {
      // ref: torchvision resize(antialias=True) on the normalised tensor.
      x = nn::ResizeBilinearAntialias(x.Reshape({3, h, w}), static_cast<int>(rh),
                                      static_cast<int>(rw))
              .Reshape({1, 3, rh, rw});
      stage("resize", timer, f0);
      timer.Restart();
      f0 = nn::FlopCount();
    }
    Tensor cls;
    const Tensor tokens = RunDinoEncoder(model.backbone(), spec, x, &cls);  // [1, np, C], [1, C]
    stage("backbone", timer, f0);
    if (options.keep_backbone) {
      const Tensor t = nn::Transpose2d(tokens.Reshape({np, dim}));  // [C, np] = [C, h, w]
      std::memcpy(out.patch_features.data() + f * dim * np, t.data(), sizeof(float) * dim * np);
      std::memcpy(out.cls_token.data() + f * dim, cls.data(), sizeof(float) * dim);
    }
    timer.Restart();
    f0 = nn::FlopCount();
    const Tensor v = SaladAggregate(model.salad(), c, tokens.data(), np, cls.data());
    std::memcpy(pooled.data() + f * c.salad_dim(), v.data(), sizeof(float) * c.salad_dim());
    stage("salad", timer, f0);
    if (options.progress) options.progress(static_cast<int>(f + 1), static_cast<int>(s));
  }
  // ref: Aggregator: linear projection, then L2Norm.
  Timer timer;
  const int64_t f0 = nn::FlopCount();
  out.descriptor = nn::Linear(pooled, model.salad().linear_w, model.salad().linear_b);
  for (int64_t f = 0; f < s; ++f)
    L2Normalize(out.descriptor.data() + f * c.feat_dim, c.feat_dim, 1);
  stage("projection", timer, f0);
  return out;
}

Eigen::MatrixXf MegalocDescriptors(const MegalocModel& model, const Tensor& normalized_images) {
  const MegalocOutputs out = RunMegaloc(model, normalized_images);
  const int64_t s = out.descriptor.dim(0), d = out.descriptor.dim(1);
  return Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      out.descriptor.data(), s, d);
}

}  // namespace gth::models
