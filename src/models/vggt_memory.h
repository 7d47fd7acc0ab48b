// Peak-memory estimate of a VGGT forward pass (our engine's buffers, not PyTorch's), so a run
// that cannot fit is refused before it starts. The terms follow RunVggt's allocations; the
// benchmark compares the estimate with the measured peak RSS (docs/performance.md).
#pragma once

#include <cstdint>

#include "models/vggt_config.h"

namespace gth::models {

struct VggtMemoryEstimate {
  int64_t weights = 0;     // bound tensors as float32 (mapped F32 pages count once touched)
  int64_t inputs = 0;      // the image tensor
  int64_t aggregator = 0;  // tokens, kept layers, the largest block's temporaries
  int64_t heads = 0;       // kept layers, head outputs, the DPT heads' workspace
  // weights + inputs + max(aggregator, heads without their workspace) + the workspace + runtime:
  // the aggregator's small temporaries stay on the heap when the heads start (measured at S=1:
  // resident memory after the aggregator stays at its peak), so the heads' workspace comes on top
  // of the larger phase; the large token arrays are given back.
  int64_t total = 0;
};

// kv_rows: the most K/V rows any global layer computes (S*P dense; min(K,S)*P with anchors).
// retained_on_disk: the heads' layers go through a temporary file (LayerStore::Backend::kDisk).
// Bytes of the aggregator layers the heads read, for every frame (what LayerStore's kDisk backend
// writes to its temporary file).
int64_t VggtRetainedBytes(const VggtConfig& config, int64_t frames, int64_t height, int64_t width,
                          int extra_kept_layers = 0);

VggtMemoryEstimate EstimateVggtMemory(const VggtConfig& config, int64_t frames, int64_t height, int64_t width,
                                      int64_t kv_rows, int extra_kept_layers, int64_t weight_bytes,
                                      bool retained_on_disk = false);

// Peak of a frame-streamed pass (vggt_stream.h): the weights, the anchor cache, the frames in
// flight at once (the anchor pass's `anchors`, or a batch of the frame pass, whichever is more),
// and every frame's camera token: the input images are made batch by batch and each batch's
// outputs leave with it (gth-sfm writes them to its checkpoint folder).
int64_t EstimateVggtStreamedMemory(const VggtConfig& config, int64_t frames, int64_t anchors, int64_t batch,
                                   int64_t height, int64_t width, int64_t anchor_cache_bytes, int64_t weight_bytes);

}  // namespace gth::models
