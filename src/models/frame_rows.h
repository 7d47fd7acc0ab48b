// Copies between per-frame tensors and tensors of S frames [S, ...] (the streamed passes move
// frames in and out of batches).
#pragma once

#include <vector>

#include "core/tensor.h"

namespace gth::models {

// Frame i of [B, ...] as its own tensor (empty stays empty).
Tensor FrameOf(const Tensor& batch, int64_t i);
// Copies `part` (one frame) into frame f of *whole [frames, ...], allocated at the first copy;
// an empty part copies nothing.
void ScatterFrame(const Tensor& part, Tensor* whole, int64_t f, int64_t frames);
// Bytes of float32 tensors, summed (the anchor cache as held).
int64_t TotalBytes(const std::vector<Tensor>& tensors);
// The frames `frames` of [S, ...], in that order.
Tensor GatherFrames(const Tensor& all, const std::vector<int>& frames);

}  // namespace gth::models
