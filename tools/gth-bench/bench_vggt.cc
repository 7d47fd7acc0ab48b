// VGGT benchmarks: the whole model per stage, one global block (dense vs token selection), and
// GEMM rates at the transformer's shapes.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <random>
#include <memory>
#include <string>

#include "bench_common.h"
#include "core/memory.h"
#include "core/timer.h"
#include "hunt/plan.h"
#include "models/vggt.h"
#include "models/vggt_heads.h"
#include "models/vggt_memory.h"
#include "models/frame_pass.h"
#include "models/frame_rows.h"
#include "models/vggt_stream.h"
#include "models/weights.h"
#include "nn/attention.h"
#include "nn/gemm.h"
#include "nn/linear_bf16.h"

namespace gth::bench {

namespace {

using gth::Tensor;

struct VggtBenchOptions {
  std::vector<int> frames{1, 2};
  int width = 518, height = 392;
  std::string config;
  bool heads = true;
  bool bf16 = false;
  bool hunt = false;  // the paper's plan; otherwise dense
  int k = 25, sigma = 3;
  bool retain_disk = false;
  bool estimate_only = false;  // print the memory estimate per S, run nothing
  bool layer_major = false;    // --hunt: layer by layer instead of frame-streamed
  int batch = 1;               // frames per batch of the streamed frame pass
};

// Normal(0, sigma) values, fixed by the seed (attention's cost is the same for any values; its
// bf16 error is measured on spread-out scores, as real ones are).
Tensor Gaussian(const gth::Shape& shape, float sigma, unsigned seed) {
  Tensor t = Tensor::Empty(shape);
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, sigma);
  for (int64_t i = 0; i < t.numel(); ++i) t[i] = normal(rng);
  return t;
}

// Synthetic input frames (a fixed pattern; the cost does not depend on the pixels).
Tensor SyntheticImages(int64_t n, int64_t h, int64_t w) {
  Tensor images = Tensor::Full({n, 3, h, w}, 0.5f);
  for (int64_t i = 0; i < images.numel(); i += 11) images[i] = 0.2f;
  return images;
}

// Keeps only each frame's camera token (gth-sfm writes the frames to its checkpoint folder), so
// that the memory measured is the frame pass's own.
class CameraTokensOnly : public gth::models::FrameSink {
 public:
  explicit CameraTokensOnly(int frames) : frames_(frames) {}
  void Save(const gth::models::FrameRecord& frame) override {
    ++saved_;
    auto it = frame.arrays.find("camera_token");
    if (it != frame.arrays.end()) gth::models::ScatterFrame(it->second, &tokens_, frame.frame, frames_);
  }
  int CountFrames() const override { return saved_; }
  const Tensor& tokens() const { return tokens_; }

 private:
  int frames_, saved_ = 0;
  Tensor tokens_;
};

// The streamed frame pass as gth-sfm runs it (models/frame_pass.h), inputs made batch by batch.
gth::models::VggtOutputs RunStreamedBench(const gth::models::VggtModel& model, const gth::hunt::StreamPlan& plan, int s,
                                          const VggtBenchOptions& o) {
  gth::models::VggtStreamOptions so;
  so.run_camera = so.run_depth = so.run_point = o.heads;
  gth::models::VggtStreamer streamer(model, plan, o.height, o.width, so);
  CameraTokensOnly sink(s);
  gth::models::FramePassOptions pass;
  pass.batch = o.batch;
  const gth::models::FramePassStats stats = gth::models::RunFramePass(
      s, [&](const std::vector<int>& f) { return SyntheticImages(static_cast<int64_t>(f.size()), o.height, o.width); },
      plan, &streamer, &sink, pass);
  gth::models::VggtOutputs out;
  if (o.heads) out.pose_enc = streamer.RunCameraHead(sink.tokens()).back();
  out.seconds = streamer.seconds();
  out.flops = streamer.flops();
  out.anchor_cache_bytes = stats.anchor_cache_bytes;
  return out;
}

int BenchVggt(const VggtBenchOptions& o) {
  gth::models::VggtConfig config =
      o.config.empty() ? gth::models::VggtConfig() : gth::models::VggtConfig::FromJsonFile(o.config);
  auto source = gth::models::SyntheticSource();
  gth::Timer load;
  auto model = gth::models::VggtModel::Load(config, *source, o.bf16);
  std::printf("VGGT architecture: DINO %d x %d-d, aggregator %d x 2 x %d-d, camera head %d-d, DPT %d features "
              "(synthetic weights generated in %.1f s)\n",
              config.dino.depth, config.dino.embed_dim, config.aggregator.depth, config.aggregator.embed_dim,
              config.camera_head.dim_in, config.dpt.features, load.Seconds());
  std::printf("global attention: %s; %s\n",
              o.hunt ? ("token selection, paper plan K=" + std::to_string(o.k) + ", sigma=" +
                        std::to_string(o.sigma) + ", l_local=2, l_sample=9")
                           .c_str()
                     : "dense",
              o.hunt && !o.layer_major
                  ? ("frame-streamed, batches of " + std::to_string(o.batch) + " frame(s), outputs dropped per batch").c_str()
                  : o.retain_disk ? "layer-major, retained layers in a temporary file"
                                  : "layer-major, retained layers in memory");
  const double peak = MeasureGemmPeak(2048, 3);
  std::printf("measured GEMM peak (2048^3 sgemm, best of 3): %.1f GFLOP/s\n\n", peak);
  std::printf("%-6s %-12s %10s %10s %10s %8s %10s\n", "S", "stage", "seconds", "GFLOP", "GFLOP/s", "of peak", "s/frame");
  const gth::nn::BlockConfig bc{config.aggregator.num_heads, config.aggregator.eps, config.aggregator.eps};
  const int64_t tokens = 5 + static_cast<int64_t>(o.height / 14) * (o.width / 14);
  for (int s : o.frames) {
    gth::models::VggtRunOptions options;
    options.run_camera = options.run_depth = options.run_point = o.heads;
    if (o.retain_disk) {
      options.retain = gth::models::LayerStore::Backend::kDisk;
      options.spill_dir = std::filesystem::temp_directory_path().string();
    }
    std::unique_ptr<gth::hunt::GlobalAttentionPlanner> planner;
    if (o.hunt) {
      planner = MakePaperPlanner(s, o.k, o.sigma, config.aggregator.depth, bc);
      options.global_attention = [&](int layer, const gth::hunt::TokenGrid& g, const Tensor& x,
                                     const gth::nn::BlockWeights& w, const gth::nn::Rope2d& rope,
                                     const int32_t* pos) { return planner->Plan(layer, g, x, w, rope, pos); };
    }
    const int64_t kv_rows = (o.hunt ? std::min(o.k, s) : s) * tokens;
    const int64_t weight_bytes = model.weight_bytes();
    std::optional<gth::hunt::StreamPlan> plan;
    if (o.hunt && !o.layer_major) {
      const gth::hunt::TokenGrid grid{s, o.height / 14, o.width / 14, config.patch_start()};
      plan = gth::hunt::MakeStreamPlan(planner->options(), planner->similarity(), config.aggregator.depth, grid);
    }
    const double estimate =
        (plan ? gth::models::EstimateVggtStreamedMemory(
                    config, s, static_cast<int64_t>(plan->anchors.size()), o.batch, o.height, o.width,
                    gth::models::AnchorCacheBytes(config, *plan, o.height, o.width, o.bf16), weight_bytes)
              : gth::models::EstimateVggtMemory(config, s, o.height, o.width, kv_rows, 0, weight_bytes, o.retain_disk)
                    .total) /
        1e9;
    if (o.estimate_only) {
      std::printf("%-6d estimated peak %.2f GB\n", s, estimate);
      continue;
    }
    gth::ResetPeakRss();
    gth::Timer total;
    gth::models::VggtOutputs out = plan ? RunStreamedBench(model, *plan, s, o)
                                        : gth::models::RunVggt(model, SyntheticImages(s, o.height, o.width), options);
    const double seconds = total.Seconds();
    for (const char* stage : {"encoder", "aggregator", "camera_head", "depth_head", "point_head"}) {
      if (!out.seconds.count(stage)) continue;
      const double sec = out.seconds.at(stage), gf = out.flops.at(stage) / 1e9;
      std::printf("%-6d %-12s %10.2f %10.1f %10.1f %7.0f%% %10.3f\n", s, stage, sec, gf, gf / sec, 100 * gf / sec / peak,
                  sec / s);
    }
    const double rss = gth::PeakRssBytes() / 1e9;
    std::printf("%-6d %-12s %10.2f   %.2f s/frame   peak RSS %.2f GB, estimate %.2f GB (%+.0f%%)", s, "total",
                seconds, seconds / s, rss, estimate, 100 * (estimate - rss) / rss);
    if (plan) std::printf(", anchor cache %.3f GB", out.anchor_cache_bytes / 1e9);
    std::printf("\n\n");
    std::fflush(stdout);
  }
  return 0;
}

// One global block of VGGT-1B width on N frames: dense attention versus the layers of the default
// plan (local, strided, full anchors), time, FLOPs and memory, plus the growth exponent in N.
int BenchGlobalBlock(const std::vector<int>& frames, int dense_max, int k, int sigma) {
  const int64_t dim = 1024, hidden = 4096, ph = 28, pw = 37;
  auto source = gth::models::SyntheticSource();
  gth::models::WeightBinder binder(*source);
  gth::nn::BlockWeights w;
  const std::string p = "global_blocks.0.";
  w.norm1_w = binder.Require(p + "norm1.weight", {dim});
  w.norm1_b = binder.Require(p + "norm1.bias", {dim});
  w.qkv_w = binder.Require(p + "attn.qkv.weight", {3 * dim, dim});
  w.qkv_b = binder.Require(p + "attn.qkv.bias", {3 * dim});
  w.q_norm_w = binder.Require(p + "attn.q_norm.weight", {64});
  w.q_norm_b = binder.Require(p + "attn.q_norm.bias", {64});
  w.k_norm_w = binder.Require(p + "attn.k_norm.weight", {64});
  w.k_norm_b = binder.Require(p + "attn.k_norm.bias", {64});
  w.proj_w = binder.Require(p + "attn.proj.weight", {dim, dim});
  w.proj_b = binder.Require(p + "attn.proj.bias", {dim});
  w.ls1 = binder.Require(p + "ls1.gamma", {dim});
  w.norm2_w = binder.Require(p + "norm2.weight", {dim});
  w.norm2_b = binder.Require(p + "norm2.bias", {dim});
  w.fc1_w = binder.Require(p + "mlp.fc1.weight", {hidden, dim});
  w.fc1_b = binder.Require(p + "mlp.fc1.bias", {hidden});
  w.fc2_w = binder.Require(p + "mlp.fc2.weight", {dim, hidden});
  w.fc2_b = binder.Require(p + "mlp.fc2.bias", {dim});
  w.ls2 = binder.Require(p + "ls2.gamma", {dim});
  const gth::nn::Rope2d rope(64, 100.0f);
  const gth::nn::BlockConfig bc{16, 1e-5f, 1e-5f};
  const double peak = MeasureGemmPeak(2048, 3);
  std::printf("one global block, 1024-d, 16 heads, %lld tokens/frame (518x392), K=%d, sigma=%d; GEMM peak %.1f GFLOP/s\n\n",
              static_cast<long long>(5 + ph * pw), k, sigma, peak);
  std::printf("%-6s %-9s %10s %11s %9s %10s %12s\n", "N", "layer", "seconds", "GFLOP", "GFLOP/s", "keys/query", "extra mem MB");
  std::map<std::string, std::vector<std::pair<double, double>>> fits;
  for (int n : frames) {
    gth::hunt::TokenGrid grid{n, ph, pw, 5};
    const int64_t t = grid.num_tokens();
    Tensor x = Tensor::Full({t, dim}, 0.1f);
    for (int64_t i = 0; i < x.numel(); i += 7) x[i] = 0.3f;
    std::vector<int32_t> pos(2 * t, 0);
    for (int64_t f = 0; f < n; ++f)
      for (int64_t q = 0; q < ph * pw; ++q) {
        pos[2 * (f * grid.tokens_per_frame() + 5 + q)] = static_cast<int32_t>(q / pw + 1);
        pos[2 * (f * grid.tokens_per_frame() + 5 + q) + 1] = static_cast<int32_t>(q % pw + 1);
      }
    auto planner = MakePaperPlanner(n, k, sigma, 24, bc);
    struct Case {
      const char* name;
      int layer;  // layer of the default plan with that kind (-1: dense)
    };
    for (Case c : {Case{"local", 0}, Case{"strided", 2}, Case{"full", 9}, Case{"dense", -1}}) {
      if (c.layer < 0 && n > dense_max) {
        std::printf("%-6d %-9s %10s\n", n, c.name, "(skipped: --dense-max)");
        continue;
      }
      gth::nn::AttentionLayout layout = c.layer < 0 ? gth::nn::AttentionLayout::Dense(t)
                                                     : planner->Plan(c.layer, grid, x, w, rope, pos.data());
      Tensor y = x.Clone();
      const int64_t rss0 = gth::CurrentRssBytes();
      gth::ResetPeakRss();
      const int64_t f0 = gth::nn::FlopCount();
      gth::Timer timer;
      gth::nn::RunBlock(w, bc, layout, &rope, pos.data(), &y);
      const double sec = timer.Seconds();
      const double gf = (gth::nn::FlopCount() - f0) / 1e9;
      const double extra = (gth::PeakRssBytes() - rss0) / 1e6;
      std::printf("%-6d %-9s %10.3f %11.1f %9.1f %10lld %12.0f\n", n, c.name, sec, gf, gf / sec,
                  static_cast<long long>(layout.NumScorePairs() / t), extra);
      std::fflush(stdout);
      fits[c.name].push_back({std::log(static_cast<double>(n)), std::log(sec)});
    }
  }
  std::printf("\ngrowth exponent b in seconds ~ N^b (least squares on log-log):\n");
  for (const auto& [name, pts] : fits) {
    if (pts.size() < 2) continue;
    double mx = 0, my = 0;
    for (auto [a, b] : pts) mx += a, my += b;
    mx /= pts.size(), my /= pts.size();
    double sxy = 0, sxx = 0;
    for (auto [a, b] : pts) sxy += (a - mx) * (b - my), sxx += (a - mx) * (a - mx);
    std::printf("  %-8s %.2f\n", name.c_str(), sxy / sxx);
  }
  return 0;
}

// The attention kernel alone at VGGT-1B's width: queries of `nq` tokens against `nk` keys, in
// float32 and (where the CPU runs it) bf16, from float32 K/V as a block computes them and from
// keys and values packed once as the anchor cache holds them under --bf16; the bf16 result's
// largest deviation; best of 3. The float32 and bf16 GEMM peaks are measured in the same run.
int BenchAttention(const std::vector<int>& keys, int nq) {
  const int heads = 16, d = 64, c = heads * d;
  const double peak = MeasureGemmPeak(2048, 3);
  const bool bf16 = gth::nn::Bf16AttentionRuns(d) && gth::nn::Bf16MatmulSupported();
  const double bf16_peak = bf16 ? MeasureBf16GemmPeak(2048, 3) : 0;
  std::printf("attention, 16 heads x 64, %d queries; GEMM peak %.1f GFLOP/s float32", nq, peak);
  if (bf16) std::printf(", %.1f bf16\n", bf16_peak);
  else std::printf(" (bf16 not run: this CPU lacks AVX512-BF16)\n");
  std::printf("%8s %8s %8s %8s %8s %8s %8s %8s %8s %8s %9s\n", "keys", "f32 s", "GFLOP/s", "of peak", "bf16 s",
              "GFLOP/s", "x f32", "packed s", "GFLOP/s", "of peak", "bf16 err");
  for (int nk : keys) {
    Tensor q = Gaussian({nq, c}, 1.0f, 3), kv = Gaussian({nk, 2 * c}, 1.0f, 5);
    Tensor out({nq, c}), out_bf16({nq, c});
    gth::nn::AttentionArgs a;
    a.q = q.data();
    a.ldq = c;
    a.k = kv.data();
    a.v = kv.data() + c;
    a.ldk = a.ldv = 2 * c;
    a.ldo = c;
    a.heads = heads;
    a.head_dim = d;
    a.scale = 0.125f;
    std::vector<gth::nn::AttentionGroup> groups{{0, nq, {{0, nk}}}};
    auto time = [&](bool use_bf16, const gth::nn::PackedKv* packed, Tensor* o) {
      a.bf16 = use_bf16;
      a.packed = packed;
      a.out = o->data();
      return gth::BestSeconds(3, [&] { gth::nn::MultiHeadAttention(a, groups); });
    };
    const double sec = time(false, nullptr, &out), gf = 4.0 * nq * nk * c / 1e9;
    std::printf("%8d %8.3f %8.1f %7.0f%%", nk, sec, gf / sec, 100 * gf / sec / peak);
    if (bf16) {
      const double sb = time(true, nullptr, &out_bf16);
      Tensor storage = Tensor::Empty({gth::nn::PackedKvFloats(nk, heads, d)});
      const gth::nn::PackedKv packed = gth::nn::PackKv(kv.data(), nk, heads, d, storage.data());
      Tensor out_packed({nq, c});
      const double sp = time(true, &packed, &out_packed);
      float err = 0, scale = 0;
      for (int64_t i = 0; i < out.numel(); ++i) {
        GTH_CHECK_EQ(out_packed[i], out_bf16[i]);  // the same kernel on the same packed values
        err = std::max(err, std::fabs(out_bf16[i] - out[i]));
        scale = std::max(scale, std::fabs(out[i]));
      }
      std::printf(" %8.3f %8.1f %7.2fx %8.3f %8.1f %7.0f%% %9.1e", sb, gf / sb, sec / sb, sp, gf / sp,
                  100 * gf / sp / bf16_peak, err / scale);
    }
    std::printf("\n");
  }
  return 0;
}

// One DPT head of VGGT-1B (the depth head's shape; the point head differs only in its last 1x1
// convolution) on S frames of synthetic aggregator tokens: the heads' cost without the 5 GB model.
int BenchDpt(const std::vector<int>& frames, int width, int height) {
  const gth::models::VggtConfig config;
  auto source = gth::models::SyntheticSource();
  gth::models::WeightBinder binder(*source);
  const gth::models::DptHeadWeights head = gth::models::BindDptHead(&binder, config, "depth_head.", 2);
  const double peak = MeasureGemmPeak(2048, 3);
  std::printf("DPT head (VGGT-1B depth head, %d features), %dx%d; GEMM peak %.1f GFLOP/s\n\n", config.dpt.features,
              width, height, peak);
  std::printf("%-6s %10s %10s %10s %8s %12s\n", "S", "seconds", "GFLOP", "GFLOP/s", "of peak", "s/frame");
  const int64_t din = 2 * config.aggregator.embed_dim;
  for (int s : frames) {
    const gth::hunt::TokenGrid grid{s, height / 14, width / 14, config.patch_start()};
    Tensor tokens = Tensor::Full({grid.tokens_per_frame(), din}, 0.1f);
    for (int64_t i = 0; i < tokens.numel(); i += 13) tokens[i] = -0.4f;
    const gth::models::DptFrameInput input = [&](int, int64_t) { return tokens; };
    gth::nn::Workspace workspace;  // as a run keeps it (models/vggt_stream.h)
    gth::models::RunDptHead(head, config, input, {1, grid.patch_h, grid.patch_w, grid.patch_start}, height, width,
                            &workspace);  // warm-up: oneDNN's JIT kernels and the scratch maps
    const int64_t f0 = gth::nn::FlopCount();
    gth::Timer timer;
    gth::models::RunDptHead(head, config, input, grid, height, width, &workspace);
    const double sec = timer.Seconds(), gf = (gth::nn::FlopCount() - f0) / 1e9;
    std::printf("%-6d %10.3f %10.1f %10.1f %7.0f%% %12.3f\n", s, sec, gf, gf / sec, 100 * gf / sec / peak, sec / s);
    std::fflush(stdout);
  }
  return 0;
}

int BenchGemm() {
    const int shapes[][3] = {{1041, 3072, 1024}, {1041, 4096, 1024}, {1041, 1024, 4096}, {4096, 4096, 4096}};
    for (auto& sh : shapes) {
      std::vector<float> a(static_cast<size_t>(sh[0]) * sh[2], 0.5f), b(static_cast<size_t>(sh[1]) * sh[2], 0.25f),
          c(static_cast<size_t>(sh[0]) * sh[1]);
      const double best = gth::BestSeconds(3, [&] {
        gth::nn::Gemm(false, true, sh[0], sh[1], sh[2], 1.0f, a.data(), sh[2], b.data(), sh[2], 0.0f, c.data(), sh[1]);
      });
      std::printf("%5d x %5d x %5d: %7.1f GFLOP/s\n", sh[0], sh[1], sh[2], 2.0 * sh[0] * sh[1] * sh[2] / best / 1e9);
    }
    return 0;
}

}  // namespace

void RegisterVggtBenches(CLI::App& app, std::vector<Bench>* benches) {
  // Options live as long as the program (the parse fills them in).
  static VggtBenchOptions vo;
  struct Opts {
    bool no_heads = false;
    std::vector<int> block_frames{25, 50, 100, 200};
    int dense_max = 200, k = 25, sigma = 3;
  };
  static Opts o;
  CLI::App* vggt = app.add_subcommand("vggt", "VGGT-1B forward pass per stage (synthetic weights)");
  vggt->add_option("--frames", vo.frames, "Frame counts S to run")
      ->delimiter(',')
      ->check(kPositiveInteger);
  vggt->add_option("--width", vo.width, "Image width (multiple of 14)")->check(kPatchMultiple);
  vggt->add_option("--height", vo.height, "Image height (multiple of 14)")->check(kPatchMultiple);
  vggt->add_option("--config", vo.config, "Architecture JSON (default: VGGT-1B)");
  vggt->add_flag("--no-heads", o.no_heads, "Encoder and aggregator only");
  vggt->add_flag("--bf16", vo.bf16, "bf16 products in the transformer blocks (float32 accumulation)");
  vggt->add_flag("--hunt", vo.hunt, "Token selection with the paper's plan (default: dense)");
  vggt->add_option("--k", vo.k, "Anchor frames K (--hunt)")->check(kPositiveInteger);
  vggt->add_option("--sigma", vo.sigma, "Stride of strided layers (--hunt)")
      ->check(kPositiveInteger);
  // gth-sfm's spelling of the choice (--retain), less its auto: the bench runs what it is told.
  static std::string retain = "memory";
  vggt->add_option("--retain", retain,
                   "Keep the heads' layers in memory (default) or on disk, in a temporary file "
                   "(long sequences)")
      ->check(CLI::IsMember({"memory", "disk"}));
  vggt->add_flag("--layer-major", vo.layer_major, "With --hunt: layer by layer over all frames instead of streamed");
  vggt->add_option("--batch", vo.batch,
                   "With --hunt: frames per batch of the streamed frame pass (0 = all)")
      ->check(kNonNegativeInteger);
  vggt->add_flag("--estimate-only", vo.estimate_only, "Print the memory estimate for each S and run nothing");
  benches->push_back({vggt, [] {
                        vo.heads = !o.no_heads;
                        vo.retain_disk = retain == "disk";
                        return BenchVggt(vo);
                      }});
  CLI::App* block = app.add_subcommand("global-block", "One VGGT-1B global block: dense vs the default plan's layers");
  block->add_option("--frames", o.block_frames, "Frame counts N")
      ->delimiter(',')
      ->check(kPositiveInteger);
  block
      ->add_option("--dense-max", o.dense_max,
                   "Largest N to run dense attention for (it grows as N^2)")
      ->check(kNonNegativeInteger);
  block->add_option("--k", o.k, "Anchor frames K")->check(kPositiveInteger);
  block->add_option("--sigma", o.sigma, "Stride of strided layers")->check(kPositiveInteger);
  benches->push_back({block, [] { return BenchGlobalBlock(o.block_frames, o.dense_max, o.k, o.sigma); }});
  CLI::App* attn = app.add_subcommand("attention", "The attention kernel alone (VGGT-1B width)");
  static std::vector<int> attn_keys{1041, 3375, 26025};
  static int attn_queries = 1041;
  attn->add_option("--keys", attn_keys, "Key counts")->delimiter(',')->check(kPositiveInteger);
  attn->add_option("--queries", attn_queries, "Query tokens")->check(kPositiveInteger);
  benches->push_back({attn, [] { return BenchAttention(attn_keys, attn_queries); }});
  CLI::App* dpt = app.add_subcommand("dpt", "One VGGT-1B DPT head alone (synthetic weights and tokens)");
  static std::vector<int> dpt_frames{1};
  static int dpt_width = 518, dpt_height = 392;
  dpt->add_option("--frames", dpt_frames, "Frame counts S")
      ->delimiter(',')
      ->check(kPositiveInteger);
  dpt->add_option("--width", dpt_width, "Image width (multiple of 14)")->check(kPatchMultiple);
  dpt->add_option("--height", dpt_height, "Image height (multiple of 14)")->check(kPatchMultiple);
  benches->push_back({dpt, [] { return BenchDpt(dpt_frames, dpt_width, dpt_height); }});
  CLI::App* gemm = app.add_subcommand("gemm", "Float32 GEMM rate at the transformer's shapes");
  benches->push_back({gemm, [] { return BenchGemm(); }});
}

}  // namespace gth::bench
