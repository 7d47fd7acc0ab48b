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
#include <map>
#include <set>
#include <string>
#include <vector>

#include "hunt/plan.h"
#include "models/frame_pass.h"
#include "models/vggt.h"

namespace gth::models {

struct VggtStreamOptions {
  bool run_camera = true;
  bool run_depth = true;
  bool run_point = true;
  std::set<int> keep_layers;  // aggregator outputs to return for every frame (tests)
};

// A frame's arrays (FrameRecord::arrays) as the frame pass leaves them: "camera_token" [2C] at the
// last layer (without the camera head: none), "depth", "depth_conf" [H, W], "world_points"
// [H, W, 3], "world_points_conf" [H, W], and KeptLayerName(l) [P, 2C] for the keep_layers.
//
// The phases, driven by RunFramePass (models/frame_pass.h), then the camera head.
class VggtStreamer : public FrameStreamer {
 public:
  // plan.anchors must be ascending and hold frame 0 (its special tokens differ).
  VggtStreamer(const VggtModel& model, const hunt::StreamPlan& plan, int64_t height, int64_t width,
               VggtStreamOptions options);

  std::vector<FrameRecord> RunAnchors(const Tensor& images) override;
  std::vector<FrameRecord> RunFrames(const std::vector<int>& frames, const Tensor& images) override;
  // Per global layer: the anchors' kept keys | values [K * kept, 2C] (empty for local layers).
  std::vector<Tensor>& anchor_cache() override { return cache_; }
  void AllocateAnchorCache() override;
  // Camera head over every frame's camera token, in frame order: [S, 2C] -> pose_enc per
  // iteration, [S, 9] each.
  std::vector<Tensor> RunCameraHead(const Tensor& camera_tokens);

  // Seconds and FLOPs per stage, summed over the calls.
  const std::map<std::string, double>& seconds() const { return seconds_; }
  const std::map<std::string, int64_t>& flops() const { return flops_; }

 private:
  std::vector<FrameRecord> Run(const std::vector<int>& frames, const Tensor& images, bool capture);
  nn::AttentionLayout GlobalLayout(int layer, const hunt::TokenGrid& g, bool capture);

  const VggtModel& m_;
  const VggtConfig& c_;
  hunt::StreamPlan plan_;
  VggtStreamOptions o_;
  hunt::TokenGrid grid_;
  int64_t h_ = 0, w_ = 0, p_ = 0, dim_ = 0;
  int packed_heads_ = 0;  // the cache's form (hunt::AnchorCachePackedHeads)
  std::vector<Tensor> cache_;
  std::map<std::string, double> seconds_;
  std::map<std::string, int64_t> flops_;
  nn::Workspace head_workspace_;  // the DPT heads' maps, reused by every batch
};

// Bytes of the anchor cache of a plan: for every non-local global layer, the anchors' kept
// tokens' keys and values, 2C floats each, or half of that in bf16 (bf16: a model loaded with
// bf16, where the bf16 attention kernel runs).
int64_t AnchorCacheBytes(const VggtConfig& config, const hunt::StreamPlan& plan, int64_t height, int64_t width,
                         bool bf16);

// The whole streamed run in memory (tests, gth-run, the benchmark): images [S, 3, H, W] in [0, 1].
// Outputs as RunVggt's (aggregated only for keep_layers); seconds per stage summed over batches.
VggtOutputs RunVggtStreamed(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan,
                            const VggtStreamOptions& options, const FramePassOptions& pass = {});

}  // namespace gth::models
