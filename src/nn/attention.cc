#include "nn/attention.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/gemm.h"
#include "nn/linear_bf16.h"
#include "nn/workspace.h"

namespace gth::nn {

namespace {

constexpr int64_t kQueryBlock = 128;
// Key blocks: the best measured on Zen 4 (float32: 1024; bf16, whose blocks are half the bytes
// but whose softmax weights are converted per block: 512).
constexpr int64_t kKeyBlockF32 = 1024;
constexpr int64_t kKeyBlockBf16 = 512;

// The rows [begin, end) every group's keys (and queries) fall in.
struct RowSpan {
  int64_t begin = 0, end = 0;
  void Add(int64_t b, int64_t e) {
    if (b >= e) return;
    if (begin >= end) begin = b, end = e;
    begin = std::min(begin, b);
    end = std::max(end, e);
  }
  int64_t size() const { return end - begin; }
};

// One chunk of heads [h0, h0 + nh): their keys and values (and for bf16 their queries) as
// contiguous [nh][rows][head_dim] panels, float32 or bf16.
struct Panels {
  int h0 = 0, nh = 0;
  RowSpan keys, queries;
  const float* k = nullptr;
  const float* v = nullptr;
  const uint16_t* kb = nullptr;
  const uint16_t* vb = nullptr;
  const uint16_t* qb = nullptr;
};

struct Task {
  int64_t group;
  int head;
  int64_t q0, q1;
};

// Scratch reused by every task a thread runs (no allocation in the inner loop). 64-byte aligned,
// so vectorised reductions group their terms the same way whichever thread runs a task: results
// do not depend on scheduling.
struct Scratch {
  float* scores = nullptr;
  float* acc = nullptr;
  float* row_max = nullptr;
  float* row_sum = nullptr;
  uint16_t* weights_bf16 = nullptr;
  void Reserve(int64_t d, int64_t key_block, bool bf16) {
    scores = workspace.Get(0, kQueryBlock * key_block);
    acc = workspace.Get(1, kQueryBlock * d);
    row_max = workspace.Get(2, kQueryBlock);
    row_sum = workspace.Get(3, kQueryBlock);
    if (bf16) weights_bf16 = reinterpret_cast<uint16_t*>(workspace.Get(4, kQueryBlock * key_block / 2 + 1));
  }
  Workspace workspace;
};

void RunTask(const AttentionArgs& a, const AttentionGroup& g, const Panels& p, const Task& t, Scratch* s) {
  const int64_t d = a.head_dim, nq = t.q1 - t.q0, kb = a.bf16 ? kKeyBlockBf16 : kKeyBlockF32;
  const int64_t panel = p.keys.size() * d, head = t.head - p.h0;
  const float* q = a.q + t.q0 * a.ldq + t.head * d;
  const uint16_t* qb = a.bf16 ? p.qb + head * p.queries.size() * d + (t.q0 - p.queries.begin) * d : nullptr;
  float* acc = s->acc;
  float* scores = s->scores;
  float* mx = s->row_max;
  float* sum = s->row_sum;
  std::fill(acc, acc + nq * d, 0.0f);
  std::fill(mx, mx + nq, -std::numeric_limits<float>::infinity());
  std::fill(sum, sum + nq, 0.0f);
  for (const KeyRange& range : g.keys) {
    for (int64_t k0 = 0; k0 < range.count; k0 += kb) {
      const int64_t nk = std::min(kb, range.count - k0);
      const int64_t row = (range.begin + k0 - p.keys.begin) * d + head * panel;
      if (a.bf16) MatmulBf16(true, nq, nk, d, a.scale, qb, d, p.kb + row, d, false, scores, kb);
      else Gemm(false, true, nq, nk, d, a.scale, q, a.ldq, p.k + row, d, 0.0f, scores, kb);
      for (int64_t i = 0; i < nq; ++i) {
        // Eigen's vectorised exp (about 1 ulp) keeps the softmax off the critical path.
        Eigen::Map<Eigen::ArrayXf> srow(scores + i * kb, nk);
        const float new_max = std::max(mx[i], srow.maxCoeff());
        const float correction = std::exp(mx[i] - new_max);  // exp(-inf) = 0 on the first block
        srow = (srow - new_max).exp();
        const float block_sum = srow.sum();
        sum[i] = sum[i] * correction + block_sum;
        mx[i] = new_max;
        if (correction != 1.0f) {
          float* arow = acc + i * d;
          for (int64_t c = 0; c < d; ++c) arow[c] *= correction;
        }
        if (a.bf16) ConvertToBf16(scores + i * kb, nk, s->weights_bf16 + i * kb);
      }
      if (a.bf16) MatmulBf16(false, nq, d, nk, 1.0f, s->weights_bf16, kb, p.vb + row, d, true, acc, d);
      else Gemm(false, false, nq, d, nk, 1.0f, scores, kb, p.v + row, d, 1.0f, acc, d);
    }
  }
  float* out = a.out + t.q0 * a.ldo + t.head * d;
  for (int64_t i = 0; i < nq; ++i) {
    const float inv = sum[i] > 0 ? 1.0f / sum[i] : 0.0f;
    for (int64_t c = 0; c < d; ++c) out[i * a.ldo + c] = acc[i * d + c] * inv;
  }
}

int64_t KeyCount(const AttentionGroup& g) {
  int64_t n = 0;
  for (const KeyRange& r : g.keys) n += r.count;
  return n;
}

// Copies head h's columns of rows [span) of src (stride ld) to dst [rows][d], as float32 or bf16.
void PackHead(const float* src, int64_t ld, int h, int64_t d, const RowSpan& span, float* dst, uint16_t* dst_bf16) {
  ParallelFor(span.size(), 256, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* row = src + (span.begin + r) * ld + h * d;
      if (dst_bf16) ConvertToBf16(row, d, dst_bf16 + r * d);
      else std::memcpy(dst + r * d, row, sizeof(float) * d);
    }
  });
}

}  // namespace

void MultiHeadAttention(const AttentionArgs& args, const std::vector<AttentionGroup>& groups) {
  GTH_CHECK(args.heads >= 1 && args.head_dim >= 1);
  const int64_t d = args.head_dim;
  RowSpan keys, queries;
  int64_t query_blocks = 0;
  for (const AttentionGroup& g : groups) {
    GTH_CHECK_LE(g.q_begin, g.q_end);
    if (KeyCount(g) == 0 || g.q_begin == g.q_end) continue;
    queries.Add(g.q_begin, g.q_end);
    for (const KeyRange& r : g.keys) keys.Add(r.begin, r.begin + r.count);
    query_blocks += (g.q_end - g.q_begin + kQueryBlock - 1) / kQueryBlock;
  }
  // Queries that see no keys get zeros.
  for (const AttentionGroup& g : groups)
    if (KeyCount(g) == 0)
      for (int64_t i = g.q_begin; i < g.q_end; ++i) std::fill(args.out + i * args.ldo, args.out + i * args.ldo + args.heads * d, 0.0f);
  if (keys.size() == 0) return;
  // Heads per chunk: as many as the budget holds, but enough tasks for every thread.
  const int64_t elem = args.bf16 ? 2 : 4;
  const int64_t head_bytes = (2 * keys.size() + (args.bf16 ? queries.size() : 0)) * d * elem;
  int chunk = static_cast<int>(std::clamp<int64_t>(args.panel_budget_bytes / head_bytes, 1, args.heads));
  while (chunk < args.heads && chunk * query_blocks < 4 * NumThreads()) ++chunk;
  thread_local Workspace panels_ws;  // the calling thread's: reused by every later call
  for (int h0 = 0; h0 < args.heads; h0 += chunk) {
    Panels p;
    p.h0 = h0;
    p.nh = std::min(chunk, args.heads - h0);
    p.keys = keys;
    p.queries = queries;
    const int64_t panel = keys.size() * d, qpanel = queries.size() * d;
    if (args.bf16) {
      auto* base = reinterpret_cast<uint16_t*>(panels_ws.Get(0, (p.nh * (2 * panel + qpanel) + 1) / 2));
      for (int h = 0; h < p.nh; ++h) {
        PackHead(args.k, args.ldk, h0 + h, d, keys, nullptr, base + h * panel);
        PackHead(args.v, args.ldv, h0 + h, d, keys, nullptr, base + (p.nh + h) * panel);
        PackHead(args.q, args.ldq, h0 + h, d, queries, nullptr, base + 2 * p.nh * panel + h * qpanel);
      }
      p.kb = base;
      p.vb = base + p.nh * panel;
      p.qb = base + 2 * p.nh * panel;
    } else {
      float* base = panels_ws.Get(0, 2 * p.nh * panel);
      for (int h = 0; h < p.nh; ++h) {
        PackHead(args.k, args.ldk, h0 + h, d, keys, base + h * panel, nullptr);
        PackHead(args.v, args.ldv, h0 + h, d, keys, base + (p.nh + h) * panel, nullptr);
      }
      p.k = base;
      p.v = base + p.nh * panel;
    }
    std::vector<Task> tasks;
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      const AttentionGroup& g = groups[gi];
      if (KeyCount(g) == 0) continue;
      for (int h = h0; h < h0 + p.nh; ++h)
        for (int64_t q0 = g.q_begin; q0 < g.q_end; q0 += kQueryBlock)
          tasks.push_back({static_cast<int64_t>(gi), h, q0, std::min(g.q_end, q0 + kQueryBlock)});
    }
    ParallelFor(static_cast<int64_t>(tasks.size()), 1, [&](int64_t b, int64_t e) {
      thread_local Scratch scratch;
      scratch.Reserve(d, args.bf16 ? kKeyBlockBf16 : kKeyBlockF32, args.bf16);
      for (int64_t i = b; i < e; ++i) RunTask(args, groups[tasks[i].group], p, tasks[i], &scratch);
    });
  }
}

}  // namespace gth::nn
