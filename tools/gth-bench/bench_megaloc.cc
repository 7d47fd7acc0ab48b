// MegaLoc benchmark: the real architecture (DINOv2-B/14 without registers, SALAD 64 x 256,
// 16640 -> 8448 projection) with synthetic weights, per stage, seconds per image.
#include <cstdio>
#include <string>
#include <vector>

#include "bench_common.h"
#include "core/log.h"
#include "core/memory.h"
#include "core/timer.h"
#include "models/megaloc.h"
#include "models/weights.h"

namespace gth::bench {

namespace {

int BenchMegaloc(const std::vector<int>& batches,
                 int size,
                 int reps,
                 const std::string& config_path) {
  const models::MegalocConfig config = config_path.empty()
                                           ? models::MegalocConfig()
                                           : models::MegalocConfig::FromJsonFile(config_path);
  auto source = models::SyntheticSource();
  Timer load;
  const models::MegalocModel model = models::MegalocModel::Load(*source, config);
  std::printf(
      "MegaLoc architecture: DINOv2 %d x %d-d (%d heads, no registers), SALAD %d x %d + %d, "
      "projection %d -> %d; "
      "%.1f M parameters (synthetic weights generated in %.1f s)\n",
      config.backbone.depth, config.backbone.embed_dim, config.backbone.num_heads,
      config.salad.num_clusters, config.salad.cluster_dim, config.salad.token_dim,
      config.salad_dim(), config.feat_dim, model.parameter_count() / 1e6, load.Seconds());
  int64_t run_h = 0, run_w = 0;
  models::MegalocInputSize(config, size, size, "--size", &run_h, &run_w);
  std::printf("input %dx%d (runs at %lldx%lld, %lld patches)\n", size, size,
              static_cast<long long>(run_w), static_cast<long long>(run_h),
              static_cast<long long>((run_h / config.backbone.patch_size) *
                                     (run_w / config.backbone.patch_size)));
  const double peak = MeasureGemmPeak(2048, 3);
  std::printf("measured GEMM peak (2048^3 sgemm, best of 3): %.1f GFLOP/s\n\n", peak);
  std::printf("%-6s %-11s %10s %10s %10s %8s %12s\n", "S", "stage", "seconds", "GFLOP", "GFLOP/s",
              "of peak", "s / image");
  for (int s : batches) {
    Tensor images = Tensor::Full({s, 3, size, size}, 0.0f);
    for (int64_t i = 0; i < images.numel(); i += 11) images[i] = 0.7f;
    {
      // Warm-up (oneDNN kernels, first-touch of the projection weights).
      Tensor one = images.Narrow0(0, 1).Clone();
      models::RunMegaloc(model, one);
    }
    double best = 1e30;
    models::MegalocOutputs kept;
    for (int r = 0; r < reps; ++r) {
      Timer total;
      models::MegalocOutputs out = models::RunMegaloc(model, images);
      const double sec = total.Seconds();
      if (sec < best) best = sec, kept = std::move(out);
    }
    for (const char* stage : {"resize", "backbone", "salad", "projection"}) {
      if (!kept.seconds.count(stage)) continue;
      const double sec = kept.seconds.at(stage), gf = kept.flops.at(stage) / 1e9;
      std::printf("%-6d %-11s %10.3f %10.1f %10.1f %7.0f%% %12.3f\n", s, stage, sec, gf, gf / sec,
                  100 * gf / sec / peak, sec / s);
    }
    std::printf("%-6d %-11s %10.3f %43.3f   (best of %d; peak RSS %.2f GB)\n\n", s, "total", best,
                best / s, reps, PeakRssBytes() / 1e9);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

void RegisterMegalocBenches(CLI::App& app, std::vector<Bench>* benches) {
  struct Opts {
    std::vector<int> batches{1, 4};
    int size = 322;
    int reps = 3;
    std::string config;
  };
  static Opts o;
  CLI::App* cmd = app.add_subcommand(
      "megaloc", "MegaLoc descriptor time per image (real architecture, synthetic weights)");
  cmd->add_option("--frames", o.batches, "Batch sizes S to run")
      ->delimiter(',')
      ->check(kPositiveInteger);
  cmd->add_option("--size", o.size, "Square input side (MegaLoc's official preprocessing: 322)");
  cmd->add_option("--reps", o.reps, "Timed repetitions per batch size (best is reported)")
      ->check(kPositiveInteger);
  cmd->add_option("--config", o.config, "Architecture JSON (default: the released MegaLoc)");
  benches->push_back({cmd, [] { return BenchMegaloc(o.batches, o.size, o.reps, o.config); }});
}

}  // namespace gth::bench
