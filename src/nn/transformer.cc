#include "nn/transformer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/check.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "nn/ops.h"

namespace gth::nn {

namespace {

// Rows processed at once: bounds the MLP's hidden activations (rows x 4C floats).
constexpr int64_t kChunkRows = 4096;

const float* OrNull(const Tensor& t) { return t.numel() ? t.data() : nullptr; }

// LayerNorm of rows `rows` of x (gathered by index when idx != null) into out [n, C].
void NormRows(const Tensor& x, const int64_t* idx, int64_t begin, int64_t n, const Tensor& w,
              const Tensor& b, float eps, float* out) {
  const int64_t c = x.dim(1);
  const float* src = x.data();
  ParallelFor(n, std::max<int64_t>(1, 8192 / c), [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const int64_t row = idx ? idx[begin + r] : begin + r;
      float* dst = out + r * c;
      std::memcpy(dst, src + row * c, sizeof(float) * c);
      LayerNormRow(dst, c, OrNull(w), OrNull(b), eps);
    }
  });
}

// Per-head LayerNorm of `rows` rows (stride ld) of `heads` vectors of size d.
void HeadNorm(float* x, int64_t rows, int64_t ld, int heads, int d, const Tensor& w,
              const Tensor& b, float eps) {
  if (!w.numel()) return;
  ParallelFor(rows, 64, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r)
      for (int h = 0; h < heads; ++h) LayerNormRow(x + r * ld + h * d, d, w.data(), b.data(), eps);
  });
}

// Gathers the (y, x) positions of the given rows.
std::vector<int32_t> GatherPos(const int32_t* pos, const int64_t* idx, int64_t begin, int64_t n) {
  std::vector<int32_t> out(2 * n);
  for (int64_t r = 0; r < n; ++r) {
    const int64_t row = idx ? idx[begin + r] : begin + r;
    out[2 * r] = pos[2 * row];
    out[2 * r + 1] = pos[2 * row + 1];
  }
  return out;
}


// Attention of `n` query rows of q (stride ldq) against K/V rows (k and v interleaved in rows of
// stride ldkv, v at column offset c) or packed ones, written to out [n, c]. A block on the bf16
// path (--bf16) runs its attention products in bf16 too.
void Attend(const BlockWeights& w, const float* q, int64_t ldq, const float* kv, int64_t ldkv, const PackedKv* packed,
            int64_t c, int heads, float* out, const std::vector<AttentionGroup>& groups) {
  AttentionArgs args;
  args.q = q;
  args.ldq = ldq;
  args.k = kv;
  args.v = kv ? kv + c : nullptr;
  args.ldk = args.ldv = ldkv;
  args.packed = packed;
  args.out = out;
  args.ldo = c;
  args.heads = heads;
  args.head_dim = static_cast<int>(c / heads);
  args.scale = 1.0f / std::sqrt(static_cast<float>(args.head_dim));
  args.bf16 = w.qkv_bf16 != nullptr;
  MultiHeadAttention(args, groups);
}

// Workspace slots of a block.
enum Slot { kNormed, kQkv, kAttn, kProjected, kHidden, kKv };

// x[rows] += ls1 * proj(attn), then the MLP on the same rows.
void FinishRows(const BlockWeights& w, const BlockConfig& cfg, const float* attn, int64_t r0, int64_t n, Tensor* x,
                Workspace* ws) {
  const int64_t c = x->dim(1);
  const int64_t hidden = w.hidden();
  float* rows = x->data() + r0 * c;
  float* a = ws->Get(kProjected, n * c);
  Project(w.proj_w, w.proj_b, w.proj_bf16.get(), attn, n, c, a, c, 0, c);
  AddScaledRows(rows, c, a, c, OrNull(w.ls1), n, c);
  // MLP
  NormRows(*x, nullptr, r0, n, w.norm2_w, w.norm2_b, cfg.norm_eps, a);
  float* h = ws->Get(kHidden, n * hidden);
  Project(w.fc1_w, w.fc1_b, w.fc1_bf16.get(), a, n, c, h, hidden, 0, hidden);
  GeluRaw(h, n * hidden);
  Project(w.fc2_w, w.fc2_b, w.fc2_bf16.get(), h, n, hidden, a, c, 0, c);
  AddScaledRows(rows, c, a, c, OrNull(w.ls2), n, c);
}

void RunLocal(const BlockWeights& w, const BlockConfig& cfg, const AttentionLayout& layout,
              const Rope2d* rope, const int32_t* pos, Tensor* x, Workspace* ws) {
  const int64_t c = x->dim(1);
  const int heads = cfg.heads;
  const int d = static_cast<int>(c / heads);
  size_t g0 = 0;
  while (g0 < layout.groups.size()) {
    // Whole groups per chunk, at least one.
    size_t g1 = g0 + 1;
    const int64_t r0 = layout.groups[g0].q_begin;
    while (g1 < layout.groups.size() && layout.groups[g1].q_end - r0 <= kChunkRows) ++g1;
    const int64_t r1 = layout.groups[g1 - 1].q_end;
    const int64_t n = r1 - r0;
    float* xn = ws->Get(kNormed, n * c);
    NormRows(*x, nullptr, r0, n, w.norm1_w, w.norm1_b, cfg.norm_eps, xn);
    float* qkv = ws->Get(kQkv, n * 3 * c);
    Project(w.qkv_w, w.qkv_b, w.qkv_bf16.get(), xn, n, c, qkv, 3 * c, 0, 3 * c);
    HeadNorm(qkv, n, 3 * c, heads, d, w.q_norm_w, w.q_norm_b, cfg.qk_norm_eps);
    HeadNorm(qkv + c, n, 3 * c, heads, d, w.k_norm_w, w.k_norm_b, cfg.qk_norm_eps);
    if (rope) {
      rope->Apply(qkv, n, 3 * c, heads, pos + 2 * r0);
      rope->Apply(qkv + c, n, 3 * c, heads, pos + 2 * r0);
    }
    std::vector<AttentionGroup> groups;
    for (size_t g = g0; g < g1; ++g) {
      const AttentionGroup& src = layout.groups[g];
      AttentionGroup shifted;
      shifted.q_begin = src.q_begin - r0;
      shifted.q_end = src.q_end - r0;
      shifted.keys = {{shifted.q_begin, shifted.q_end - shifted.q_begin}};
      groups.push_back(std::move(shifted));
    }
    float* attn = ws->Get(kAttn, n * c);
    Attend(w, qkv, 3 * c, qkv + c, 3 * c, nullptr, c, heads, attn, groups);
    FinishRows(w, cfg, attn, r0, n, x, ws);
    g0 = g1;
  }
}

void RunGlobal(const BlockWeights& w, const BlockConfig& cfg, const AttentionLayout& layout,
               const Rope2d* rope, const int32_t* pos, Tensor* x, Workspace* ws) {
  const int64_t t = x->dim(0);
  const int64_t c = x->dim(1);
  const int heads = cfg.heads;
  const int d = static_cast<int>(c / heads);
  // 1. Keys and values of the selected tokens, from the input before any row is updated (or
  // given).
  const float* kv = nullptr;
  PackedKv packed;
  GTH_CHECK(!layout.kv_packed || (!layout.mean_pool && w.qkv_bf16 && Bf16AttentionRuns(d)))
      << "packed keys and values need the bf16 attention kernel";
  if (layout.external_kv && layout.kv_packed) {
    GTH_CHECK(layout.kv_tokens.empty() && !layout.groups.empty() && layout.groups[0].keys.size() == 1);
    // A view the attention only reads.
    packed = PackedKvView(const_cast<float*>(layout.external_kv->data()), layout.groups[0].keys[0].count, heads, d);
    GTH_CHECK(layout.external_kv->numel() == packed.floats()) << "packed keys and values: wrong size";
  } else if (layout.external_kv) {
    GTH_CHECK(layout.kv_tokens.empty() && layout.external_kv->ndim() == 2 && layout.external_kv->dim(1) == 2 * c);
    kv = layout.external_kv->data();
  } else {
    const int64_t nkv = static_cast<int64_t>(layout.kv_tokens.size());
    for (int64_t i : layout.kv_tokens) GTH_CHECK(i >= 0 && i < t) << "kv token " << i;
    float* computed = ws->Get(kKv, nkv * 2 * c);
    for (int64_t b = 0; b < nkv; b += kChunkRows) {
      const int64_t n = std::min(kChunkRows, nkv - b);
      float* xn = ws->Get(kNormed, n * c);
      NormRows(*x, layout.kv_tokens.data(), b, n, w.norm1_w, w.norm1_b, cfg.norm_eps, xn);
      // Rows [C, 3C) of the qkv weight are the k and v projections.
      Project(w.qkv_w, w.qkv_b, w.qkv_bf16.get(), xn, n, c, computed + b * 2 * c, 2 * c, c, 3 * c);
    }
    HeadNorm(computed, nkv, 2 * c, heads, d, w.k_norm_w, w.k_norm_b, cfg.qk_norm_eps);
    if (rope) {
      std::vector<int32_t> kv_pos = GatherPos(pos, layout.kv_tokens.data(), 0, nkv);
      rope->Apply(computed, nkv, 2 * c, heads, kv_pos.data());
    }
    if (layout.capture_kv && layout.kv_packed) {
      *layout.capture_kv = Tensor::Empty({PackedKvFloats(nkv, heads, d) / c, c});
      PackKv(computed, nkv, heads, d, layout.capture_kv->data());
    } else if (layout.capture_kv) {
      *layout.capture_kv = Tensor::Empty({nkv, 2 * c});
      std::copy(computed, computed + nkv * 2 * c, layout.capture_kv->data());
    }
    kv = computed;
  }
  // 2. Queries in chunks of rows; each chunk sees the parts of the groups it overlaps.
  for (int64_t r0 = 0; r0 < t; r0 += kChunkRows) {
    const int64_t n = std::min(kChunkRows, t - r0);
    std::vector<AttentionGroup> groups;
    for (const AttentionGroup& g : layout.groups) {
      const int64_t b = std::max(g.q_begin, r0), e = std::min(g.q_end, r0 + n);
      if (b >= e) continue;
      groups.push_back({b - r0, e - r0, g.keys});
    }
    float* attn = ws->Get(kAttn, n * c);
    std::fill(attn, attn + n * c, 0.0f);  // rows outside every group attend to nothing
    if (layout.mean_pool) {
      for (const AttentionGroup& g : groups) {
        std::vector<double> mean(c, 0.0);
        int64_t count = 0;
        for (const KeyRange& r : g.keys)
          for (int64_t j = r.begin; j < r.begin + r.count; ++j, ++count)
            for (int64_t i = 0; i < c; ++i) mean[i] += kv[j * 2 * c + c + i];
        for (int64_t row = g.q_begin; row < g.q_end; ++row)
          for (int64_t i = 0; i < c; ++i) attn[row * c + i] = count ? static_cast<float>(mean[i] / count) : 0.0f;
      }
      FinishRows(w, cfg, attn, r0, n, x, ws);
      continue;
    }
    // Mean pooling needs no queries.
    float* xn = ws->Get(kNormed, n * c);
    NormRows(*x, nullptr, r0, n, w.norm1_w, w.norm1_b, cfg.norm_eps, xn);
    float* q = ws->Get(kQkv, n * c);
    Project(w.qkv_w, w.qkv_b, w.qkv_bf16.get(), xn, n, c, q, c, 0, c);
    HeadNorm(q, n, c, heads, d, w.q_norm_w, w.q_norm_b, cfg.qk_norm_eps);
    if (rope) rope->Apply(q, n, c, heads, pos + 2 * r0);
    Attend(w, q, c, kv, 2 * c, packed.data ? &packed : nullptr, c, heads, attn, groups);
    FinishRows(w, cfg, attn, r0, n, x, ws);
  }
}

}  // namespace

void Project(const Tensor& w, const Tensor& b, const LinearBf16* bf16, const float* x, int64_t rows, int64_t ldx,
             float* y, int64_t ldy, int64_t out_begin, int64_t out_end) {
  if (bf16) {
    bf16->Forward(x, rows, ldx, y, ldy, out_begin, out_end);
    return;
  }
  const int64_t in = w.dim(1);
  LinearRaw(x, rows, in, ldx, w.data() + out_begin * in, b.numel() ? b.data() + out_begin : nullptr,
            out_end - out_begin, y, ldy);
}

int64_t BlockWeights::qkv_out() const { return qkv_bf16 ? qkv_bf16->out() : qkv_w.dim(0); }
int64_t BlockWeights::hidden() const { return fc1_bf16 ? fc1_bf16->out() : fc1_w.dim(0); }

void PrepareBf16(BlockWeights* w) {
  auto convert = [](Tensor* weight, const Tensor& bias) {
    auto out = std::make_shared<const LinearBf16>(*weight, bias);
    AdviseNotNeeded(weight->data(), weight->numel() * static_cast<int64_t>(sizeof(float)));
    *weight = Tensor();
    return out;
  };
  w->qkv_bf16 = convert(&w->qkv_w, w->qkv_b);
  w->proj_bf16 = convert(&w->proj_w, w->proj_b);
  w->fc1_bf16 = convert(&w->fc1_w, w->fc1_b);
  w->fc2_bf16 = convert(&w->fc2_w, w->fc2_b);
}

AttentionLayout AttentionLayout::Local(int64_t num_tokens, int64_t tokens_per_group) {
  GTH_CHECK(tokens_per_group > 0 && num_tokens % tokens_per_group == 0);
  AttentionLayout l;
  l.local = true;
  for (int64_t b = 0; b < num_tokens; b += tokens_per_group)
    l.groups.push_back({b, b + tokens_per_group, {{b, tokens_per_group}}});
  return l;
}

AttentionLayout AttentionLayout::Dense(int64_t num_tokens) {
  AttentionLayout l;
  l.kv_tokens.resize(num_tokens);
  for (int64_t i = 0; i < num_tokens; ++i) l.kv_tokens[i] = i;
  l.groups.push_back({0, num_tokens, {{0, num_tokens}}});
  return l;
}

int64_t AttentionLayout::NumScorePairs() const {
  int64_t pairs = 0;
  for (const AttentionGroup& g : groups) {
    int64_t keys = 0;
    for (const KeyRange& r : g.keys) keys += r.count;
    pairs += (g.q_end - g.q_begin) * keys;
  }
  return pairs;
}

void RunBlock(const BlockWeights& w, const BlockConfig& config, const AttentionLayout& layout,
              const Rope2d* rope, const int32_t* pos, Tensor* x, Workspace* workspace) {
  Workspace local;
  Workspace* ws = workspace ? workspace : &local;
  GTH_CHECK_EQ(x->ndim(), 2);
  GTH_CHECK((rope == nullptr) == (pos == nullptr));
  const int64_t c = x->dim(1);
  GTH_CHECK(c % config.heads == 0) << c << " channels, " << config.heads << " heads";
  GTH_CHECK_EQ(w.qkv_out(), 3 * c);
  GTH_CHECK(!(layout.local && layout.mean_pool)) << "mean pooling needs a non-local layout";
  if (layout.local) {
    RunLocal(w, config, layout, rope, pos, x, ws);
  } else {
    RunGlobal(w, config, layout, rope, pos, x, ws);
  }
}

}  // namespace gth::nn
