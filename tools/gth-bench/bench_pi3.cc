// Pi3 benchmark: the whole model per stage (encoder, 36-block decoder, point / confidence / camera
// heads) with synthetic weights, dense or with the paper's token-selection plan over Pi3's 18
// global layers.
#include <cstdio>
#include <memory>
#include <string>

#include "bench_common.h"
#include "core/memory.h"
#include "core/timer.h"
#include "hunt/plan.h"
#include "models/pi3.h"
#include "models/weights.h"

namespace gth::bench {

namespace {

using gth::Tensor;

int BenchPi3(const std::vector<int>& frames,
             int width,
             int height,
             const std::string& config_path,
             bool heads,
             bool hunt,
             int k,
             int sigma) {
  const models::Pi3Config config =
      config_path.empty() ? models::Pi3Config() : models::Pi3Config::FromJsonFile(config_path);
  auto source = models::SyntheticSource();
  Timer load;
  const models::Pi3Model model = models::Pi3Model::Load(config, *source);
  std::printf(
      "Pi3 architecture: encoder %d x %d-d (%d registers), decoder %d x %d-d (%d global layers, %d "
      "registers), "
      "heads 3 x %d x %d-d, camera head %d-d; %.1f M parameters (synthetic, generated in %.1f s)\n",
      config.encoder.depth, config.encoder.embed_dim, config.encoder.num_register_tokens,
      config.decoder.depth, config.decoder.embed_dim, config.num_global_layers(),
      config.decoder.num_register_tokens, config.point_decoder.depth,
      config.point_decoder.embed_dim, config.camera_head.dim, model.parameter_count() / 1e6,
      load.Seconds());
  if (hunt)
    std::printf(
        "token selection: paper plan K=%d, sigma=%d, l_local=2, l_sample=9 over the %d global "
        "layers\n",
        k, sigma, config.num_global_layers());
  const double peak = MeasureGemmPeak(2048, 3);
  std::printf("measured GEMM peak (2048^3 sgemm, best of 3): %.1f GFLOP/s\n\n", peak);
  std::printf("%-6s %-12s %10s %10s %10s %8s\n", "S", "stage", "seconds", "GFLOP", "GFLOP/s",
              "of peak");
  const nn::BlockConfig bc{config.decoder.num_heads, config.decoder.eps,
                           config.decoder.qk_norm_eps};
  for (int s : frames) {
    Tensor images = Tensor::Full({s, 3, height, width}, 0.5f);
    for (int64_t i = 0; i < images.numel(); i += 11) images[i] = 0.2f;
    models::Pi3RunOptions options;
    options.run_points = options.run_conf = options.run_camera = heads;
    std::unique_ptr<hunt::GlobalAttentionPlanner> planner;
    if (hunt) {
      planner = MakePaperPlanner(s, k, sigma, config.num_global_layers(), bc);
      options.global_attention = [&](int layer, const hunt::TokenGrid& g, const Tensor& x,
                                     const nn::BlockWeights& w, const nn::Rope2d& rope,
                                     const int32_t* pos) {
        return planner->Plan(layer, g, x, w, rope, pos);
      };
    }
    Timer total;
    const models::Pi3Outputs out = models::RunPi3(model, images, options);
    const double seconds = total.Seconds();
    for (const char* stage : {"encoder", "decoder", "point_head", "conf_head", "camera_head"}) {
      if (!out.seconds.count(stage)) continue;
      const double sec = out.seconds.at(stage), gf = out.flops.at(stage) / 1e9;
      std::printf("%-6d %-12s %10.2f %10.1f %10.1f %7.0f%%\n", s, stage, sec, gf, gf / sec,
                  100 * gf / sec / peak);
    }
    std::printf("%-6d %-12s %10.2f   peak RSS %.2f GB\n\n", s, "total", seconds,
                PeakRssBytes() / 1e9);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

void RegisterPi3Benches(CLI::App& app, std::vector<Bench>* benches) {
  struct Opts {
    std::vector<int> frames{1, 2};
    int width = 518, height = 392;
    std::string config;
    bool no_heads = false;
    bool hunt = false;
    int k = 25, sigma = 3;
  };
  static Opts o;
  CLI::App* pi3 = app.add_subcommand("pi3", "Pi3 forward pass per stage (synthetic weights)");
  pi3->add_option("--frames", o.frames, "Frame counts S to run")
      ->delimiter(',')
      ->check(kPositiveInteger);
  pi3->add_option("--width", o.width, "Image width (multiple of 14)")->check(kPatchMultiple);
  pi3->add_option("--height", o.height, "Image height (multiple of 14)")->check(kPatchMultiple);
  pi3->add_option("--config", o.config,
                  "Architecture JSON (default: the released Pi3, pi3_full.json)");
  pi3->add_flag("--no-heads", o.no_heads, "Encoder and decoder only");
  pi3->add_flag("--hunt", o.hunt,
                "Token selection with the paper's plan over the 18 global layers");
  pi3->add_option("--k", o.k, "Anchor frames K (--hunt)")->check(kPositiveInteger);
  pi3->add_option("--sigma", o.sigma, "Stride of strided layers (--hunt)")->check(kPositiveInteger);
  benches->push_back({pi3, [] {
                        return BenchPi3(o.frames, o.width, o.height, o.config, !o.no_heads, o.hunt,
                                        o.k, o.sigma);
                      }});
}

}  // namespace gth::bench
