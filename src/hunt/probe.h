// Attention probes on the hidden state entering a global block: the official entropy probe that
// drives the adaptive layer partition (docs/token_selection.md §3, "Entropy-driven and adaptive layers") and the paper's attention
// diagnostics (normalised entropy, top-1 weight, frame mass), computed over ALL S*P keys.
#pragma once

#include <cstdint>
#include <vector>

#include "core/tensor.h"
#include "hunt/token_grid.h"
#include "nn/rope.h"
#include "nn/transformer.h"

namespace gth::hunt {

// q and k of `rows` (post q/k-norm and RoPE) for the heads in `heads`, as [rows, heads.size()*d].
// Either output may be null.
void ProjectQueriesKeys(const Tensor& hidden, const std::vector<int64_t>& rows, const nn::BlockWeights& w,
                        const nn::BlockConfig& config, const nn::Rope2d* rope, const int32_t* pos,
                        const std::vector<int>& heads, Tensor* q, Tensor* k);

// torch.linspace(start, end, steps).long(): float32 arithmetic, symmetric formula, truncation.
std::vector<int64_t> LinspaceLong(double start, double end, int steps);

// The official probe: query frame S/2, 32 evenly spaced query tokens of that frame (special tokens
// included), 4 evenly spaced heads, keys = all S*P tokens; mean over heads and queries of
// H(p) / log(S*P) with H(p) = -sum p log(p + 1e-10).
double OfficialEntropyRatio(const Tensor& hidden, const TokenGrid& grid, const nn::BlockWeights& w,
                            const nn::BlockConfig& config, const nn::Rope2d* rope, const int32_t* pos);

struct AttentionStats {
  double entropy_ratio = 0;     // H(p) / log(S*P), mean over the samples
  double top1_weight = 0;       // largest attention weight of a query, mean
  double top1_frame_mass = 0;   // attention mass on the query's most attended frame, mean
  double top5_frame_mass = 0;   // mass on its 5 most attended frames, mean
  double self_frame_mass = 0;   // mass on the query's own frame, mean
};

struct DiagnosticsOptions {
  int heads = 4;           // evenly spaced heads (paper: 4)
  int query_tokens = 50;   // evenly spaced tokens per sampled query frame (paper: 50)
  int query_frames = 5;    // evenly spaced query frames
};

AttentionStats ProbeAttention(const DiagnosticsOptions& options, const Tensor& hidden, const TokenGrid& grid,
                              const nn::BlockWeights& w, const nn::BlockConfig& config, const nn::Rope2d* rope,
                              const int32_t* pos);

}  // namespace gth::hunt
