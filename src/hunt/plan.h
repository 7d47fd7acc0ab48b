// GoToHunt's per-layer plan for the global attention layers and the planner that turns it into
// attention layouts during a forward pass (docs/token_selection.md §3).
//
// Paper parameters: K anchors, stride sigma, l_local, l_sample (defaults 25, 3, 2, 9):
//   g < l_local            local   (own frame only, the global block's weights)
//   l_local <= g < l_sample strided (anchors' special tokens + patch rows/cols 0, s, 2s, ...)
//   g >= l_sample          full    (every token of the anchors)
// optionally strided again from l_late on. Queries are never reduced.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "hunt/frame_selection.h"
#include "hunt/probe.h"
#include "hunt/token_grid.h"
#include "nn/transformer.h"

namespace gth::hunt {

enum class LayerKind { kDense, kLocal, kStrided, kFull, kMeanPool };
const char* LayerKindName(LayerKind kind);

struct HuntOptions {
  // false: plain dense global attention everywhere (no selection).
  bool enabled = true;
  FrameSelectionOptions frames;
  int token_downsample = 1;  // sigma; 1 = keep every token of the anchors
  // Global layers that downsample (nullopt: every sparse layer, the official class default).
  std::optional<std::set<int>> token_ds_layers;
  // Keep the 5 special tokens of each anchor in strided layers (the official CLI default).
  bool ds_keep_register = true;
  std::set<int> local_layers;     // global_as_frame_layers
  std::set<int> meanpool_layers;  // global_as_meanpool_layers
  // If set, a sparse layer downsamples iff the official entropy probe gives >= this value
  // (overrides token_ds_layers).
  std::optional<double> ds_entropy_threshold;
  // Adaptive partition (appendix): FRAME while entropy >= tau1 (if given), then strided while
  // >= tau2, then full for the remaining layers.
  std::optional<double> adaptive_frame_threshold;  // tau1
  std::optional<double> adaptive_ds_threshold;     // tau2
  bool use_covisibility_mask = false;
  double covisibility_percentile = 50;

  static HuntOptions Dense();
  // The paper's parameterisation; l_late < 0 means no late strided layers.
  static HuntOptions Paper(int k = 25, int sigma = 3, int l_local = 2, int l_sample = 9, int l_late = -1,
                           int num_layers = 24);
  // A run of a runs JSON with the official field names (strategy, top_k, include_self,
  // include_first, token_downsample, token_ds_layers, ds_keep_register, global_as_frame_layers,
  // global_as_meanpool_layers, token_ds_entropy_threshold, adaptive_ds_threshold,
  // adaptive_frame_threshold, use_covisibility, covisibility_percentile, seed). "selector": null
  // or no strategy means dense. Omitted fields take the official CLI's defaults (top_k 10,
  // include_self true, ds_keep_register true, token_downsample 1; docs/token_selection.md §4), not
  // the paper's. Unknown fields are an error naming them.
  static HuntOptions FromRunJson(const nlohmann::json& run, const std::string& where);
  // Throws gth::Error naming the bad option.
  void Check(int num_layers) const;
  // The static kind of each global layer (adaptive and entropy-driven layers are decided online
  // and reported as their starting kind).
  std::vector<LayerKind> LayerKinds(int num_layers) const;
  nlohmann::json ToJson() const;
};

// Per-frame token indices (within a frame of `grid`) kept by a strided layer.
std::vector<int64_t> StridedTokens(const TokenGrid& grid, int sigma, bool keep_special);

// K/V restricted to the neighbours' tokens (`kept` per frame; empty = all P). Shared neighbours
// give one query group; per-row neighbours one group per run of identical rows, over one K/V
// array holding each needed frame once (no copy per query frame).
nn::AttentionLayout SparseLayout(const TokenGrid& grid, const FrameNeighbors& neighbors,
                                 const std::vector<int64_t>& kept);

// What frame streaming needs from a plan (models/vggt_stream.h): one anchor set shared by every
// query frame, and every global layer's kind fixed before the pass: local (own frame), strided
// or full (the anchors' kept tokens).
struct StreamPlan {
  std::vector<int> anchors;              // ascending; frame 0 first
  std::vector<LayerKind> kinds;          // per global layer: kLocal, kStrided or kFull
  std::vector<int64_t> strided_tokens;   // the per-frame tokens a strided layer keeps
};

// The stream plan of `options` for the frames of `grid` with this similarity, or nullopt when
// the plan has no single shared anchor set or decides layers online: dense attention, one frame,
// include_self (the query frame joins its own anchors), per-layer strategies, adaptive or
// entropy-driven layers, mean-pooled layers (they pool over every frame), a covisibility mask
// that gives frames different anchors.
std::optional<StreamPlan> MakeStreamPlan(const HuntOptions& options, const Eigen::MatrixXf& similarity,
                                         int num_layers, const TokenGrid& grid);

// Rows of global layer `layer`'s anchor cache: the anchors' kept tokens (0 for a local layer).
int64_t AnchorCacheRows(const StreamPlan& plan, int layer, int64_t tokens_per_frame);
// How the cache holds keys and values: float32 rows [rows, 2 * dim] (packed_heads == 0: the
// AttentionLayout::external_kv form), or bf16 panels packed for the bf16 attention kernel with
// that many heads (nn::PackedKv: [rows padded to its tile, dim] floats' worth, half the bytes).
// The packed form is --bf16's where the kernel runs (AnchorCachePackedHeads).
int AnchorCachePackedHeads(bool bf16, int heads, int64_t dim);
// Every global layer's cache with its final shape (empty for local layers), to receive another
// process's; and its size in bytes.
std::vector<Tensor> AllocateAnchorCache(const StreamPlan& plan, int64_t tokens_per_frame, int64_t dim,
                                        int packed_heads);
int64_t AnchorCacheBytes(const StreamPlan& plan, int64_t tokens_per_frame, int64_t dim, int packed_heads);
// The frame pass's batches: the frames of [0, frames) that are not anchors, ascending, `batch`
// at a time (<= 0: all in one).
std::vector<std::vector<int>> FrameBatches(const StreamPlan& plan, int frames, int batch);
// Global layer `layer` of a streamed batch on `grid`: its own frame (local layers), or the
// anchors' kept tokens, computed from the batch itself and captured into `*cache` (capture: the
// batch is the anchors) or read from it (the frame pass).
nn::AttentionLayout StreamLayout(const StreamPlan& plan, int layer, const TokenGrid& grid, bool capture, Tensor* cache,
                                 int packed_heads);

// The appendix's entropy-threshold partition as a one-way state machine over global layers:
// FRAME (local) while entropy >= tau1 (skipped without tau1), then DS (strided) while entropy >=
// tau2, then FULL for every remaining layer. The layer that leaves a state is evaluated in the next.
class AdaptivePartition {
 public:
  AdaptivePartition(std::optional<double> tau1, double tau2)
      : tau1_(tau1), tau2_(tau2), state_(tau1 ? LayerKind::kLocal : LayerKind::kStrided) {}
  LayerKind Next(double entropy_ratio);

 private:
  std::optional<double> tau1_;
  double tau2_;
  LayerKind state_;
};

struct LayerDecision {
  LayerKind kind = LayerKind::kDense;
  double entropy_ratio = -1;  // official probe, when it ran
  int64_t keys_per_query = 0;  // mean over query tokens
  AttentionStats stats;        // when diagnostics are on
  bool has_stats = false;
};

// Plans every global layer of one forward pass. Use Callback() as the model's global-attention
// function.
// With a single frame every layer is dense, as in the official models (no selection at S = 1).
class GlobalAttentionPlanner {
 public:
  // similarity: S x S cosine matrix (unused when selection is off or per-layer).
  GlobalAttentionPlanner(HuntOptions options, Eigen::MatrixXf similarity, int num_layers,
                         nn::BlockConfig block_config);
  nn::AttentionLayout Plan(int layer, const TokenGrid& grid, const Tensor& hidden, const nn::BlockWeights& w,
                           const nn::Rope2d& rope, const int32_t* pos);
  void EnableDiagnostics(const DiagnosticsOptions& o) { diagnostics_ = o; }
  // Sets (or replaces) the similarity matrix before the first sparse layer, e.g. from descriptors
  // computed during the forward pass.
  void SetSimilarity(Eigen::MatrixXf similarity);

  // Anchors of the static strategies (per-layer strategies: those of the last sparse layer).
  const FrameNeighbors& neighbors() const { return neighbors_; }
  const Eigen::MatrixXf& similarity() const { return similarity_; }
  // Records a frame-streamed pass of `plan` on `grid` (anchors and layer kinds) as this planner's
  // own decisions, for reports.
  void RecordStream(const StreamPlan& plan, const TokenGrid& grid);
  const std::vector<LayerDecision>& decisions() const { return decisions_; }
  const HuntOptions& options() const { return options_; }

 private:
  FrameNeighbors PerLayerNeighbors(const TokenGrid& grid, const Tensor& hidden, const nn::BlockWeights& w,
                                   const nn::Rope2d& rope, const int32_t* pos) const;
  HuntOptions options_;
  Eigen::MatrixXf similarity_;
  CandidateMask mask_;
  nn::BlockConfig block_config_;
  std::vector<LayerKind> kinds_;
  FrameNeighbors neighbors_;
  std::vector<LayerDecision> decisions_;
  std::optional<DiagnosticsOptions> diagnostics_;
  std::optional<AdaptivePartition> adaptive_;
};

}  // namespace gth::hunt
