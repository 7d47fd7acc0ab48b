// Frame-streamed Pi3 for plans with one shared anchor set, computing what RunPi3 computes with
// such a plan (as vggt_stream.h does for VGGT): the anchor pass fills the anchor cache (the
// anchors' keys and values in every global block that attends to them), then the other frames
// run in batches against it. Pi3 has no reference frame and every head is per frame, so a
// batch's outputs are final when it finishes: there is no third phase.
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "hunt/plan.h"
#include "models/frame_pass.h"
#include "models/pi3.h"

namespace gth::models {

struct Pi3StreamOptions {
  bool run_points = true;
  bool run_conf = true;
  bool run_camera = true;
  std::set<int> keep_layers;  // decoder block outputs to return (tests)
};

// A frame's arrays (FrameRecord::arrays): "local_points", "points" [H, W, 3], "conf" [H, W]
// (logits), "camera_pose" [4, 4] camera-to-world, and KeptLayerName(l) [P, C] for keep_layers.
class Pi3Streamer : public FrameStreamer {
 public:
  Pi3Streamer(const Pi3Model& model, const hunt::StreamPlan& plan, int64_t height, int64_t width,
              Pi3StreamOptions options);
  std::vector<FrameRecord> RunAnchors(const Tensor& images) override;
  std::vector<FrameRecord> RunFrames(const std::vector<int>& frames, const Tensor& images) override;
  // Per global layer: [K * kept, 2C] keys | values, or empty (local layers).
  std::vector<Tensor>& anchor_cache() override { return cache_; }
  void AllocateAnchorCache() override;
  const std::map<std::string, double>& seconds() const { return out_.seconds; }
  const std::map<std::string, int64_t>& flops() const { return out_.flops; }

 private:
  std::vector<FrameRecord> Run(const std::vector<int>& frames, const Tensor& images, bool capture);
  const Pi3Model& m_;
  hunt::StreamPlan plan_;
  Pi3StreamOptions o_;
  int64_t h_, w_;
  std::vector<Tensor> cache_;
  Pi3Outputs out_;  // the timings
};

// Bytes of the anchor cache of a plan.
int64_t Pi3AnchorCacheBytes(const Pi3Config& config, const hunt::StreamPlan& plan, int64_t height, int64_t width);

// The whole streamed run in memory (tests): outputs as RunPi3's.
Pi3Outputs RunPi3Streamed(const Pi3Model& model, const Tensor& images, const hunt::StreamPlan& plan,
                          const Pi3StreamOptions& options, const FramePassOptions& pass = {});

}  // namespace gth::models
