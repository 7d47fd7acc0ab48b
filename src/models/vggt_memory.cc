#include "models/vggt_memory.h"

#include <algorithm>
#include <set>

#include "models/vggt.h"

namespace gth::models {

namespace {
constexpr int64_t kF = 4;  // bytes per float
}  // namespace

int64_t VggtRetainedBytes(const VggtConfig& c, int64_t s, int64_t h, int64_t w, int extra_kept_layers) {
  const int64_t p = c.patch_start() + (h / c.patch_size) * (w / c.patch_size);
  std::set<int> kept(c.dpt.layers.begin(), c.dpt.layers.end());
  kept.insert(c.aggregator.depth - 1);
  return (static_cast<int64_t>(kept.size()) + extra_kept_layers) * s * p * 2 * c.aggregator.embed_dim * kF;
}

VggtMemoryEstimate EstimateVggtMemory(const VggtConfig& c, int64_t s, int64_t h, int64_t w, int64_t kv_rows,
                                      int extra_kept_layers, int64_t weight_bytes, bool retained_on_disk) {
  constexpr int64_t kChunk = 4096;              // transformer.cc kChunkRows
  constexpr int64_t kPanels = int64_t{64} << 20;  // attention.h panel_budget_bytes
  const int64_t hp = h / c.patch_size, wp = w / c.patch_size, np = hp * wp;
  const int64_t p = c.patch_start() + np, t = s * p, dim = c.aggregator.embed_dim;
  const int64_t hidden = c.aggregator.mlp_hidden;
  VggtMemoryEstimate e;
  e.weights = weight_bytes;
  e.inputs = s * 3 * h * w * kF;
  // On disk only one frame of each layer is in memory at a time (the DPT input).
  const int64_t kept_bytes = VggtRetainedBytes(c, retained_on_disk ? 1 : s, h, w, extra_kept_layers);
  // Block temporaries: local blocks hold xn, qkv (3C), attn, proj out and the MLP hidden for a
  // chunk of whole frames; global blocks the K/V of kv_rows plus the same per query chunk.
  const int64_t local_rows = std::max(p, std::min<int64_t>(t, kChunk / p * p));
  const int64_t local_tmp = local_rows * (6 * dim + hidden) * kF;
  const int64_t global_tmp = kv_rows * 2 * dim * kF + std::min(t, kChunk) * (4 * dim + hidden) * kF +
                             std::min(kPanels, kv_rows * 2 * dim * kF);
  const int64_t dino_tokens = s * np * c.dino.embed_dim * kF;
  e.aggregator = t * dim * kF + kept_bytes + std::max(local_tmp, global_tmp) + dino_tokens;
  // Heads: outputs (depth + conf, points + conf, and the raw head output while activating), and
  // the DPT heads' workspace (one frame's maps, models/vggt_heads.cc).
  const int64_t outputs = s * h * w * kF * (2 + 4 + 4);
  e.heads = kept_bytes + outputs + DptWorkspaceBytes(c, h, w);
  // Runtime overhead measured on this engine (libraries, allocator slack, thread stacks).
  constexpr int64_t kRuntime = int64_t{150} << 20;
  const int64_t workspace = DptWorkspaceBytes(c, h, w);
  e.total = e.weights + e.inputs + std::max(e.aggregator, e.heads - workspace) + workspace + kRuntime;
  return e;
}

int64_t EstimateVggtStreamedMemory(const VggtConfig& c, int64_t s, int64_t anchors, int64_t batch, int64_t h,
                                   int64_t w, int64_t anchor_cache_bytes, int64_t weight_bytes) {
  const int64_t rest = s - anchors;
  const int64_t in_batch = batch > 0 ? std::min(batch, rest) : rest;
  const int64_t busy = std::max(anchors, in_batch);
  const int64_t p = c.patch_start() + (h / c.patch_size) * (w / c.patch_size);
  const VggtMemoryEstimate e = EstimateVggtMemory(c, busy, h, w, anchors * p, 0, weight_bytes, false);
  // Inputs are made batch by batch, outputs leave with their batch: nothing grows with s but the
  // camera tokens.
  return e.total + anchor_cache_bytes + s * 2 * c.aggregator.embed_dim * kF;
}

}  // namespace gth::models
