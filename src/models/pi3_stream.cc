#include "models/pi3_stream.h"

#include <algorithm>
#include <cstring>

#include "core/check.h"
#include "models/frame_rows.h"
#include "core/timer.h"
#include "nn/gemm.h"

namespace gth::models {

Pi3Streamer::Pi3Streamer(const Pi3Model& model, const hunt::StreamPlan& plan, int64_t height, int64_t width,
                         Pi3StreamOptions options)
    : m_(model), plan_(plan), o_(std::move(options)), h_(height), w_(width) {
  GTH_CHECK_EQ(static_cast<int>(plan_.kinds.size()), model.config().num_global_layers());
  GTH_CHECK(!plan_.anchors.empty() && std::is_sorted(plan_.anchors.begin(), plan_.anchors.end()))
      << "stream plan: the anchors must be ascending";
  cache_.resize(plan_.kinds.size());
}

std::vector<FrameRecord> Pi3Streamer::RunAnchors(const Tensor& images) {
  return Run(plan_.anchors, images, /*capture=*/true);
}

std::vector<FrameRecord> Pi3Streamer::RunFrames(const std::vector<int>& frames, const Tensor& images) {
  for (int f : frames)
    GTH_CHECK(!std::binary_search(plan_.anchors.begin(), plan_.anchors.end(), f)) << "frame " << f << " is an anchor";
  return Run(frames, images, /*capture=*/false);
}

void Pi3Streamer::AllocateAnchorCache() {
  cache_ = hunt::AllocateAnchorCache(plan_, Pi3Grid(m_.config(), 1, h_, w_).tokens_per_frame(), m_.config().decoder.embed_dim,
                                     /*packed_heads=*/0);
}

std::vector<FrameRecord> Pi3Streamer::Run(const std::vector<int>& frames, const Tensor& images, bool capture) {
  const int64_t b = static_cast<int64_t>(frames.size());
  GTH_CHECK(images.ndim() == 4 && images.dim(0) == b && images.dim(2) == h_ && images.dim(3) == w_)
      << "streamed batch: " << ShapeToString(images.shape()) << " for " << b << " frames of " << w_ << "x" << h_;
  const TokenGrid g = Pi3Grid(m_.config(), b, h_, w_);
  Pi3Outputs batch;
  Timer timer;
  int64_t f0 = nn::FlopCount();
  const Tensor patch_tokens = RunDinoEncoder(m_.encoder(), m_.encoder_spec(), images);
  out_.seconds["encoder"] += timer.Seconds();
  out_.flops["encoder"] += nn::FlopCount() - f0;
  timer.Restart();
  f0 = nn::FlopCount();
  Pi3DecoderHooks hooks;
  hooks.keep_layers = o_.keep_layers;
  hooks.global_layout = [&](int global, const Tensor&, const nn::BlockWeights&, const nn::Rope2d&, const int32_t*) {
    return hunt::StreamLayout(plan_, global, g, capture, &cache_[global], /*packed_heads=*/0);
  };
  std::map<int, Tensor> kept;
  const Tensor features = RunPi3Decoder(m_, g, patch_tokens, hooks, &kept);
  out_.seconds["decoder"] += timer.Seconds();
  out_.flops["decoder"] += nn::FlopCount() - f0;
  RunPi3Heads(m_, g, features, o_.run_points, o_.run_conf, o_.run_camera, &batch);
  for (const auto& [stage, sec] : batch.seconds) out_.seconds[stage] += sec;
  for (const auto& [stage, n] : batch.flops) out_.flops[stage] += n;
  std::vector<FrameRecord> out(b);
  for (int64_t i = 0; i < b; ++i) {
    FrameRecord& r = out[i];
    r.frame = frames[i];
    r.arrays = {{"local_points", FrameOf(batch.local_points, i)},
                {"points", FrameOf(batch.points, i)},
                {"conf", FrameOf(batch.conf, i)},
                {"camera_pose", FrameOf(batch.camera_poses, i)}};
    for (const auto& [layer, t] : kept) r.arrays[KeptLayerName(layer)] = FrameOf(t, i);
  }
  return out;
}

int64_t Pi3AnchorCacheBytes(const Pi3Config& c, const hunt::StreamPlan& plan, int64_t height, int64_t width) {
  return hunt::AnchorCacheBytes(plan, Pi3Grid(c, 1, height, width).tokens_per_frame(), c.decoder.embed_dim,
                                /*packed_heads=*/0);
}

Pi3Outputs RunPi3Streamed(const Pi3Model& model, const Tensor& images, const hunt::StreamPlan& plan,
                          const Pi3StreamOptions& o, const FramePassOptions& pass) {
  GTH_CHECK_EQ(images.ndim(), 4);
  const int64_t s = images.dim(0);
  Pi3Streamer streamer(model, plan, images.dim(2), images.dim(3), o);
  FramesInMemory frames;
  RunFramePass(
      static_cast<int>(s), [&](const std::vector<int>& f) { return GatherFrames(images, f); }, plan, &streamer,
      &frames, pass);
  Pi3Outputs out;
  out.grid = Pi3Grid(model.config(), s, images.dim(2), images.dim(3));
  out.local_points = frames.Stacked("local_points", s);
  out.points = frames.Stacked("points", s);
  out.conf = frames.Stacked("conf", s);
  out.camera_poses = frames.Stacked("camera_pose", s);
  for (int layer : o.keep_layers) out.decoder_layers[layer] = frames.Stacked(KeptLayerName(layer), s);
  out.seconds = streamer.seconds();
  out.flops = streamer.flops();
  return out;
}

}  // namespace gth::models
