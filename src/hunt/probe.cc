#include "hunt/probe.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/check.h"
#include "nn/gemm.h"
#include "nn/ops.h"

namespace gth::hunt {

void ProjectQueriesKeys(const Tensor& hidden, const std::vector<int64_t>& rows, const nn::BlockWeights& w,
                        const nn::BlockConfig& config, const nn::Rope2d* rope, const int32_t* pos,
                        const std::vector<int>& heads, Tensor* q, Tensor* k) {
  const int64_t c = hidden.dim(1), n = static_cast<int64_t>(rows.size());
  const int d = static_cast<int>(c / config.heads);
  const int64_t hs = static_cast<int64_t>(heads.size());
  Tensor xn = Tensor::Empty({n, c});
  std::vector<int32_t> rpos(2 * n);
  for (int64_t r = 0; r < n; ++r) {
    std::memcpy(xn.data() + r * c, hidden.data() + rows[r] * c, sizeof(float) * c);
    nn::LayerNormRow(xn.data() + r * c, c, w.norm1_w.data(), w.norm1_b.data(), config.norm_eps);
    if (pos) {
      rpos[2 * r] = pos[2 * rows[r]];
      rpos[2 * r + 1] = pos[2 * rows[r] + 1];
    }
  }
  for (int part = 0; part < 2; ++part) {
    Tensor* out = part == 0 ? q : k;
    if (!out) continue;
    *out = Tensor::Empty({n, hs * d});
    const Tensor& nw = part == 0 ? w.q_norm_w : w.k_norm_w;
    const Tensor& nb = part == 0 ? w.q_norm_b : w.k_norm_b;
    for (int64_t hi = 0; hi < hs; ++hi) {
      const int64_t row0 = part * c + heads[hi] * d;  // weight rows of this head's projection
      nn::Project(w.qkv_w, w.qkv_b, w.qkv_bf16.get(), xn.data(), n, c, out->data() + hi * d, hs * d, row0, row0 + d);
    }
    if (nw.numel())
      for (int64_t r = 0; r < n; ++r)
        for (int64_t hi = 0; hi < hs; ++hi) nn::LayerNormRow(out->data() + r * hs * d + hi * d, d, nw.data(), nb.data(), config.qk_norm_eps);
    if (rope) rope->Apply(out->data(), n, hs * d, static_cast<int>(hs), rpos.data());
  }
}

std::vector<int64_t> LinspaceLong(double start, double end, int steps) {
  std::vector<int64_t> out;
  if (steps == 1) return {static_cast<int64_t>(static_cast<float>(start))};
  const float fs = static_cast<float>(start), fe = static_cast<float>(end);
  const float step = (fe - fs) / static_cast<float>(steps - 1);
  for (int i = 0; i < steps; ++i) {
    const float v = i < steps / 2 ? fs + step * static_cast<float>(i)
                                  : fe - step * static_cast<float>(steps - 1 - i);
    out.push_back(static_cast<int64_t>(v));
  }
  return out;
}

namespace {

std::vector<int> EvenHeads(int total, int count) {
  std::vector<int> heads;
  for (int64_t h : LinspaceLong(0, total - 1, std::min(count, total))) heads.push_back(static_cast<int>(h));
  return heads;
}

// Softmax rows of q (one head block of d columns) against all keys of that head.
// Calls fn(query index, probabilities over keys) for each query.
template <typename Fn>
void ForEachDistribution(const Tensor& q, const Tensor& k, int nheads, int d, Fn fn) {
  const int64_t nq = q.dim(0), nk = k.dim(0), ld = static_cast<int64_t>(nheads) * d;
  std::vector<float> p(nk);
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  for (int h = 0; h < nheads; ++h)
    for (int64_t i = 0; i < nq; ++i) {
      nn::Gemm(false, true, 1, nk, d, scale, q.data() + i * ld + h * d, ld, k.data() + h * d, ld, 0.0f, p.data(), nk);
      const float mx = *std::max_element(p.begin(), p.end());
      double sum = 0;
      for (float& v : p) sum += (v = std::exp(v - mx));
      for (float& v : p) v = static_cast<float>(v / sum);
      fn(i, p);
    }
}

double Entropy(const std::vector<float>& p) {
  double e = 0;
  for (float v : p) e -= v * std::log(v + 1e-10);
  return e;
}

}  // namespace

double OfficialEntropyRatio(const Tensor& hidden, const TokenGrid& grid, const nn::BlockWeights& w,
                            const nn::BlockConfig& config, const nn::Rope2d* rope, const int32_t* pos) {
  const int64_t p = grid.tokens_per_frame(), n = grid.num_tokens();
  const int64_t qi = grid.frames / 2;
  std::vector<int64_t> qrows;
  for (int64_t t : LinspaceLong(0, p - 1, 32)) qrows.push_back(qi * p + t);
  std::vector<int64_t> krows(n);
  for (int64_t i = 0; i < n; ++i) krows[i] = i;
  const std::vector<int> heads = EvenHeads(config.heads, 4);
  Tensor q, k;
  ProjectQueriesKeys(hidden, qrows, w, config, rope, pos, heads, &q, nullptr);
  ProjectQueriesKeys(hidden, krows, w, config, rope, pos, heads, nullptr, &k);
  const int d = static_cast<int>(hidden.dim(1) / config.heads);
  double total = 0;
  int count = 0;
  ForEachDistribution(q, k, static_cast<int>(heads.size()), d, [&](int64_t, const std::vector<float>& prob) {
    total += Entropy(prob);
    ++count;
  });
  return total / count / std::log(static_cast<double>(n));
}

AttentionStats ProbeAttention(const DiagnosticsOptions& o, const Tensor& hidden, const TokenGrid& grid,
                              const nn::BlockWeights& w, const nn::BlockConfig& config, const nn::Rope2d* rope,
                              const int32_t* pos) {
  GTH_USER_CHECK(o.heads >= 1 && o.query_tokens >= 1 && o.query_frames >= 1) << "diagnostics: sample counts must be positive";
  const int64_t p = grid.tokens_per_frame(), n = grid.num_tokens(), s = grid.frames;
  std::vector<int64_t> qrows, qframe;
  for (int64_t f : LinspaceLong(0, s - 1, static_cast<int>(std::min<int64_t>(o.query_frames, s))))
    for (int64_t t : LinspaceLong(0, p - 1, static_cast<int>(std::min<int64_t>(o.query_tokens, p)))) {
      qrows.push_back(f * p + t);
      qframe.push_back(f);
    }
  std::vector<int64_t> krows(n);
  for (int64_t i = 0; i < n; ++i) krows[i] = i;
  const std::vector<int> heads = EvenHeads(config.heads, o.heads);
  Tensor q, k;
  ProjectQueriesKeys(hidden, qrows, w, config, rope, pos, heads, &q, nullptr);
  ProjectQueriesKeys(hidden, krows, w, config, rope, pos, heads, nullptr, &k);
  const int d = static_cast<int>(hidden.dim(1) / config.heads);
  AttentionStats st;
  int count = 0;
  std::vector<double> mass(s);
  ForEachDistribution(q, k, static_cast<int>(heads.size()), d, [&](int64_t i, const std::vector<float>& prob) {
    st.entropy_ratio += Entropy(prob) / std::log(static_cast<double>(n));
    st.top1_weight += *std::max_element(prob.begin(), prob.end());
    std::fill(mass.begin(), mass.end(), 0.0);
    for (int64_t j = 0; j < n; ++j) mass[j / p] += prob[j];
    st.self_frame_mass += mass[qframe[i]];
    std::sort(mass.begin(), mass.end(), std::greater<double>());
    st.top1_frame_mass += mass[0];
    for (int64_t f = 0; f < std::min<int64_t>(5, s); ++f) st.top5_frame_mass += mass[f];
    ++count;
  });
  st.entropy_ratio /= count;
  st.top1_weight /= count;
  st.top1_frame_mass /= count;
  st.top5_frame_mass /= count;
  st.self_frame_mass /= count;
  return st;
}

}  // namespace gth::hunt
