#include "sfm/networks.h"

#include "core/check.h"
#include "core/timer.h"
#include "sfm/checkpoint.h"
#include "models/frame_pass.h"
#include "models/frame_rows.h"
#include "models/pi3.h"
#include "models/pi3_stream.h"
#include "models/vggt.h"
#include "models/vggt_memory.h"
#include "models/vggt_stream.h"
#include "sfm/descriptors.h"
#include "sfm/cameras.h"
#include "sfm/pi3_predictions.h"

namespace gth::sfm {

const char* NetworkName(NetworkKind kind) { return kind == NetworkKind::kVggt ? "vggt" : "pi3"; }

int GlobalLayerCount(NetworkKind kind) { return kind == NetworkKind::kPi3 ? 18 : 24; }

namespace {

// Frames [first, first + n).
std::vector<int> Range(int first, int n) {
  std::vector<int> r(n);
  for (int i = 0; i < n; ++i) r[i] = first + i;
  return r;
}

}  // namespace

Tensor FrameSource::All() const { return load(Range(0, static_cast<int>(frames))); }

namespace {

// The DINO fallback needs every frame's descriptor before the anchors are known: in a streamed
// pass the encoder runs over the frames in chunks first, keeping only the pooled descriptors
// (memory stays flat), and runs again per batch in the frame pass.
Eigen::MatrixXf ChunkedDinoDescriptors(const std::function<Tensor(const Tensor& images)>& encoder,
                                       const FrameSource& src) {
  constexpr int kChunk = 8;
  const int s = static_cast<int>(src.frames);
  Eigen::MatrixXf out;
  for (int f0 = 0; f0 < s; f0 += kChunk) {
    const int n = std::min(kChunk, s - f0);
    const Eigen::MatrixXf d = PooledDescriptors(encoder(src.load(Range(f0, n))));
    if (out.size() == 0) out.resize(s, d.cols());
    out.middleRows(f0, n) = d;
  }
  return out;
}

// The stream plan when the planner's options allow one, or nullopt (layer-major). Rank 0 first
// computes the DINO descriptors when they are the frames' descriptors (`encoder`: the network's
// patch tokens of a chunk of frames), and sends the anchors to the other ranks.
std::optional<hunt::StreamPlan> StreamPlanFor(const FrameSource& src, const hunt::TokenGrid& grid, int layers,
                                              const std::function<Tensor(const Tensor&)>& encoder,
                                              hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                                              const Processes& ps) {
  // Everything but the anchors' being shared is known before the descriptors.
  const Eigen::MatrixXf all_alike = Eigen::MatrixXf::Ones(grid.frames, grid.frames);
  std::optional<hunt::StreamPlan> plan = hunt::MakeStreamPlan(planner->options(), all_alike, layers, grid);
  if (!plan) return std::nullopt;
  if (ps.is_root()) {
    if (o.on_dino_descriptors && planner->similarity().size() == 0)
      o.on_dino_descriptors(ChunkedDinoDescriptors(encoder, src));
    plan = hunt::MakeStreamPlan(planner->options(), planner->similarity(), layers, grid);
  }
  models::BroadcastInts(ps, &plan->anchors);
  if (o.checkpoint && ps.is_root()) o.checkpoint->MatchAnchors(plan->anchors);
  return plan;
}

// The frame pass (models/frame_pass.h) into the checkpoint folder, over the ranks.
void RunFramePass(const FrameSource& src, const hunt::StreamPlan& plan, models::FrameStreamer* streamer,
                  const NetworkRunOptions& o, const Processes& ps, NetworkRunStats* stats) {
  GTH_CHECK(o.checkpoint) << "a streamed pass keeps its frames in a checkpoint folder";
  models::FramePassOptions pass;
  pass.batch = o.batch;
  pass.processes = &ps;
  pass.progress = o.progress;
  const models::FramePassStats st =
      models::RunFramePass(static_cast<int>(src.frames), src.load, plan, streamer, o.checkpoint, pass);
  stats->phase_seconds = st.phase_seconds;
  stats->execution = "streamed";
  stats->batch = st.batch;
  stats->anchor_cache_bytes = st.anchor_cache_bytes;
  stats->ranks = st.ranks;
  stats->frames_resumed = st.frames_resumed;
}

// Frame f's record from the checkpoint, checked to hold `arrays` with these element counts.
FrameRecord LoadChecked(const FrameCheckpoint& checkpoint, int f, const std::map<std::string, int64_t>& arrays) {
  FrameRecord r = checkpoint.Load(f);
  for (const auto& [name, numel] : arrays) {
    auto it = r.arrays.find(name);
    GTH_USER_CHECK(it != r.arrays.end() && it->second.numel() == numel)
        << checkpoint.dir().string() << ": frame " << f << "'s results do not match this run (" << name << ")";
  }
  return r;
}

class VggtNetwork : public Network {
 public:
  VggtNetwork(const std::string& weights, const std::string& config, bool bf16)
      : source_(models::OpenSafetensorsSource(weights)),
        model_(models::VggtModel::Load(config.empty() ? models::VggtConfig() : models::VggtConfig::FromJsonFile(config),
                                       *source_, bf16)) {}
  NetworkKind kind() const override { return NetworkKind::kVggt; }
  int global_layers() const override { return model_.config().aggregator.depth; }
  nn::BlockConfig block_config() const override {
    const auto& a = model_.config().aggregator;
    return nn::BlockConfig{a.num_heads, a.eps, a.eps};
  }
  int64_t parameter_count() const override { return model_.parameter_count(); }
  bool can_retain_on_disk() const override { return true; }
  std::optional<int64_t> EstimateStreamedPeakBytes(int64_t s, int64_t h, int64_t w, const hunt::HuntOptions& options,
                                                   int batch) const override {
    const std::optional<hunt::StreamPlan> plan = hunt::MakeStreamPlan(
        options, Eigen::MatrixXf::Ones(s, s), model_.config().aggregator.depth, Grid(s, h, w));
    if (!plan) return std::nullopt;
    return models::EstimateVggtStreamedMemory(model_.config(), s, static_cast<int64_t>(plan->anchors.size()), batch, h,
                                              w, models::AnchorCacheBytes(model_.config(), *plan, h, w, model_.bf16()),
                                              model_.weight_bytes());
  }
  int64_t RetainedBytes(int64_t s, int64_t h, int64_t w) const override {
    return models::VggtRetainedBytes(model_.config(), s, h, w);
  }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    return models::EstimateVggtMemory(model_.config(), s, h, w, kv_rows, 0,
                                      model_.weight_bytes(), disk)
        .total;
  }
  FramePredictions Run(const FrameSource& src, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       NetworkRunStats* stats, std::vector<Notice>* warnings) const override {
    const Processes single;
    const Processes& ps = o.processes ? *o.processes : single;
    const std::optional<hunt::StreamPlan> plan =
        o.stream ? StreamPlanFor(
                       src, Grid(src.frames, src.height, src.width), model_.config().aggregator.depth,
                       [&](const Tensor& images) { return models::RunDino(model_, images); }, planner, o, ps)
                 : std::nullopt;
    GTH_CHECK(plan || ps.size() == 1) << "a layer-major pass runs in one process";
    if (plan) return RunStreamed(src, *plan, planner, o, ps, stats, warnings);
    models::VggtRunOptions run;
    run.run_point = o.point_map;
    run.retain = o.retain;
    run.spill_dir = o.spill_dir;
    if (o.on_dino_descriptors && planner->similarity().size() == 0)
      run.on_patch_tokens = [&](const Tensor& tokens) { o.on_dino_descriptors(PooledDescriptors(tokens)); };
    run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                     const nn::Rope2d& rope, const int32_t* pos) {
      return planner->Plan(layer, g, x, bw, rope, pos);
    };
    if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
    const models::VggtOutputs pred = models::RunVggt(model_, src.All(), run);
    stats->seconds = pred.seconds;
    FramePredictions fp = Predictions(src, pred.pose_enc, warnings);
    fp.depth = pred.depth;
    fp.depth_conf = pred.depth_conf;
    fp.world_points = pred.world_points;
    fp.points_conf = pred.world_points_conf;
    return fp;
  }

 private:
  FramePredictions Predictions(const FrameSource& src, const Tensor& pose_enc, std::vector<Notice>* warnings) const {
    FramePredictions fp;
    fp.width = static_cast<int>(src.width);
    fp.height = static_cast<int>(src.height);
    fp.cameras = DecodePoseEncoding(pose_enc, fp.width, fp.height, warnings);
    return fp;
  }

  // The anchor and frame passes (RunFramePass), then, on rank 0, the camera head over every
  // frame's token, read back in frame order; the maps stay in the checkpoint, read one frame at
  // a time while the model is built.
  FramePredictions RunStreamed(const FrameSource& src, const hunt::StreamPlan& plan,
                               hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o, const Processes& ps,
                               NetworkRunStats* stats, std::vector<Notice>* warnings) const {
    const int s = static_cast<int>(src.frames);
    models::VggtStreamOptions so;
    so.run_point = o.point_map;
    models::VggtStreamer streamer(model_, plan, src.height, src.width, so);
    RunFramePass(src, plan, &streamer, o, ps, stats);
    stats->seconds = streamer.seconds();
    if (!ps.is_root()) return FramePredictions();
    Timer t;
    planner->RecordStream(plan, Grid(s, src.height, src.width));
    const int64_t hw = src.height * src.width;
    std::map<std::string, int64_t> arrays{{"camera_token", 2 * model_.config().aggregator.embed_dim},
                                          {"depth", hw},
                                          {"depth_conf", hw}};
    if (o.point_map) arrays["world_points"] = 3 * hw;
    const FrameCheckpoint& checkpoint = *o.checkpoint;
    Tensor camera_tokens;
    for (int f = 0; f < s; ++f)
      models::ScatterFrame(LoadChecked(checkpoint, f, arrays).arrays.at("camera_token"), &camera_tokens, f, s);
    const std::vector<Tensor> pose_enc = streamer.RunCameraHead(camera_tokens);
    stats->seconds["camera_head"] = streamer.seconds().at("camera_head");
    stats->phase_seconds["camera_head"] = t.Seconds();
    FramePredictions fp = Predictions(src, pose_enc.back(), warnings);
    fp.load_maps = [&checkpoint, arrays](int f) {
      FrameRecord r = LoadChecked(checkpoint, f, arrays);
      return FrameMaps{std::move(r.arrays["depth"]), std::move(r.arrays["depth_conf"]),
                       std::move(r.arrays["world_points"]), std::move(r.arrays["world_points_conf"])};
    };
    return fp;
  }

  hunt::TokenGrid Grid(int64_t frames, int64_t h, int64_t w) const {
    hunt::TokenGrid grid;
    grid.frames = frames;
    grid.patch_h = h / model_.config().patch_size;
    grid.patch_w = w / model_.config().patch_size;
    grid.patch_start = model_.config().patch_start();
    return grid;
  }

  std::unique_ptr<models::WeightSource> source_;
  models::VggtModel model_;
};

class Pi3Network : public Network {
 public:
  Pi3Network(const std::string& weights, const std::string& config, bool bf16)
      : source_(models::OpenSafetensorsSource(weights)),
        model_(models::Pi3Model::Load(config.empty() ? models::Pi3Config() : models::Pi3Config::FromJsonFile(config),
                                      *source_)) {
    GTH_USER_CHECK(!bf16) << "--bf16 is implemented for VGGT only";
  }
  NetworkKind kind() const override { return NetworkKind::kPi3; }
  int global_layers() const override { return model_.config().num_global_layers(); }
  nn::BlockConfig block_config() const override {
    const auto& d = model_.config().decoder;
    return nn::BlockConfig{d.num_heads, d.eps, d.qk_norm_eps};
  }
  int64_t parameter_count() const override { return model_.parameter_count(); }
  bool can_retain_on_disk() const override { return false; }
  std::optional<int64_t> EstimateStreamedPeakBytes(int64_t s, int64_t h, int64_t w, const hunt::HuntOptions& options,
                                                   int batch) const override {
    const std::optional<hunt::StreamPlan> plan = hunt::MakeStreamPlan(
        options, Eigen::MatrixXf::Ones(s, s), model_.config().num_global_layers(), Grid(s, h, w));
    if (!plan) return std::nullopt;
    // As for the layer-major estimate: VGGT's at Pi3's parameter count bounds Pi3's.
    return models::EstimateVggtStreamedMemory(models::VggtConfig(), s, static_cast<int64_t>(plan->anchors.size()), batch,
                                              h, w, models::Pi3AnchorCacheBytes(model_.config(), *plan, h, w),
                                              parameter_count() * 4);
  }
  int64_t RetainedBytes(int64_t, int64_t, int64_t) const override { return 0; }
  int64_t EstimatePeakBytes(int64_t s, int64_t h, int64_t w, int64_t kv_rows, bool disk) const override {
    // Pi3 keeps two decoder layers of width C (VGGT: four of 2C), so VGGT's estimate at Pi3's
    // parameter count is an upper bound.
    return models::EstimateVggtMemory(models::VggtConfig(), s, h, w, kv_rows, 0, parameter_count() * 4, false).total;
  }
  FramePredictions Run(const FrameSource& src, hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o,
                       NetworkRunStats* stats, std::vector<Notice>* warnings) const override {
    const Processes single;
    const Processes& ps = o.processes ? *o.processes : single;
    const std::optional<hunt::StreamPlan> plan =
        o.stream ? StreamPlanFor(
                       src, Grid(src.frames, src.height, src.width), model_.config().num_global_layers(),
                       [&](const Tensor& images) {
                         return models::RunDinoEncoder(model_.encoder(), model_.encoder_spec(), images);
                       },
                       planner, o, ps)
                 : std::nullopt;
    GTH_CHECK(plan || ps.size() == 1) << "a layer-major pass runs in one process";
    if (plan) return RunStreamed(src, *plan, planner, o, ps, stats, warnings);
    models::Pi3RunOptions run;
    if (o.on_dino_descriptors)
      run.on_patch_tokens = [&](const Tensor& tokens) { o.on_dino_descriptors(PooledDescriptors(tokens)); };
    run.global_attention = [planner](int layer, const hunt::TokenGrid& g, const Tensor& x, const nn::BlockWeights& bw,
                                     const nn::Rope2d& rope, const int32_t* pos) {
      return planner->Plan(layer, g, x, bw, rope, pos);
    };
    if (o.progress) run.progress = [&](const std::string&, int step, int total) { o.progress(step, total); };
    models::Pi3Outputs pred = models::RunPi3(model_, src.All(), run);
    stats->seconds = pred.seconds;
    Pi3ConversionOptions conversion;
    conversion.content = o.geometry;
    return Pi3ToFramePredictions(pred, conversion, warnings);
  }

 private:
  hunt::TokenGrid Grid(int64_t frames, int64_t h, int64_t w) const { return models::Pi3Grid(model_.config(), frames, h, w); }

  // The anchor and frame passes (RunFramePass); Pi3's heads are per frame, so rank 0 only
  // converts each frame's outputs (its intrinsics fit) as the model builder reads them.
  FramePredictions RunStreamed(const FrameSource& src, const hunt::StreamPlan& plan,
                               hunt::GlobalAttentionPlanner* planner, const NetworkRunOptions& o, const Processes& ps,
                               NetworkRunStats* stats, std::vector<Notice>* warnings) const {
    const int s = static_cast<int>(src.frames);
    models::Pi3Streamer streamer(model_, plan, src.height, src.width, {});
    RunFramePass(src, plan, &streamer, o, ps, stats);
    stats->seconds = streamer.seconds();
    if (!ps.is_root()) return FramePredictions();
    planner->RecordStream(plan, Grid(s, src.height, src.width));
    const int64_t h = src.height, w = src.width;
    const FrameCheckpoint& checkpoint = *o.checkpoint;
    const std::vector<image::ImageGeometry> geometry = o.geometry;
    // Frame f alone through the conversion (sfm/pi3_predictions.h).
    auto convert = [&checkpoint, geometry, h, w](int f, std::vector<Notice>* messages) {
      FrameRecord r = LoadChecked(checkpoint, f, {{"local_points", 3 * h * w}, {"points", 3 * h * w},
                                                  {"conf", h * w}, {"camera_pose", 16}});
      Pi3ConversionOptions conversion;
      if (!geometry.empty()) conversion.content = {geometry[f]};
      conversion.first_frame = f;
      return Pi3ToFramePredictions(r.arrays["local_points"].Reshape({1, h, w, 3}), r.arrays["points"].Reshape({1, h, w, 3}),
                                   r.arrays["conf"].Reshape({1, h, w}), r.arrays["camera_pose"].Reshape({1, 4, 4}),
                                   conversion, messages);
    };
    FramePredictions fp;
    fp.width = static_cast<int>(w);
    fp.height = static_cast<int>(h);
    for (int f = 0; f < s; ++f) fp.cameras.push_back(convert(f, warnings).cameras[0]);
    fp.load_maps = [convert, h, w](int f) {
      FramePredictions one = convert(f, nullptr);
      return FrameMaps{one.depth.Reshape({h, w}), one.depth_conf.Reshape({h, w}), one.world_points.Reshape({h, w, 3}),
                       one.points_conf.Reshape({h, w})};
    };
    return fp;
  }

  std::unique_ptr<models::WeightSource> source_;
  models::Pi3Model model_;
};

}  // namespace

std::unique_ptr<Network> LoadNetwork(NetworkKind kind, const std::string& weights, const std::string& config, bool bf16) {
  if (kind == NetworkKind::kPi3) return std::make_unique<Pi3Network>(weights, config, bf16);
  return std::make_unique<VggtNetwork>(weights, config, bf16);
}

}  // namespace gth::sfm
