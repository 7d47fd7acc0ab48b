#include "hunt/frame_selection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "core/check.h"

namespace gth::hunt {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct NamedStrategy {
  const char* name;
  FrameStrategy strategy;
};
constexpr NamedStrategy kStrategies[] = {
    {"diverse", FrameStrategy::kDiverse},
    {"diverse_self", FrameStrategy::kDiverseSelf},
    {"even", FrameStrategy::kEven},
    {"closest", FrameStrategy::kClosest},
    {"random", FrameStrategy::kRandom},
    {"topk", FrameStrategy::kTopK},
    {"topk_mean", FrameStrategy::kTopKMean},
    {"incvggt_max", FrameStrategy::kIncVggtMax},
    {"incvggt_mean", FrameStrategy::kIncVggtMean},
};

// numpy argmax: first maximum.
int ArgMax(const std::vector<double>& v) {
  int best = 0;
  for (int i = 1; i < static_cast<int>(v.size()); ++i)
    if (v[i] > v[best]) best = i;
  return best;
}

std::vector<bool> RowAllowed(const CandidateMask& mask, int i, int n) {
  std::vector<bool> allowed(n, true);
  if (mask.size())
    for (int j = 0; j < n; ++j) allowed[j] = mask(i, j);
  return allowed;
}

// numpy.linspace(0, n - 1, k).astype(int)
std::vector<int> LinspaceIndices(int n, int k) {
  std::vector<int> out;
  if (k <= 0 || n <= 0) return out;
  if (k == 1) return {0};
  const double step = static_cast<double>(n - 1) / (k - 1);
  for (int i = 0; i < k; ++i) out.push_back(static_cast<int>(i == k - 1 ? n - 1 : i * step));
  return out;
}

// Removes duplicates keeping order, then pads with the lowest unused indices to k entries.
std::vector<int> DedupAndPad(std::vector<int> row, int k, int n) {
  std::vector<int> out;
  std::vector<bool> used(n, false);
  for (int j : row)
    if (!used[j]) {
      used[j] = true;
      out.push_back(j);
    }
  for (int j = 0; j < n && static_cast<int>(out.size()) < k; ++j)
    if (!used[j]) {
      used[j] = true;
      out.push_back(j);
    }
  return out;
}

}  // namespace

FrameStrategy ParseFrameStrategy(const std::string& name) {
  for (const auto& s : kStrategies)
    if (name == s.name) return s.strategy;
  GTH_FAIL() << "unknown frame selection strategy '" << name
             << "' (known: diverse, diverse_self, even, closest, random, topk, topk_mean, "
                "incvggt_max, incvggt_mean)";
}

const char* FrameStrategyName(FrameStrategy s) {
  for (const auto& e : kStrategies)
    if (e.strategy == s) return e.name;
  return "?";
}

bool IsPerLayer(FrameStrategy s) {
  return s == FrameStrategy::kTopK || s == FrameStrategy::kTopKMean ||
         s == FrameStrategy::kIncVggtMax || s == FrameStrategy::kIncVggtMean;
}

std::vector<int> FarthestPointSampling(const Eigen::MatrixXd& dist,
                                       int k,
                                       std::vector<double> min_dist,
                                       const std::vector<bool>& allowed) {
  const int n = static_cast<int>(dist.rows());
  GTH_CHECK(static_cast<int>(min_dist.size()) == n && static_cast<int>(allowed.size()) == n);
  std::vector<bool> open = allowed;
  for (int j = 0; j < n; ++j)
    if (!open[j]) min_dist[j] = -kInf;
  std::vector<int> picks;
  for (int it = 0; it < k; ++it) {
    const int best = ArgMax(min_dist);
    if (min_dist[best] == -kInf) break;
    picks.push_back(best);
    open[best] = false;
    for (int j = 0; j < n; ++j)
      min_dist[j] = open[j] ? std::min(min_dist[j], dist(best, j)) : -kInf;
  }
  return picks;
}

CandidateMask CovisibilityMask(const Eigen::MatrixXf& similarity, double percentile) {
  const int n = static_cast<int>(similarity.rows());
  GTH_USER_CHECK(percentile >= 0 && percentile <= 100)
      << "covisibility percentile must be in [0, 100]";
  CandidateMask mask(n, n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> row(n);
    for (int j = 0; j < n; ++j) row[j] = i == j ? 0.0 : similarity(i, j);
    std::vector<double> sorted = row;
    std::sort(sorted.begin(), sorted.end());
    // numpy.percentile, linear interpolation between closest ranks.
    const double rank = (100.0 - percentile) / 100.0 * (n - 1);
    const int lo = static_cast<int>(std::floor(rank));
    const int hi = std::min(n - 1, lo + 1);
    const double thr = sorted[lo] + (rank - lo) * (sorted[hi] - sorted[lo]);
    for (int j = 0; j < n; ++j) mask(i, j) = i == j || row[j] >= thr;
  }
  return mask;
}

namespace {

// The rows of SelectFrames' strategies for query frame i: k picks among the `allowed` frames
// (n of them), with i itself where include_self; unsorted.

// Farthest point sampling from no seed; i replaces the last pick where it must be in the row.
std::vector<int> DiverseRow(const Eigen::MatrixXd& dist,
                            int i,
                            int k,
                            bool include_self,
                            const std::vector<bool>& allowed) {
  const int n = static_cast<int>(allowed.size());
  std::vector<int> row = FarthestPointSampling(dist, k, std::vector<double>(n, kInf), allowed);
  if (include_self && std::find(row.begin(), row.end(), i) == row.end() && !row.empty())
    row.back() = i;
  return row;
}

// FPS seeded by the query's own distances; i itself is never a pick.
std::vector<int> DiverseSelfRow(
    const Eigen::MatrixXd& dist, int i, int k, bool include_self, std::vector<bool> allowed) {
  const int n = static_cast<int>(allowed.size());
  std::vector<int> row;
  allowed[i] = false;
  std::vector<double> initial(n);
  for (int j = 0; j < n; ++j) initial[j] = dist(i, j);
  if (include_self) row.push_back(i);
  for (int j : FarthestPointSampling(dist, k - static_cast<int>(row.size()), initial, allowed))
    row.push_back(j);
  return row;
}

// The allowed frames in order, without i where it is added to the row anyway.
std::vector<int> OtherCandidates(int i, bool include_self, const std::vector<bool>& allowed) {
  const int n = static_cast<int>(allowed.size());
  std::vector<int> cand;
  for (int j = 0; j < n; ++j)
    if (allowed[j] && !(include_self && j == i)) cand.push_back(j);
  return cand;
}

// Evenly spaced among the candidates, padded with the lowest unused frames.
std::vector<int> EvenRow(int i, int k, bool include_self, const std::vector<bool>& allowed) {
  const int n = static_cast<int>(allowed.size());
  const std::vector<int> cand = OtherCandidates(i, include_self, allowed);
  std::vector<int> row;
  const int want = include_self ? k - 1 : k;
  for (int idx : LinspaceIndices(static_cast<int>(cand.size()), want)) row.push_back(cand[idx]);
  if (include_self) row.push_back(i);
  return DedupAndPad(row, k, n);
}

// The nearest allowed frames in index order, half before and half after i where there are.
std::vector<int> ClosestRow(int i, int k, bool include_self, const std::vector<bool>& allowed) {
  const int n = static_cast<int>(allowed.size());
  std::vector<int> row;
  const int want = include_self ? k - 1 : k;
  std::vector<int> before, after;
  for (int j = i - 1; j >= 0; --j)
    if (allowed[j]) before.push_back(j);
  for (int j = i + 1; j < n; ++j)
    if (allowed[j]) after.push_back(j);
  int nb = std::min<int>(want / 2, static_cast<int>(before.size()));
  int na = std::min<int>(want - nb, static_cast<int>(after.size()));
  nb = std::min<int>(want - na, static_cast<int>(before.size()));  // the other side makes up
  row.assign(before.begin(), before.begin() + nb);
  row.insert(row.end(), after.begin(), after.begin() + na);
  if (include_self) row.push_back(i);
  // Remaining shortfall: nearest by |j - i|, ignoring the mask.
  std::vector<int> by_distance(n);
  std::iota(by_distance.begin(), by_distance.end(), 0);
  std::stable_sort(by_distance.begin(), by_distance.end(),
                   [i](int a, int b) { return std::abs(a - i) < std::abs(b - i); });
  for (int j : by_distance) {
    if (static_cast<int>(row.size()) >= k) break;
    if (j == i && !include_self) continue;
    if (std::find(row.begin(), row.end(), j) == row.end()) row.push_back(j);
  }
  return row;
}

// A random choice among the candidates, from the one generator shared by all rows.
std::vector<int> RandomRow(
    int i, int k, bool include_self, const std::vector<bool>& allowed, std::mt19937_64* rng) {
  std::vector<int> cand = OtherCandidates(i, include_self, allowed);
  std::shuffle(cand.begin(), cand.end(), *rng);
  const int want = std::min<int>(include_self ? k - 1 : k, static_cast<int>(cand.size()));
  std::vector<int> row(cand.begin(), cand.begin() + want);
  if (include_self) row.push_back(i);
  return row;
}

}  // namespace

FrameNeighbors SelectFrames(const FrameSelectionOptions& o,
                            const Eigen::MatrixXf& similarity,
                            const CandidateMask& mask) {
  const int n = static_cast<int>(similarity.rows());
  GTH_CHECK_EQ(similarity.cols(), n);
  GTH_USER_CHECK(o.top_k >= 1) << "top_k (K) must be at least 1, got " << o.top_k;
  GTH_CHECK(!IsPerLayer(o.strategy)) << "per-layer strategies are chosen in each layer";
  if (mask.size()) GTH_CHECK(mask.rows() == n && mask.cols() == n);
  const int k = std::min(o.top_k, n);
  FrameNeighbors rows(n);
  if (k >= n) {
    for (auto& r : rows) {
      r.resize(n);
      std::iota(r.begin(), r.end(), 0);
    }
    if (o.include_first) EnsureFirstFrame(&rows);
    return rows;
  }
  // Distances for the FPS strategies: global max minus similarity, in float64.
  const Eigen::MatrixXd sim = similarity.cast<double>();
  const Eigen::MatrixXd dist = sim.maxCoeff() - sim.array();
  std::mt19937_64 rng(o.seed);
  for (int i = 0; i < n; ++i) {
    const std::vector<bool> allowed = RowAllowed(mask, i, n);
    std::vector<int> row;
    switch (o.strategy) {
      case FrameStrategy::kDiverse:
        row = DiverseRow(dist, i, k, o.include_self, allowed);
        break;
      case FrameStrategy::kDiverseSelf:
        row = DiverseSelfRow(dist, i, k, o.include_self, allowed);
        break;
      case FrameStrategy::kEven:
        row = EvenRow(i, k, o.include_self, allowed);
        break;
      case FrameStrategy::kClosest:
        row = ClosestRow(i, k, o.include_self, allowed);
        break;
      case FrameStrategy::kRandom:
        row = RandomRow(i, k, o.include_self, allowed, &rng);
        break;
      default:
        break;
    }
    std::sort(row.begin(), row.end());
    rows[i] = std::move(row);
  }
  if (o.include_first) EnsureFirstFrame(&rows);
  return rows;
}

FrameNeighbors SelectTopK(const FrameSelectionOptions& o,
                          const Eigen::MatrixXd& scores,
                          const CandidateMask& mask) {
  const int n = static_cast<int>(scores.rows());
  const int k = std::min(o.top_k, n);
  FrameNeighbors rows(n);
  for (int i = 0; i < n; ++i) {
    std::vector<double> s(n);
    for (int j = 0; j < n; ++j) s[j] = (mask.size() && !mask(i, j)) ? -kInf : scores(i, j);
    std::vector<int> row;
    if (o.include_self) {
      s[i] = -kInf;
      row.push_back(i);
    }
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return s[a] > s[b]; });
    for (int j : order) {
      if (static_cast<int>(row.size()) >= k) break;
      if (s[j] == -kInf) break;
      row.push_back(j);
    }
    std::sort(row.begin(), row.end());
    rows[i] = std::move(row);
  }
  if (o.include_first) EnsureFirstFrame(&rows);
  return rows;
}

void EnsureFirstFrame(FrameNeighbors* neighbors) {
  for (auto& row : *neighbors) {
    if (row.empty() || std::find(row.begin(), row.end(), 0) != row.end()) continue;
    row.back() = 0;
    std::sort(row.begin(), row.end());
  }
}

bool IsShared(const FrameNeighbors& neighbors) {
  for (const auto& row : neighbors)
    if (row != neighbors.front()) return false;
  return true;
}

}  // namespace gth::hunt
