// The frame pass of a streamed run, the one loop that gth-sfm, gth-run, the tests and the
// benchmark all run. With one anchor set shared by every frame (GoToHunt's default plan), a
// network streams (models/vggt_stream.h, models/pi3_stream.h):
//   1. the anchor pass: the K anchors alone, leaving their keys and values (the anchor cache);
//   2. every other frame, in batches, against the cache: its outputs are final when its batch
//      finishes, so frames are independent of each other.
// RunFramePass places these phases: over the ranks of an MPI job (the anchor cache broadcast by
// rank 0, the frames dealt round-robin), skipping the frames a sink already holds (a resumed
// run), and handing each finished frame to the sink (memory, a checkpoint folder, or nowhere).
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/processes.h"
#include "core/tensor.h"
#include "hunt/plan.h"

namespace gth::models {

// One frame's outputs: named float arrays (names are each network's, e.g. VGGT's "depth"; the
// aggregator or decoder layers a test asks to keep are KeptLayerName(layer)).
struct FrameRecord {
  int frame = -1;
  std::map<std::string, Tensor> arrays;
};
std::string KeptLayerName(int layer);

// A network's streamer as the frame pass drives it.
class FrameStreamer {
 public:
  virtual ~FrameStreamer() = default;
  // Anchor pass: images [K, 3, H, W] of the plan's anchors, in order; fills the anchor cache.
  virtual std::vector<FrameRecord> RunAnchors(const Tensor& images) = 0;
  // Frame pass: images [B, 3, H, W] of `frames` (ascending, no anchor), against the cache.
  virtual std::vector<FrameRecord> RunFrames(const std::vector<int>& frames,
                                             const Tensor& images) = 0;
  // Per global layer: the anchors' kept keys | values (empty for layers that do not attend to
  // them). AllocateAnchorCache gives every tensor its final shape, so that another process can
  // receive the cache instead of running the anchor pass.
  virtual std::vector<Tensor>& anchor_cache() = 0;
  virtual void AllocateAnchorCache() = 0;
};

// Where the finished frames go, and which are finished already.
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void Save(const FrameRecord& frame) = 0;
  // Whether an earlier run left frame f (it is not computed again).
  virtual bool Has(int frame) const { return false; }
  // Frames held now, by every process writing here (the progress of an MPI job).
  virtual int CountFrames() const = 0;
};

// Keeps every frame in memory (tests, gth-run).
class FramesInMemory : public FrameSink {
 public:
  void Save(const FrameRecord& frame) override { frames_[frame.frame] = frame; }
  int CountFrames() const override { return static_cast<int>(frames_.size()); }
  // Array `name` of frames 0..frames-1 stacked [frames, ...] (empty when no frame has it).
  Tensor Stacked(const std::string& name, int64_t frames) const;

 private:
  std::map<int, FrameRecord> frames_;
};

struct FramePassOptions {
  int batch = 1;  // frames per batch of the frame pass; <= 0: all of a process's frames at once
  const Processes* processes = nullptr;  // the ranks sharing the pass; null: this process alone
  // On rank 0: (frames done, frames to do) of the frame pass, (0, frames) before the anchor pass.
  std::function<void(int done, int total)> progress;
};

struct FramePassStats {
  std::map<std::string, double> phase_seconds;  // anchor_pass, broadcast, frame_pass
  int batch = 0;                                // frames per batch as run
  int ranks = 1;
  int frames_resumed = 0;  // frames the sink held already
  int64_t anchor_cache_bytes = 0;
};

// Runs both phases for `frames` frames; `images(frames)` gives [B, 3, H, W] for a list of frames.
// Rank 0 runs the anchor pass; every rank then runs its share of the frames the sink does not
// hold (rank 0 decides which, so ranks agree) and saves them; returns after every rank finished.
FramePassStats RunFramePass(int frames,
                            const std::function<Tensor(const std::vector<int>&)>& images,
                            const hunt::StreamPlan& plan,
                            FrameStreamer* streamer,
                            FrameSink* sink,
                            const FramePassOptions& options);

// Root's ints to every rank.
void BroadcastInts(const Processes& processes, std::vector<int>* values);

}  // namespace gth::models
