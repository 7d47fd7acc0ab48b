#include "nn/attention.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "core/check.h"
#include "core/parallel.h"
#include "nn/attention_bf16.h"
#include "nn/gemm.h"
#include "nn/workspace.h"

namespace gth::nn {

namespace {

constexpr int64_t kQueryBlock = 128;
static_assert(kQueryBlock <= kBf16QueryBlock, "a task's queries fit one bf16 kernel call");
// Key blocks of the float32 kernel: the best measured on Zen 4.
constexpr int64_t kKeyBlock = 1024;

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
  void Reserve(int64_t d) {
    scores = workspace.Get(0, kQueryBlock * kKeyBlock);
    acc = workspace.Get(1, kQueryBlock * d);
    row_max = workspace.Get(2, kQueryBlock);
    row_sum = workspace.Get(3, kQueryBlock);
  }
  Workspace workspace;
};

// Float32: one query block against a group's keys, from per-head panels of the rows [span) of K
// and V ([nh][rows][d], head h at index h - h0).
void RunTask(const AttentionArgs& a, const AttentionGroup& g, const float* k, const float* v, const RowSpan& span,
             int h0, const Task& t, Scratch* s) {
  const int64_t d = a.head_dim, nq = t.q1 - t.q0;
  const int64_t panel = span.size() * d, head = t.head - h0;
  const float* q = a.q + t.q0 * a.ldq + t.head * d;
  float* acc = s->acc;
  float* scores = s->scores;
  float* mx = s->row_max;
  float* sum = s->row_sum;
  std::fill(acc, acc + nq * d, 0.0f);
  std::fill(mx, mx + nq, -std::numeric_limits<float>::infinity());
  std::fill(sum, sum + nq, 0.0f);
  for (const KeyRange& range : g.keys) {
    for (int64_t k0 = 0; k0 < range.count; k0 += kKeyBlock) {
      const int64_t nk = std::min(kKeyBlock, range.count - k0);
      const int64_t row = (range.begin + k0 - span.begin) * d + head * panel;
      Gemm(false, true, nq, nk, d, a.scale, q, a.ldq, k + row, d, 0.0f, scores, kKeyBlock);
      for (int64_t i = 0; i < nq; ++i) {
        // Eigen's vectorised exp (about 1 ulp) keeps the softmax off the critical path.
        Eigen::Map<Eigen::ArrayXf> srow(scores + i * kKeyBlock, nk);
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
      }
      Gemm(false, false, nq, d, nk, 1.0f, scores, kKeyBlock, v + row, d, 1.0f, acc, d);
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

// Copies head h's columns of rows [span) of src (stride ld) to dst [rows][d].
void PackHead(const float* src, int64_t ld, int h, int64_t d, const RowSpan& span, float* dst) {
  ParallelFor(span.size(), 256, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) std::memcpy(dst + r * d, src + (span.begin + r) * ld + h * d, sizeof(float) * d);
  });
}

// The task list of heads [h0, h0 + nh): query blocks of every group that has keys.
std::vector<Task> Tasks(const std::vector<AttentionGroup>& groups, int h0, int nh) {
  std::vector<Task> tasks;
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    const AttentionGroup& g = groups[gi];
    if (KeyCount(g) == 0) continue;
    for (int h = h0; h < h0 + nh; ++h)
      for (int64_t q0 = g.q_begin; q0 < g.q_end; q0 += kQueryBlock)
        tasks.push_back({static_cast<int64_t>(gi), h, q0, std::min(g.q_end, q0 + kQueryBlock)});
  }
  return tasks;
}

// Heads per chunk: as many as the budget holds, but enough tasks for every thread.
int HeadChunk(const AttentionArgs& a, int64_t head_bytes, int64_t query_blocks) {
  int chunk = static_cast<int>(std::clamp<int64_t>(a.panel_budget_bytes / std::max<int64_t>(1, head_bytes), 1, a.heads));
  while (chunk < a.heads && chunk * query_blocks < 4 * NumThreads()) ++chunk;
  return chunk;
}

void AttendFloat(const AttentionArgs& args, const std::vector<AttentionGroup>& groups, const RowSpan& keys,
                 int64_t query_blocks) {
  const int64_t d = args.head_dim, panel = keys.size() * d;
  const int chunk = HeadChunk(args, 2 * panel * static_cast<int64_t>(sizeof(float)), query_blocks);
  thread_local Workspace panels_ws;  // the calling thread's: reused by every later call
  for (int h0 = 0; h0 < args.heads; h0 += chunk) {
    const int nh = std::min(chunk, args.heads - h0);
    float* k = panels_ws.Get(0, 2 * nh * panel);
    float* v = k + nh * panel;
    for (int h = 0; h < nh; ++h) {
      PackHead(args.k, args.ldk, h0 + h, d, keys, k + h * panel);
      PackHead(args.v, args.ldv, h0 + h, d, keys, v + h * panel);
    }
    const std::vector<Task> tasks = Tasks(groups, h0, nh);
    ParallelFor(static_cast<int64_t>(tasks.size()), 1, [&](int64_t b, int64_t e) {
      thread_local Scratch scratch;
      scratch.Reserve(d);
      for (int64_t i = b; i < e; ++i) RunTask(args, groups[tasks[i].group], k, v, keys, h0, tasks[i], &scratch);
    });
  }
}

// Head h's keys and values of the given ranges of rows, packed for the bf16 kernel.
void PackRanges(const float* k, int64_t ldk, const float* v, int64_t ldv, const std::vector<KeyRange>& ranges, int h,
                int d, uint16_t* keys, uint16_t* values) {
  std::vector<int64_t> rows;
  for (const KeyRange& r : ranges)
    for (int64_t j = r.begin; j < r.begin + r.count; ++j) rows.push_back(j);
  const int64_t col = static_cast<int64_t>(h) * d;
  PackBf16Panels(k + col, ldk, v + col, ldv, rows.data(), static_cast<int64_t>(rows.size()), d, keys, values);
}

// bf16: every group's keys packed per head for the kernel (attention_bf16.h), then the kernel
// per query block; or, with args.packed, the packed panels as given.
void AttendBf16(const AttentionArgs& args, const std::vector<AttentionGroup>& groups, int64_t query_blocks) {
  const int d = args.head_dim;
  std::vector<int64_t> offset(groups.size(), 0);  // keys before each group in a head's panel
  int64_t padded = 0;
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    offset[gi] = padded;
    padded += PaddedKeyCount(KeyCount(groups[gi]));
  }
  const PackedKv* given = args.packed;
  const int chunk = given ? args.heads : HeadChunk(args, 2 * padded * d * 2, query_blocks);
  thread_local Workspace panels_ws;
  for (int h0 = 0; h0 < args.heads; h0 += chunk) {
    const int nh = std::min(chunk, args.heads - h0);
    PackedKv local;
    if (!given) {
      // Head-chunk panels in the PackedKv layout: [nh][keys | values], groups one after another.
      local.heads = nh;
      local.head_dim = d;
      local.rows = local.padded = padded;
      local.data = reinterpret_cast<uint16_t*>(panels_ws.Get(0, nh * padded * d * 2 / 2 + 1));
      for (size_t gi = 0; gi < groups.size(); ++gi)
        if (KeyCount(groups[gi]) > 0)
          for (int h = 0; h < nh; ++h)
            PackRanges(args.k, args.ldk, args.v, args.ldv, groups[gi].keys, h0 + h, d,
                       local.keys(h) + offset[gi] * d, local.values(h) + offset[gi] * d);
    }
    const std::vector<Task> tasks = Tasks(groups, h0, nh);
    int64_t flops = 0;  // both products, as Gemm counts them on the float32 path
    for (const Task& t : tasks) flops += 4 * (t.q1 - t.q0) * KeyCount(groups[t.group]) * d;
    AddFlops(flops);
    ParallelFor(static_cast<int64_t>(tasks.size()), 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        const Task& t = tasks[i];
        Bf16AttentionBlock blk;
        blk.q = args.q + t.q0 * args.ldq + t.head * d;
        blk.ldq = args.ldq;
        blk.rows = t.q1 - t.q0;
        blk.count = KeyCount(groups[t.group]);
        if (given) {
          blk.keys = given->keys(t.head);
          blk.values = given->values(t.head);
        } else {
          blk.keys = local.keys(t.head - h0) + offset[t.group] * d;
          blk.values = local.values(t.head - h0) + offset[t.group] * d;
        }
        blk.scale = args.scale;
        blk.out = args.out + t.q0 * args.ldo + t.head * d;
        blk.ldo = args.ldo;
        blk.head_dim = d;
        RunBf16AttentionBlock(blk);
      }
    });
  }
}

}  // namespace

int64_t PackedKv::floats() const { return (2 * static_cast<int64_t>(heads) * padded * head_dim + 1) / 2; }

int64_t PackedKvFloats(int64_t rows, int heads, int head_dim) {
  return PackedKvView(nullptr, rows, heads, head_dim).floats();
}

PackedKv PackedKvView(float* storage, int64_t rows, int heads, int head_dim) {
  PackedKv p;
  p.heads = heads;
  p.head_dim = head_dim;
  p.rows = rows;
  p.padded = PaddedKeyCount(rows);
  p.data = reinterpret_cast<uint16_t*>(storage);
  return p;
}

PackedKv PackKv(const float* kv, int64_t rows, int heads, int head_dim, float* storage) {
  const PackedKv p = PackedKvView(storage, rows, heads, head_dim);
  const int64_t c = static_cast<int64_t>(heads) * head_dim;
  for (int h = 0; h < heads; ++h)
    PackRanges(kv, 2 * c, kv + c, 2 * c, {{0, rows}}, h, head_dim, p.keys(h), p.values(h));
  return p;
}

bool Bf16AttentionRuns(int head_dim) { return Bf16AttentionKernelRuns(head_dim); }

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
  if (args.packed) {
    GTH_CHECK(args.bf16 && Bf16AttentionRuns(args.head_dim) && args.packed->heads == args.heads &&
              args.packed->head_dim == args.head_dim);
    for (const AttentionGroup& g : groups)
      GTH_CHECK(g.keys.size() == 1 && g.keys[0].begin == 0 && g.keys[0].count == args.packed->rows)
          << "packed keys: every group attends to all of them";
  }
  // Queries that see no keys get zeros.
  for (const AttentionGroup& g : groups)
    if (KeyCount(g) == 0)
      for (int64_t i = g.q_begin; i < g.q_end; ++i) std::fill(args.out + i * args.ldo, args.out + i * args.ldo + args.heads * d, 0.0f);
  if (keys.size() == 0) return;
  if (args.bf16 && Bf16AttentionRuns(args.head_dim)) {
    AttendBf16(args, groups, query_blocks);
  } else {
    AttendFloat(args, groups, keys, query_blocks);
  }
}

}  // namespace gth::nn
