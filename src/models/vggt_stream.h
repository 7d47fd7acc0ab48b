// Frame-streamed VGGT for plans with one shared anchor set (GoToHunt's default: FPS anchors,
// include_self off), computing what RunVggt computes with such a plan:
//  1. anchor pass: the K anchor frames run through the encoder and the aggregator on their own
//     (they attend only to each other), and leave, for every global layer that attends to them,
//     their keys and values after k-norm and RoPE: the anchor cache;
//  2. frame pass: every other frame, in batches of `batch`, runs the encoder, the frame blocks and
//     the global blocks against the cached anchor K/V; its retained layers go straight to the DPT
//     heads, and only its outputs and last-layer camera token stay;
//  3. camera head over every frame's camera token (it attends across frames: S tokens, cheap).
// A frame's path depends on its own tokens and the cache only, so batches are independent and
// the memory of the aggregator does not grow with the number of frames.
#pragma once

#include <functional>
#include <set>
#include <string>
#include <vector>

#include "hunt/plan.h"
#include "models/vggt.h"

namespace gth::models {

struct VggtStreamOptions {
  int batch = 1;  // frames per batch in the frame pass; <= 0: all of them at once
  bool run_camera = true;
  bool run_depth = true;
  bool run_point = true;
  std::set<int> keep_layers;  // aggregator outputs to return for every frame (tests)
  // The encoder's patch tokens [S, h*w, C] when they were already computed (the DINO descriptor
  // fallback needs them before the anchors are known); otherwise each batch runs the encoder.
  const Tensor* patch_tokens = nullptr;
  // (phase "anchors" | "frames", frames done, frames in the phase).
  std::function<void(const std::string&, int, int)> progress;
};

// Bytes of the anchor cache of a plan: for every non-local global layer, the anchors' kept
// tokens' keys and values, 2C floats each.
int64_t AnchorCacheBytes(const VggtConfig& config, const hunt::StreamPlan& plan, int64_t height, int64_t width);

// images [S, 3, H, W] in [0, 1]; plan.anchors must hold frame 0 (its special tokens differ).
// Outputs as RunVggt's (aggregated only for keep_layers); seconds per stage summed over batches.
VggtOutputs RunVggtStreamed(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan,
                            const VggtStreamOptions& options);

}  // namespace gth::models
