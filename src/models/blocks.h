// What the transformers of VGGT, Pi3 and MegaLoc share above nn/transformer.h: a pre-norm block's
// weights bound by name, the RoPE positions of an alternating-attention token grid, and the hook
// through which token selection (src/hunt) chooses each global layer's attention.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "hunt/token_grid.h"
#include "models/weights.h"
#include "nn/rope.h"
#include "nn/transformer.h"

namespace gth::models {

using hunt::TokenGrid;

// One pre-norm block (nn/transformer.h) under `prefix` ("<prefix>norm1.weight", "attn.qkv.*",
// "attn.q_norm.*" with qk_norm, "attn.proj.*", "ls1.gamma", "norm2.*", "mlp.fc1.*", "mlp.fc2.*",
// "ls2.gamma"); layer_scale = false for blocks without ls1/ls2 (Pi3's head decoders).
nn::BlockWeights BindBlock(WeightBinder* b,
                           const std::string& prefix,
                           int64_t dim,
                           int64_t hidden,
                           int64_t head_dim,
                           bool qk_norm,
                           bool layer_scale = true);

// RoPE positions of every token of an alternating-attention grid (VGGT, Pi3): patch (row + 1,
// col + 1), special tokens (0, 0), the same in every frame; [num_tokens][2] = (y, x).
std::vector<int32_t> TokenPositions(const TokenGrid& grid);

// Chooses how global layer `layer` attends (a layout over the S*P tokens); called before each
// global block with the hidden state entering it ([S*P, C]). Token selection plugs in here.
using GlobalAttentionFn = std::function<nn::AttentionLayout(int layer,
                                                            const TokenGrid& grid,
                                                            const Tensor& hidden,
                                                            const nn::BlockWeights& block,
                                                            const nn::Rope2d& rope,
                                                            const int32_t* positions)>;

}  // namespace gth::models
