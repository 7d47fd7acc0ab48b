#include "models/frame_pass.h"

#include <algorithm>

#include "core/check.h"
#include "core/timer.h"
#include "models/frame_rows.h"

namespace gth::models {

std::string KeptLayerName(int layer) { return "layer_" + std::to_string(layer); }

Tensor FramesInMemory::Stacked(const std::string& name, int64_t s) const {
  Tensor out;
  for (const auto& [f, record] : frames_) {
    auto it = record.arrays.find(name);
    if (it != record.arrays.end()) ScatterFrame(it->second, &out, f, s);
  }
  return out;
}

void BroadcastInts(const Processes& ps, std::vector<int>* v) {
  int64_t n = static_cast<int64_t>(v->size());
  ps.Broadcast(&n, sizeof(n));
  v->resize(static_cast<size_t>(n));
  ps.Broadcast(v->data(), n * static_cast<int64_t>(sizeof(int)));
}

FramePassStats RunFramePass(int s,
                            const std::function<Tensor(const std::vector<int>&)>& images,
                            const hunt::StreamPlan& plan,
                            FrameStreamer* streamer,
                            FrameSink* sink,
                            const FramePassOptions& o) {
  const Processes single;
  const Processes& ps = o.processes ? *o.processes : single;
  const int anchors = static_cast<int>(plan.anchors.size());
  GTH_CHECK(anchors > 0 && plan.anchors.back() < s)
      << "frame pass: the anchors must be frames of the sequence";
  auto keep = [&](const std::vector<FrameRecord>& frames) {
    for (const FrameRecord& f : frames) sink->Save(f);
  };
  FramePassStats stats;
  // 1. Anchor pass (rank 0), and its cache to every rank.
  Timer t;
  if (ps.is_root()) {
    if (o.progress) o.progress(0, s);
    keep(streamer->RunAnchors(images(plan.anchors)));
  } else {
    streamer->AllocateAnchorCache();
  }
  stats.phase_seconds["anchor_pass"] = t.Seconds();
  t.Restart();
  for (Tensor& kv : streamer->anchor_cache())
    ps.Broadcast(kv.data(), kv.numel() * static_cast<int64_t>(sizeof(float)));
  stats.phase_seconds["broadcast"] = t.Seconds();
  // 2. Frame pass over the frames still to do, dealt round-robin.
  t.Restart();
  std::vector<int> todo;
  if (ps.is_root())
    for (int f = 0; f < s; ++f)
      if (!std::binary_search(plan.anchors.begin(), plan.anchors.end(), f) && !sink->Has(f))
        todo.push_back(f);
  BroadcastInts(ps, &todo);
  stats.frames_resumed = s - anchors - static_cast<int>(todo.size());
  std::vector<int> mine;
  for (size_t i = ps.rank(); i < todo.size(); i += ps.size()) mine.push_back(todo[i]);
  const size_t batch =
      o.batch > 0 ? static_cast<size_t>(o.batch) : std::max<size_t>(1, mine.size());
  const int total = static_cast<int>(todo.size());
  Timer since_listing;
  for (size_t b0 = 0; b0 < mine.size(); b0 += batch) {
    const std::vector<int> frames(mine.begin() + b0,
                                  mine.begin() + std::min(mine.size(), b0 + batch));
    keep(streamer->RunFrames(frames, images(frames)));
    if (!o.progress || !ps.is_root()) continue;
    if (ps.size() == 1) {
      o.progress(static_cast<int>(b0 + frames.size()), total);
    } else if (since_listing.Seconds() >= 5 || b0 + batch >= mine.size()) {
      // Every rank's frames, as the shared sink shows them: a listing is O(N), so at most one
      // every 5 s.
      o.progress(std::min(sink->CountFrames() - anchors - stats.frames_resumed, total), total);
      since_listing.Restart();
    }
  }
  ps.Barrier();
  stats.phase_seconds["frame_pass"] = t.Seconds();
  stats.batch = o.batch > 0 ? o.batch : s - anchors;
  stats.anchor_cache_bytes = TotalBytes(streamer->anchor_cache());
  stats.ranks = ps.size();
  return stats;
}

}  // namespace gth::models
