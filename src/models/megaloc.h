// MegaLoc (gmberton/MegaLoc) in our engine: place-recognition frame descriptors for GoToHunt's
// anchor selection. DINOv2 ViT-B/14 without registers -> SALAD aggregation (Sinkhorn optimal
// transport with a dustbin) -> linear projection -> L2 normalisation.
// Notes: docs/megaloc.md; ref: MegaLoc megaloc_model.py (DINOv2, FeatureAggregator,
// log_otp_solver, get_matching_probs, Aggregator, MegaLoc.forward).
//
// Input contract: [S, 3, H, W] float32 images that are ALREADY ImageNet-normalised (the model
// does not normalise; image::PreprocessMegaloc produces the official 322x322 input). The model's
// own size rule is applied: when H or W is not a multiple of 14 the batch is first resized to
// round(H/14)*14 x round(W/14)*14 (Python round, halves to even; antialiased bilinear, as
// torchvision's resize), and the patch count (h/14)*(w/14) must exceed the cluster count (64)
// because the Sinkhorn marginals take log(n - clusters); otherwise gth::Error.
//
// Output: one unit-L2 descriptor per image, [S, feat_dim] (8448 for the real model); rank frames
// by dot product.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>

#include "core/tensor.h"
#include "models/dino.h"
#include "models/weights.h"

namespace gth::models {

// Hyper-parameters; the defaults are the released MegaLoc's (fixtures/megaloc_full.json). Widths
// and depths are read from the weights (ResolveFromWeights); values a config file states
// explicitly must agree with them.
struct MegalocConfig {
  struct Backbone {
    int embed_dim = 768;
    int depth = 12;
    int num_heads = 12;  // not visible in the weights
    int mlp_hidden = 3072;
    int patch_size = 14;
    int img_size = 518;  // sizes the learned position-embedding grid (img_size / patch_size)^2
    float eps = 1e-6f;
    // DINOv2's interpolate_pos_encoding settings (the original non-register models').
    double interpolate_offset = 0.1;
    bool interpolate_antialias = false;
  } backbone;
  struct Salad {
    int num_clusters = 64;  // m
    int cluster_dim = 256;  // l
    int token_dim = 256;    // g
    int mlp_dim = 512;
    int sinkhorn_iters = 3;
  } salad;
  int feat_dim = 8448;  // output of aggregator.linear

  // Parses a file shaped like fixtures/megaloc_{tiny,full}.json; throws gth::Error naming it.
  static MegalocConfig FromJsonFile(const std::string& path);
  static MegalocConfig FromJsonText(const std::string& text, const std::string& label);
  // Throws gth::Error naming the offending value.
  void Check() const;
  // Length of the SALAD output before the projection: g + m * l (16640).
  int salad_dim() const { return salad.token_dim + salad.num_clusters * salad.cluster_dim; }
  // Keys the config file set explicitly ("backbone.depth", "feat_dim", ...).
  std::set<std::string> declared;
};

// SALAD weights; 1x1 convolutions are stored as [out, in] linear weights.
struct SaladWeights {
  Tensor cluster1_w, cluster1_b, cluster2_w, cluster2_b;  // cluster_features.0 / .3
  Tensor score1_w, score1_b, score2_w, score2_b;          // score.0 / .3
  Tensor token1_w, token1_b, token2_w, token2_b;          // token_features.0 / .2
  float dust_bin = 1.0f;
  Tensor linear_w, linear_b;  // aggregator.linear: [feat_dim, salad_dim]
};

class MegalocModel {
 public:
  // Binds MegaLoc's 189 tensors. Accepts the current hub layout (`backbone.*`, as in
  // model.safetensors) and the legacy one (`backbone.model.*`, with an unused
  // `backbone.model.mask_token`). Throws gth::Error naming the file and every mismatch.
  static MegalocModel Load(const WeightSource& source, MegalocConfig config = MegalocConfig());
  // Opens a .safetensors checkpoint; `config_path` (may be empty) is a JSON config.
  static MegalocModel Load(const std::string& weights_path, const std::string& config_path = "");

  const MegalocConfig& config() const { return config_; }
  const DinoWeights& backbone() const { return backbone_; }
  const SaladWeights& salad() const { return salad_; }
  // "backbone." or "backbone.model." (legacy).
  const std::string& backbone_prefix() const { return backbone_prefix_; }
  int64_t parameter_count() const { return parameter_count_; }

 private:
  MegalocConfig config_;
  DinoWeights backbone_;
  SaladWeights salad_;
  std::string backbone_prefix_;
  int64_t parameter_count_ = 0;
};

// MegaLoc's input-size rule for an H x W input: the size the backbone runs at (multiples of the
// patch size, Python-rounded). Throws gth::Error, naming `label`, when the patch grid has no more
// patches than clusters.
void MegalocInputSize(const MegalocConfig& config,
                      int64_t height,
                      int64_t width,
                      const std::string& label,
                      int64_t* run_height,
                      int64_t* run_width);

struct MegalocRunOptions {
  // Also return the backbone outputs (patch features and CLS token).
  bool keep_backbone = false;
  // Called after each image: (images done, total).
  std::function<void(int, int)> progress;
  // Names the input in error messages.
  std::string label = "MegaLoc input";
};

struct MegalocOutputs {
  Tensor descriptor;      // [S, feat_dim], unit L2 rows
  Tensor patch_features;  // [S, C, h, w] backbone output after its final norm (keep_backbone)
  Tensor cls_token;       // [S, C] (keep_backbone)
  int64_t run_height = 0, run_width = 0;  // the input size after the multiple-of-14 rule
  std::map<std::string, double> seconds;  // "resize", "backbone", "salad", "projection"
  std::map<std::string, int64_t> flops;
};

// One forward pass on ImageNet-normalised images [S, 3, H, W].
MegalocOutputs RunMegaloc(const MegalocModel& model,
                          const Tensor& normalized_images,
                          const MegalocRunOptions& options = MegalocRunOptions());

// The descriptors alone as an S x feat_dim matrix (unit rows): what anchor selection consumes
// (similarity = D D^T, e.g. sfm::CosineSimilarity).
Eigen::MatrixXf MegalocDescriptors(const MegalocModel& model, const Tensor& normalized_images);

// Pieces exposed for tests.
// SALAD on one image: patch tokens [n, C] (row-major locations) and the CLS token [C] ->
// normalised SALAD vector [salad_dim] (global token part first, then channel-major clusters).
Tensor SaladAggregate(const SaladWeights& w,
                      const MegalocConfig& config,
                      const float* patch_tokens,
                      int64_t n,
                      const float* cls_token);
// The log-domain Sinkhorn transport of SALAD: scores [m, n] (row-major) and the dustbin score ->
// P [m, n] = the transport plan with the dustbin row dropped (each column of the full plan sums to
// one). Requires n > m.
Tensor SinkhornAssignment(
    const float* scores, int64_t m, int64_t n, float dust_bin, int iterations);

}  // namespace gth::models
