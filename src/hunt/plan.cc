#include "hunt/plan.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/check.h"
#include "core/log.h"
#include "nn/gemm.h"
#include "nn/ops.h"

namespace gth::hunt {

const char* LayerKindName(LayerKind kind) {
  switch (kind) {
    case LayerKind::kDense: return "dense";
    case LayerKind::kLocal: return "local";
    case LayerKind::kStrided: return "strided";
    case LayerKind::kFull: return "full";
    case LayerKind::kMeanPool: return "meanpool";
  }
  return "?";
}

HuntOptions HuntOptions::Dense() {
  HuntOptions o;
  o.enabled = false;
  return o;
}

HuntOptions HuntOptions::Paper(int k, int sigma, int l_local, int l_sample, int l_late, int num_layers) {
  HuntOptions o;
  o.frames.strategy = FrameStrategy::kDiverse;
  o.frames.top_k = k;
  o.frames.include_self = false;
  o.token_downsample = sigma;
  o.ds_keep_register = true;
  for (int g = 0; g < l_local; ++g) o.local_layers.insert(g);
  std::set<int> ds;
  for (int g = l_local; g < l_sample; ++g) ds.insert(g);
  if (l_late >= 0)
    for (int g = l_late; g < num_layers; ++g) ds.insert(g);
  o.token_ds_layers = ds;
  GTH_USER_CHECK(l_local >= 0 && l_local <= l_sample && l_sample <= num_layers)
      << "need 0 <= l_local (" << l_local << ") <= l_sample (" << l_sample << ") <= " << num_layers;
  GTH_USER_CHECK(l_late < 0 || (l_late >= l_sample && l_late <= num_layers))
      << "l_late (" << l_late << ") must lie in [l_sample, " << num_layers << "]";
  o.Check(num_layers);
  return o;
}

HuntOptions HuntOptions::FromRunJson(const nlohmann::json& run, const std::string& where) {
  if (run.is_null()) return Dense();  // "dense": null in the Pi3 runs file
  GTH_USER_CHECK(run.is_object()) << where << ": a run must be a JSON object or null";
  HuntOptions o;
  // Fields a run omits take the official command line's defaults (omni_evaluation_code.py):
  // --frame_topk 10, --frame_include_self on, ds_keep_register on, token_downsample 1.
  o.frames.top_k = 10;
  o.frames.include_self = true;
  if ((run.contains("selector") && run["selector"].is_null()) || !run.contains("strategy") ||
      run["strategy"].is_null()) {
    for (auto it = run.begin(); it != run.end(); ++it)
      GTH_USER_CHECK(it.key() == "selector" || it.key() == "strategy")
          << where << ": '" << it.key() << "' given for a dense run (no strategy)";
    return Dense();
  }
  auto layers = [&](const nlohmann::json& v, const char* key) {
    std::set<int> out;
    if (v.is_null()) return out;
    GTH_USER_CHECK(v.is_array()) << where << ": " << key << " must be a list of layer indices";
    for (const auto& e : v) {
      GTH_USER_CHECK(e.is_number_integer()) << where << ": " << key << " must hold integers";
      out.insert(e.get<int>());
    }
    return out;
  };
  for (auto it = run.begin(); it != run.end(); ++it) {
    const std::string& k = it.key();
    const nlohmann::json& v = it.value();
    try {
      if (k == "strategy") o.frames.strategy = ParseFrameStrategy(v.get<std::string>());
      else if (k == "top_k") o.frames.top_k = v.get<int>();
      else if (k == "include_self") o.frames.include_self = v.get<bool>();
      else if (k == "include_first") o.frames.include_first = v.get<bool>();
      else if (k == "seed") o.frames.seed = v.get<uint64_t>();
      else if (k == "token_downsample") o.token_downsample = v.get<int>();
      else if (k == "token_ds_layers") { if (!v.is_null()) o.token_ds_layers = layers(v, "token_ds_layers"); }
      else if (k == "ds_keep_register") o.ds_keep_register = v.get<bool>();
      else if (k == "global_as_frame_layers") o.local_layers = layers(v, "global_as_frame_layers");
      else if (k == "global_as_meanpool_layers") o.meanpool_layers = layers(v, "global_as_meanpool_layers");
      else if (k == "token_ds_entropy_threshold") { if (!v.is_null()) o.ds_entropy_threshold = v.get<double>(); }
      else if (k == "adaptive_ds_threshold") { if (!v.is_null()) o.adaptive_ds_threshold = v.get<double>(); }
      else if (k == "adaptive_frame_threshold") { if (!v.is_null()) o.adaptive_frame_threshold = v.get<double>(); }
      else if (k == "use_covisibility") o.use_covisibility_mask = v.get<bool>();
      else if (k == "covisibility_percentile") o.covisibility_percentile = v.get<double>();
      else if (k == "token_keep_rate") {
        GTH_USER_CHECK(v.get<double>() == 1.0) << where << ": token_keep_rate < 1 (learned-free token pruning) is not supported";
      } else if (k == "batched_sdpa" || k == "token_selection_method") {
        // Execution details with no effect on the result here (one fused path).
      } else {
        GTH_FAIL() << where << ": unknown run field '" << k << "'";
      }
    } catch (const nlohmann::json::exception&) {
      GTH_FAIL() << where << ": field '" << k << "' has the wrong type";
    }
  }
  return o;
}

void HuntOptions::Check(int num_layers) const {
  if (!enabled) return;
  GTH_USER_CHECK(frames.top_k >= 1) << "K (top_k) must be at least 1, got " << frames.top_k;
  GTH_USER_CHECK(token_downsample >= 1) << "sigma (token_downsample) must be at least 1, got " << token_downsample;
  auto in_range = [&](const std::set<int>& s, const char* what) {
    for (int g : s)
      GTH_USER_CHECK(g >= 0 && g < num_layers) << what << ": layer " << g << " outside 0.." << num_layers - 1;
  };
  in_range(local_layers, "local layers (global_as_frame_layers)");
  in_range(meanpool_layers, "mean-pool layers (global_as_meanpool_layers)");
  if (token_ds_layers) in_range(*token_ds_layers, "strided layers (token_ds_layers)");
  for (const auto* t : {&ds_entropy_threshold, &adaptive_ds_threshold, &adaptive_frame_threshold})
    if (*t) GTH_USER_CHECK(**t >= 0 && **t <= 1) << "entropy thresholds are ratios in [0, 1], got " << **t;
  GTH_USER_CHECK(!adaptive_frame_threshold || adaptive_ds_threshold)
      << "adaptive_frame_threshold (tau1) needs adaptive_ds_threshold (tau2)";
  GTH_USER_CHECK(covisibility_percentile >= 0 && covisibility_percentile <= 100)
      << "covisibility percentile must be in [0, 100]";
}

std::vector<LayerKind> HuntOptions::LayerKinds(int num_layers) const {
  std::vector<LayerKind> kinds(num_layers, LayerKind::kDense);
  if (!enabled) return kinds;
  for (int g = 0; g < num_layers; ++g) {
    if (adaptive_ds_threshold) {
      kinds[g] = adaptive_frame_threshold ? LayerKind::kLocal : LayerKind::kStrided;
    } else if (meanpool_layers.count(g)) {
      kinds[g] = LayerKind::kMeanPool;
    } else if (local_layers.count(g)) {
      kinds[g] = LayerKind::kLocal;
    } else {
      const bool ds = token_downsample > 1 && (!token_ds_layers || token_ds_layers->count(g));
      kinds[g] = ds ? LayerKind::kStrided : LayerKind::kFull;
    }
  }
  return kinds;
}

nlohmann::json HuntOptions::ToJson() const {
  nlohmann::json j;
  if (!enabled) {
    j["strategy"] = nullptr;
    return j;
  }
  j["strategy"] = FrameStrategyName(frames.strategy);
  j["top_k"] = frames.top_k;
  j["include_self"] = frames.include_self;
  j["include_first"] = frames.include_first;
  j["token_downsample"] = token_downsample;
  j["token_ds_layers"] = token_ds_layers ? nlohmann::json(*token_ds_layers) : nlohmann::json(nullptr);
  j["ds_keep_register"] = ds_keep_register;
  j["global_as_frame_layers"] = local_layers;
  j["global_as_meanpool_layers"] = meanpool_layers;
  auto opt = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
  j["token_ds_entropy_threshold"] = opt(ds_entropy_threshold);
  j["adaptive_frame_threshold"] = opt(adaptive_frame_threshold);
  j["adaptive_ds_threshold"] = opt(adaptive_ds_threshold);
  j["use_covisibility"] = use_covisibility_mask;
  if (use_covisibility_mask) j["covisibility_percentile"] = covisibility_percentile;
  if (frames.strategy == FrameStrategy::kRandom) j["seed"] = frames.seed;
  return j;
}

std::vector<int64_t> StridedTokens(const TokenGrid& grid, int sigma, bool keep_special) {
  std::vector<int64_t> kept;
  const int64_t psi = keep_special ? grid.patch_start : 0;
  for (int64_t i = 0; i < psi; ++i) kept.push_back(i);
  // Plain slicing of the patch grid from (0, 0); without keep_special the official code applies
  // the same formula to the raw per-frame index (a quirk kept for parity).
  for (int64_t r = 0; r < grid.patch_h; r += sigma)
    for (int64_t c = 0; c < grid.patch_w; c += sigma) kept.push_back(psi + r * grid.patch_w + c);
  return kept;
}

nn::AttentionLayout SparseLayout(const TokenGrid& grid, const FrameNeighbors& neighbors,
                                 const std::vector<int64_t>& kept_in) {
  const int64_t p = grid.tokens_per_frame(), s = grid.frames;
  GTH_CHECK_EQ(static_cast<int64_t>(neighbors.size()), s);
  std::vector<int64_t> kept = kept_in;
  if (kept.empty())
    for (int64_t t = 0; t < p; ++t) kept.push_back(t);
  const int64_t per_frame = static_cast<int64_t>(kept.size());
  nn::AttentionLayout layout;
  // Every frame some query attends to, once, in ascending order.
  std::vector<bool> used(s, false);
  for (const auto& row : neighbors)
    for (int f : row) {
      GTH_CHECK(f >= 0 && f < s) << "neighbour frame " << f;
      used[f] = true;
    }
  std::vector<int64_t> offset(s, -1);
  for (int64_t f = 0; f < s; ++f) {
    if (!used[f]) continue;
    offset[f] = static_cast<int64_t>(layout.kv_tokens.size());
    for (int64_t t : kept) layout.kv_tokens.push_back(f * p + t);
  }
  auto ranges = [&](const std::vector<int>& row) {
    std::vector<nn::KeyRange> keys;
    for (int f : row) {
      if (!keys.empty() && keys.back().begin + keys.back().count == offset[f]) keys.back().count += per_frame;
      else keys.push_back({offset[f], per_frame});
    }
    return keys;
  };
  // One group per run of query frames with identical rows (one group when shared).
  for (int64_t f0 = 0; f0 < s;) {
    int64_t f1 = f0 + 1;
    while (f1 < s && neighbors[f1] == neighbors[f0]) ++f1;
    layout.groups.push_back({f0 * p, f1 * p, ranges(neighbors[f0])});
    f0 = f1;
  }
  return layout;
}

namespace {

bool AttendsToAnchors(LayerKind kind) {
  GTH_CHECK(kind == LayerKind::kLocal || kind == LayerKind::kStrided || kind == LayerKind::kFull)
      << "a stream plan has local, strided and full layers only, not " << LayerKindName(kind);
  return kind != LayerKind::kLocal;
}

}  // namespace

int64_t AnchorCacheRows(const StreamPlan& plan, int layer, int64_t tokens_per_frame) {
  const LayerKind kind = plan.kinds.at(layer);
  if (!AttendsToAnchors(kind)) return 0;
  const int64_t kept = kind == LayerKind::kStrided ? static_cast<int64_t>(plan.strided_tokens.size()) : tokens_per_frame;
  return static_cast<int64_t>(plan.anchors.size()) * kept;
}

int AnchorCachePackedHeads(bool bf16, int heads, int64_t dim) {
  return bf16 && dim % heads == 0 && nn::Bf16AttentionRuns(static_cast<int>(dim / heads)) ? heads : 0;
}

namespace {

// One layer's cache tensor for `rows` anchor tokens.
Shape CacheShape(int64_t rows, int64_t dim, int packed_heads) {
  if (packed_heads == 0) return {rows, 2 * dim};
  const int64_t floats = nn::PackedKvFloats(rows, packed_heads, static_cast<int>(dim / packed_heads));
  return {floats / dim, dim};
}

}  // namespace

std::vector<Tensor> AllocateAnchorCache(const StreamPlan& plan, int64_t tokens_per_frame, int64_t dim,
                                        int packed_heads) {
  std::vector<Tensor> cache(plan.kinds.size());
  for (int layer = 0; layer < static_cast<int>(plan.kinds.size()); ++layer) {
    const int64_t rows = AnchorCacheRows(plan, layer, tokens_per_frame);
    if (rows > 0) cache[layer] = Tensor::Empty(CacheShape(rows, dim, packed_heads));
  }
  return cache;
}

int64_t AnchorCacheBytes(const StreamPlan& plan, int64_t tokens_per_frame, int64_t dim, int packed_heads) {
  int64_t bytes = 0;
  for (int layer = 0; layer < static_cast<int>(plan.kinds.size()); ++layer) {
    const int64_t rows = AnchorCacheRows(plan, layer, tokens_per_frame);
    if (rows == 0) continue;
    const Shape shape = CacheShape(rows, dim, packed_heads);
    bytes += shape[0] * shape[1] * static_cast<int64_t>(sizeof(float));
  }
  return bytes;
}

std::vector<std::vector<int>> FrameBatches(const StreamPlan& plan, int frames, int batch) {
  std::vector<int> rest;
  for (int f = 0; f < frames; ++f)
    if (!std::binary_search(plan.anchors.begin(), plan.anchors.end(), f)) rest.push_back(f);
  const size_t n = batch > 0 ? static_cast<size_t>(batch) : std::max<size_t>(1, rest.size());
  std::vector<std::vector<int>> out;
  for (size_t b0 = 0; b0 < rest.size(); b0 += n)
    out.emplace_back(rest.begin() + b0, rest.begin() + std::min(rest.size(), b0 + n));
  return out;
}

nn::AttentionLayout StreamLayout(const StreamPlan& plan, int layer, const TokenGrid& g, bool capture, Tensor* cache,
                                 int packed_heads) {
  const LayerKind kind = plan.kinds.at(layer);
  if (!AttendsToAnchors(kind)) return nn::AttentionLayout::Local(g.num_tokens(), g.tokens_per_frame());
  nn::AttentionLayout layout;
  if (capture) {
    std::vector<int> all(g.frames);
    for (int i = 0; i < static_cast<int>(g.frames); ++i) all[i] = i;
    layout = SparseLayout(g, FrameNeighbors(g.frames, all),
                          kind == LayerKind::kStrided ? plan.strided_tokens : std::vector<int64_t>());
    layout.capture_kv = cache;
  } else {
    GTH_CHECK(cache->numel() > 0) << "global layer " << layer << ": no anchor keys cached";
    const int64_t rows = AnchorCacheRows(plan, layer, g.tokens_per_frame());
    GTH_CHECK(cache->shape() == CacheShape(rows, cache->dim(1) / (packed_heads ? 1 : 2), packed_heads))
        << "global layer " << layer << ": anchor cache of shape " << ShapeToString(cache->shape());
    layout.external_kv = cache;
    layout.groups.push_back({0, g.num_tokens(), {{0, rows}}});
  }
  layout.kv_packed = packed_heads > 0;
  return layout;
}

std::optional<StreamPlan> MakeStreamPlan(const HuntOptions& o, const Eigen::MatrixXf& similarity, int num_layers,
                                         const TokenGrid& grid) {
  if (!o.enabled || grid.frames < 2 || o.frames.include_self || IsPerLayer(o.frames.strategy) ||
      o.adaptive_ds_threshold || o.adaptive_frame_threshold || o.ds_entropy_threshold || !o.meanpool_layers.empty())
    return std::nullopt;
  if (similarity.rows() != grid.frames || similarity.cols() != grid.frames) return std::nullopt;
  const CandidateMask mask = o.use_covisibility_mask ? CovisibilityMask(similarity, o.covisibility_percentile)
                                                     : CandidateMask();
  const FrameNeighbors neighbors = SelectFrames(o.frames, similarity, mask);
  if (!IsShared(neighbors) || neighbors.empty() || neighbors[0].empty() || neighbors[0][0] != 0) return std::nullopt;
  StreamPlan plan;
  plan.anchors = neighbors[0];
  plan.kinds = o.LayerKinds(num_layers);
  for (LayerKind kind : plan.kinds)
    if (kind != LayerKind::kLocal && kind != LayerKind::kStrided && kind != LayerKind::kFull) return std::nullopt;
  plan.strided_tokens = StridedTokens(grid, o.token_downsample, o.ds_keep_register);
  return plan;
}

GlobalAttentionPlanner::GlobalAttentionPlanner(HuntOptions options, Eigen::MatrixXf similarity, int num_layers,
                                               nn::BlockConfig block_config)
    : options_(std::move(options)), similarity_(std::move(similarity)), block_config_(block_config) {
  options_.Check(num_layers);
  kinds_ = options_.LayerKinds(num_layers);
  decisions_.resize(num_layers);
  if (options_.enabled && options_.adaptive_ds_threshold)
    adaptive_.emplace(options_.adaptive_frame_threshold, *options_.adaptive_ds_threshold);
}

void GlobalAttentionPlanner::SetSimilarity(Eigen::MatrixXf similarity) {
  similarity_ = std::move(similarity);
  neighbors_.clear();
  mask_.resize(0, 0);
}

void GlobalAttentionPlanner::RecordStream(const StreamPlan& plan, const TokenGrid& grid) {
  neighbors_.assign(grid.frames, plan.anchors);
  const int64_t k = static_cast<int64_t>(plan.anchors.size());
  for (size_t g = 0; g < decisions_.size() && g < plan.kinds.size(); ++g) {
    decisions_[g].kind = plan.kinds[g];
    decisions_[g].keys_per_query = plan.kinds[g] == LayerKind::kLocal     ? grid.tokens_per_frame()
                                   : plan.kinds[g] == LayerKind::kStrided ? k * static_cast<int64_t>(plan.strided_tokens.size())
                                                                          : k * grid.tokens_per_frame();
  }
}

LayerKind AdaptivePartition::Next(double e) {
  if (state_ == LayerKind::kLocal && e < *tau1_) state_ = LayerKind::kStrided;
  if (state_ == LayerKind::kStrided && e < tau2_) state_ = LayerKind::kFull;
  return state_;
}

FrameNeighbors GlobalAttentionPlanner::PerLayerNeighbors(const TokenGrid& grid, const Tensor& hidden,
                                                         const nn::BlockWeights& w, const nn::Rope2d& rope,
                                                         const int32_t* pos) const {
  const int64_t s = grid.frames, p = grid.tokens_per_frame(), np = grid.patch_h * grid.patch_w;
  const int heads = block_config_.heads;
  const int d = static_cast<int>(hidden.dim(1) / heads);
  std::vector<int> all_heads(heads);
  for (int h = 0; h < heads; ++h) all_heads[h] = h;
  std::vector<int64_t> rows;
  for (int64_t f = 0; f < s; ++f)
    for (int64_t t = grid.patch_start; t < p; ++t) rows.push_back(f * p + t);
  Tensor q, k;
  ProjectQueriesKeys(hidden, rows, w, block_config_, &rope, pos, all_heads, &q, &k);
  const int64_t c = q.dim(1);
  const FrameStrategy st = options_.frames.strategy;
  Eigen::MatrixXd scores(s, s);
  if (st == FrameStrategy::kTopK || st == FrameStrategy::kTopKMean) {
    // Cosine of the concatenated heads.
    for (Tensor* t : {&q, &k})
      for (int64_t r = 0; r < t->dim(0); ++r) {
        double n2 = 0;
        for (int64_t i = 0; i < c; ++i) n2 += static_cast<double>((*t)[r * c + i]) * (*t)[r * c + i];
        const float inv = static_cast<float>(1.0 / std::max(std::sqrt(n2), 1e-12));
        for (int64_t i = 0; i < c; ++i) (*t)[r * c + i] *= inv;
      }
  }
  std::vector<float> block(np * np);
  for (int64_t i = 0; i < s; ++i)
    for (int64_t j = 0; j < s; ++j) {
      const float* qi = q.data() + i * np * c;
      const float* kj = k.data() + j * np * c;
      if (st == FrameStrategy::kTopK || st == FrameStrategy::kTopKMean) {
        nn::Gemm(false, true, np, np, c, 1.0f, qi, c, kj, c, 0.0f, block.data(), np);
        double acc = st == FrameStrategy::kTopK ? -1e300 : 0.0;
        for (float v : block) acc = st == FrameStrategy::kTopK ? std::max<double>(acc, v) : acc + v;
        scores(i, j) = st == FrameStrategy::kTopK ? acc : acc / block.size();
      } else {
        // Scaled logits per head, reduced over keys, then queries, then heads.
        const bool mx = st == FrameStrategy::kIncVggtMax;
        double over_heads = mx ? -1e300 : 0.0;
        for (int h = 0; h < heads; ++h) {
          nn::Gemm(false, true, np, np, d, 1.0f / std::sqrt(static_cast<float>(d)), qi + h * d, c, kj + h * d, c, 0.0f,
                   block.data(), np);
          double over_q = mx ? -1e300 : 0.0;
          for (int64_t a = 0; a < np; ++a) {
            double over_k = mx ? -1e300 : 0.0;
            for (int64_t b = 0; b < np; ++b) over_k = mx ? std::max<double>(over_k, block[a * np + b]) : over_k + block[a * np + b];
            over_q = mx ? std::max(over_q, over_k) : over_q + over_k / np;
          }
          over_heads = mx ? std::max(over_heads, over_q) : over_heads + over_q / np;
        }
        scores(i, j) = mx ? over_heads : over_heads / heads;
      }
    }
  return SelectTopK(options_.frames, scores, mask_);
}

nn::AttentionLayout GlobalAttentionPlanner::Plan(int layer, const TokenGrid& grid, const Tensor& hidden,
                                                 const nn::BlockWeights& w, const nn::Rope2d& rope,
                                                 const int32_t* pos) {
  GTH_CHECK(layer >= 0 && layer < static_cast<int>(decisions_.size()));
  LayerDecision& dec = decisions_[layer];
  const int64_t n = grid.num_tokens();
  if (diagnostics_) {
    dec.stats = ProbeAttention(*diagnostics_, hidden, grid, w, block_config_, &rope, pos);
    dec.has_stats = true;
  }
  LayerKind kind = kinds_[layer];
  if (grid.frames == 1) {
    // One frame: the official VGGT and Pi3 skip token selection (plain global attention).
    kind = LayerKind::kDense;
  } else if (adaptive_) {
    // Decided online, on the already-modified network's hidden state.
    dec.entropy_ratio = OfficialEntropyRatio(hidden, grid, w, block_config_, &rope, pos);
    kind = adaptive_->Next(dec.entropy_ratio);
  } else if (options_.enabled && options_.ds_entropy_threshold &&
             (kind == LayerKind::kStrided || kind == LayerKind::kFull)) {
    dec.entropy_ratio = OfficialEntropyRatio(hidden, grid, w, block_config_, &rope, pos);
    kind = (options_.token_downsample > 1 && dec.entropy_ratio >= *options_.ds_entropy_threshold) ? LayerKind::kStrided
                                                                                                 : LayerKind::kFull;
  }
  dec.kind = kind;
  nn::AttentionLayout layout;
  switch (kind) {
    case LayerKind::kDense:
      layout = nn::AttentionLayout::Dense(n);
      break;
    case LayerKind::kMeanPool:
      layout = nn::AttentionLayout::Dense(n);
      layout.mean_pool = true;
      break;
    case LayerKind::kLocal:
      layout = nn::AttentionLayout::Local(n, grid.tokens_per_frame());
      break;
    case LayerKind::kStrided:
    case LayerKind::kFull: {
      if (options_.use_covisibility_mask && mask_.size() == 0)
        mask_ = CovisibilityMask(similarity_, options_.covisibility_percentile);
      if (IsPerLayer(options_.frames.strategy)) {
        neighbors_ = PerLayerNeighbors(grid, hidden, w, rope, pos);
      } else if (neighbors_.empty()) {
        GTH_USER_CHECK(similarity_.rows() == grid.frames && similarity_.cols() == grid.frames)
            << "the similarity matrix is " << similarity_.rows() << "x" << similarity_.cols() << " but the run has "
            << grid.frames << " frames";
        neighbors_ = SelectFrames(options_.frames, similarity_, mask_);
      }
      const std::vector<int64_t> kept = kind == LayerKind::kStrided
                                            ? StridedTokens(grid, options_.token_downsample, options_.ds_keep_register)
                                            : std::vector<int64_t>();
      layout = SparseLayout(grid, neighbors_, kept);
      break;
    }
  }
  dec.keys_per_query = n ? layout.NumScorePairs() / n : 0;
  return layout;
}

}  // namespace gth::hunt
