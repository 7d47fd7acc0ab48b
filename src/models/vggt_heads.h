// VGGT's camera head and DPT heads (ref: vggt/heads/camera_head.py, dpt_head.py, head_act.py).
#pragma once

#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/vggt.h"
#include "models/weights.h"

namespace gth::models {

// One pre-norm block (nn/transformer.h) under `prefix`; layer_scale = false for blocks without
// ls1/ls2 (Pi3's head decoders).
nn::BlockWeights BindBlock(WeightBinder* b, const std::string& prefix, int64_t dim, int64_t hidden,
                           int64_t head_dim, bool qk_norm, bool layer_scale = true);
CameraHeadWeights BindCameraHead(WeightBinder* b, const VggtConfig& c);
DptHeadWeights BindDptHead(WeightBinder* b, const VggtConfig& c, const std::string& prefix,
                           int output_dim);

// Camera head on each frame's camera token of the last aggregator output, [S, 2C]: one activated
// [S, 9] pose encoding per refinement iteration.
std::vector<Tensor> RunCameraHead(const CameraHeadWeights& w, const VggtConfig& c, const Tensor& camera_tokens);

// Splits a raw head output [S, D, H, W] into values [S, H, W, D-1] (or [S, H, W] if D == 2)
// and confidence [S, H, W], applying the head's activations.
void ActivateDpt(const Tensor& raw, const VggtConfig::HeadOutput& head, Tensor* values, Tensor* conf);

// DPT sin-cos position embedding added in place to the channels-last map x [h, w, C] (ratio 0.1) for an image of
// aspect width / height (ref: vggt/heads/utils.py).
void AddDptPositionEmbedding(Tensor* x, double aspect);

}  // namespace gth::models
