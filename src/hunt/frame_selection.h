// Inter-frame selection: which frames' tokens each query frame attends to in the sparse global
// layers. Semantics are the official GoToHunt code's (docs/token_selection.md §2), every default
// explicit. Rows are sorted ascending. The paper's strategy is `kDiverse` without include_self:
// one anchor set shared by every query, chosen by farthest point sampling on max(S) - S.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace gth::hunt {

enum class FrameStrategy {
  kDiverse,      // FPS from frame 0 (the paper)
  kDiverseSelf,  // FPS seeded by the query frame
  kEven,         // evenly spaced indices
  kClosest,      // nearest by index
  kRandom,       // seeded random sample
  kTopK,         // per layer: max patch cosine between q and k
  kTopKMean,     // per layer: mean patch cosine
  kIncVggtMax,   // per layer: max scaled logit
  kIncVggtMean,  // per layer: mean scaled logit
};
// Parses the official names ("diverse", "diverse_self", "even", "closest", "random", "topk",
// "topk_mean", "incvggt_max", "incvggt_mean"); throws gth::Error naming the value otherwise.
FrameStrategy ParseFrameStrategy(const std::string& name);
const char* FrameStrategyName(FrameStrategy s);
// Strategies recomputed in every layer from that layer's queries and keys.
bool IsPerLayer(FrameStrategy s);

// Row i: the frames query frame i attends to, ascending. Rows may be shorter than K only when a
// candidate mask leaves fewer frames.
using FrameNeighbors = std::vector<std::vector<int>>;

// Candidate mask: mask(i, j) = frame j may be chosen for query i. Empty matrix = all frames.
using CandidateMask = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>;

// Max-min farthest point sampling on dist (N x N), as the official code runs it: min_dist starts
// at `initial` (all +inf for the paper's strategy, so the first pick is frame 0), frames not
// `allowed` are never picked; each step picks argmax(min_dist) (lowest index on ties), stops early
// when nothing is left, and lowers min_dist by the pick's distances. Returns picks in order.
std::vector<int> FarthestPointSampling(const Eigen::MatrixXd& dist, int k,
                                       std::vector<double> initial, const std::vector<bool>& allowed);

// The covisibility candidate mask of the official code: per row, the diagonal zeroed, threshold
// = the (100 - percentile)th percentile of the row (linear interpolation), keep row >= threshold,
// diagonal kept.
CandidateMask CovisibilityMask(const Eigen::MatrixXf& similarity, double percentile);

struct FrameSelectionOptions {
  FrameStrategy strategy = FrameStrategy::kDiverse;
  int top_k = 25;             // K
  bool include_self = false;  // replace the last pick by the query frame
  bool include_first = false; // force frame 0 into every row (VGGT option)
  uint64_t seed = 0;          // kRandom
};

// Static strategies (not per-layer) from the S x S similarity matrix (cosine of unit
// descriptors). K >= N gives every frame to every row.
FrameNeighbors SelectFrames(const FrameSelectionOptions& options, const Eigen::MatrixXf& similarity,
                            const CandidateMask& mask);

// Per-layer strategies from frame-pair scores (N x N, higher = more related): top-K per row
// (lowest index on ties), with include_self the query frame first plus the top K-1 others.
FrameNeighbors SelectTopK(const FrameSelectionOptions& options, const Eigen::MatrixXd& scores,
                          const CandidateMask& mask);

// The official `ensure_first_frame_included`: a row without frame 0 has its largest entry
// replaced by 0, then is re-sorted.
void EnsureFirstFrame(FrameNeighbors* neighbors);

// True when every row is the same set (one shared anchor set).
bool IsShared(const FrameNeighbors& neighbors);

}  // namespace gth::hunt
