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
#include "models/vggt.h"

namespace gth::models {

struct VggtStreamOptions {
  int batch = 1;  // frames per batch in the frame pass (RunVggtStreamed); <= 0: all at once
  bool run_camera = true;
  bool run_depth = true;
  bool run_point = true;
  std::set<int> keep_layers;  // aggregator outputs to return for every frame (tests)
  // (phase "anchors" | "frames", frames done, frames in the phase): RunVggtStreamed only.
  std::function<void(const std::string&, int, int)> progress;
};

// One frame's outputs, as the frame pass leaves them.
struct StreamedFrame {
  int frame = -1;
  Tensor camera_token;                     // [2C] at the last layer (without the camera head: empty)
  Tensor depth, depth_conf;                // [H, W]
  Tensor world_points, world_points_conf;  // [H, W, 3], [H, W]
  std::map<int, Tensor> kept;              // keep_layers: [P, 2C]
};

// The three phases, for callers that place them (a resumed run skips finished frames; ranks of
// an MPI job share the frame pass after receiving the anchor cache).
class VggtStreamer {
 public:
  // plan.anchors must be ascending and hold frame 0 (its special tokens differ).
  VggtStreamer(const VggtModel& model, const hunt::StreamPlan& plan, int64_t height, int64_t width,
               VggtStreamOptions options);

  // Anchor pass: images [K, 3, H, W] of plan.anchors, in order; fills the anchor cache.
  std::vector<StreamedFrame> RunAnchors(const Tensor& images);
  // Frame pass: images [B, 3, H, W] of `frames` (ascending, no anchor), against the cache.
  std::vector<StreamedFrame> RunFrames(const std::vector<int>& frames, const Tensor& images);
  // Camera head over every frame's camera token, in frame order: [S, 2C] -> pose_enc per
  // iteration, [S, 9] each.
  std::vector<Tensor> RunCameraHead(const Tensor& camera_tokens);

  // Per global layer: the anchors' kept keys | values [K * kept, 2C] (empty for local layers).
  // Allocated with its final shapes, so another process can receive into it
  // (AllocateAnchorCache) instead of running the anchor pass.
  std::vector<Tensor>& anchor_cache() { return cache_; }
  void AllocateAnchorCache();
  int64_t anchor_cache_bytes() const;

  // Seconds and FLOPs per stage, summed over the calls.
  const std::map<std::string, double>& seconds() const { return seconds_; }
  const std::map<std::string, int64_t>& flops() const { return flops_; }

 private:
  std::vector<StreamedFrame> Run(const std::vector<int>& frames, const Tensor& images, bool capture);
  nn::AttentionLayout GlobalLayout(int layer, const hunt::TokenGrid& g, bool capture);

  const VggtModel& m_;
  const VggtConfig& c_;
  hunt::StreamPlan plan_;
  VggtStreamOptions o_;
  hunt::TokenGrid grid_;
  int64_t h_ = 0, w_ = 0, p_ = 0, dim_ = 0;
  std::vector<Tensor> cache_;
  std::map<std::string, double> seconds_;
  std::map<std::string, int64_t> flops_;
  nn::Workspace head_workspace_;  // the DPT heads' maps, reused by every batch
};

// Bytes of the anchor cache of a plan: for every non-local global layer, the anchors' kept
// tokens' keys and values, 2C floats each.
int64_t AnchorCacheBytes(const VggtConfig& config, const hunt::StreamPlan& plan, int64_t height, int64_t width);

// All three phases in one process: images [S, 3, H, W] in [0, 1]. Outputs as RunVggt's
// (aggregated only for keep_layers); seconds per stage summed over batches.
VggtOutputs RunVggtStreamed(const VggtModel& model, const Tensor& images, const hunt::StreamPlan& plan,
                            const VggtStreamOptions& options);

}  // namespace gth::models
