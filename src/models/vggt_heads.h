// VGGT's camera head and DPT heads (ref: vggt/heads/camera_head.py, dpt_head.py, head_act.py).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/blocks.h"
#include "models/vggt_config.h"
#include "models/weights.h"
#include "nn/transformer.h"
#include "nn/workspace.h"

namespace gth::models {

struct CameraHeadWeights {
  Tensor empty_pose_tokens;  // [1, 1, 9]
  Tensor embed_pose_w, embed_pose_b;
  Tensor modulation_w, modulation_b;  // poseLN_modulation.1: [3D, D]
  std::vector<nn::BlockWeights> trunk;
  Tensor token_norm_w, token_norm_b;
  Tensor trunk_norm_w, trunk_norm_b;
  Tensor branch_fc1_w, branch_fc1_b, branch_fc2_w, branch_fc2_b;
};

struct Conv {
  Tensor w, b;  // b may be undefined
};

struct DptHeadWeights {
  Tensor norm_w, norm_b;
  Conv projects[4];
  Conv resize0, resize1, resize3;  // ConvTranspose x4, ConvTranspose x2, Conv stride 2
  Conv layer_rn[4];                // no bias
  struct Rcu {
    Conv conv1, conv2;
  };
  struct Fusion {
    bool has_rcu1 = true;
    Rcu rcu1, rcu2;
    Conv out_conv;
  } refinenet[4];  // refinenet1..4 at index 0..3
  Conv output_conv1, output_conv2a, output_conv2b;
  // The convolutions in bf16 (nn::ConvOptions::bf16; the model loaded with bf16): the
  // projections, transposed convolutions, resampling and the last 1x1 stay float32.
  bool bf16 = false;
};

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
// aspect width / height (ref: vggt/heads/utils.py); with full_h given, x holds rows [row0, row0 + h) of a map of
// full_h rows.
void AddDptPositionEmbedding(Tensor* x, double aspect, int64_t full_h = -1, int64_t row0 = 0);

// The aggregated tokens [P, 2C] of one frame at DPT level `level` (0..3).
using DptFrameInput = std::function<Tensor(int level, int64_t frame)>;
// DPT head -> [S, out_dim, H, W] before activation; frames are processed one at a time. Its maps
// live in `workspace` (a local one when null): pass the run's to reuse them across calls. The
// full-resolution tail runs in bands of at most max_band_rows rows (the result does not depend on
// it but for float rounding).
constexpr int64_t kDptBandRows = 128;
Tensor RunDptHead(const DptHeadWeights& w, const VggtConfig& config, const DptFrameInput& input,
                  const TokenGrid& grid, int64_t image_h, int64_t image_w, nn::Workspace* workspace = nullptr,
                  int64_t max_band_rows = kDptBandRows);
// Bytes of the DPT head's workspace for images of image_h x image_w (both heads share one).
int64_t DptWorkspaceBytes(const VggtConfig& config, int64_t image_h, int64_t image_w);

}  // namespace gth::models
