// gth-synth: a synthetic image sequence with exact ground truth (COLMAP model, depth), for long
// runs of gth-sfm and COLMAP (synth/generate.h, docs/synth.md). Argument parsing and messages
// only; the work is in gth_synth.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <string>

#include "../common/cli_parse.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "core/parallel.h"
#include "synth/generate.h"

namespace {

constexpr const char* kProgram = "gth-synth";

constexpr const char* kAbout =
    "Renders a synthetic sequence of a walled courtyard (a textured ground, walls and 32 "
    "textured objects) along a camera path, with its exact ground truth";

constexpr const char* kFooter =
    "Paths (each of fixed extent; --frames sets the spacing):\n"
    "  orbit  one turn around the central objects, 6 m out, about 2.3 m up, looking at them\n"
    "  loop   a forward walk once around a rounded square, back to the start\n"
    "  walk   a 120 m forward walk along the free ring, turning back now and then, so that it\n"
    "         passes the same places again\n"
    "\n"
    "Writes DIR/images/frame_NNNNN.png, DIR/depth/frame_NNNNN.npy (float32 camera z in metres,\n"
    "0 on the sky), DIR/gt/{cameras,images,points3D}.txt (COLMAP text model: one PINHOLE camera,\n"
    "the poses, sampled surface points with their observations), DIR/synth.json and\n"
    "DIR/contact_sheet.png; DIR appears only when complete. The same options give the same\n"
    "bytes.\n"
    "\n"
    "Exit status: 0 success, 1 failure (one line on stderr, nothing written), 2 bad command\n"
    "line.";

struct Args {
  gth::synth::SynthOptions options;
  std::string trajectory = "orbit";
  bool no_depth = false;
  std::string initial;  // R:C:F[:D:S]
  int threads = 0;
  bool quiet = false;
};

void AddOptions(CLI::App* app, Args* a) {
  gth::synth::SynthOptions& o = a->options;
  using gth::synth::SynthOptions;
  app->description(kAbout);
  app->footer(kFooter);
  app->add_option("-o,--output", o.output_dir, "Output folder DIR")->required();
  app->add_flag("--overwrite", o.overwrite, "Replace DIR if it exists (otherwise an error)");
  app->add_option("--trajectory", a->trajectory, "orbit (default), loop or walk")
      ->check(CLI::IsMember({"orbit", "loop", "walk"}));
  app->add_option("--frames", o.num_frames, "Number of frames, 10 to 5000 (default 100)")
      ->check(gth::tools::IntegerCheck(
          [](long long n) {
            return n >= SynthOptions::kMinFrames && n <= SynthOptions::kMaxFrames;
          },
          "from 10 to 5000", "10..5000"));
  const CLI::Validator size = gth::tools::IntegerCheck(
      [](long long n) { return n >= SynthOptions::kMinSize && n <= SynthOptions::kMaxSize; },
      "from 32 to 4096", "32..4096");
  app->add_option("--width", o.width, "Image width in pixels (default 518)")->check(size);
  app->add_option("--height", o.height, "Image height in pixels (default 392)")->check(size);
  app->add_option("--focal", o.focal, "Focal length in pixels, fx = fy (default 0.8 x width)")
      ->check(gth::tools::kPositiveNumber);
  app->add_option("--seed", o.seed, "Scene and path seed (default 1)")
      ->check(gth::tools::kNonNegativeInteger);
  app->add_option("--points", o.num_points,
                  "Surface points sampled for gt/points3D.txt (default 1000; 0: none)")
      ->check(gth::tools::kNonNegativeInteger);
  app->add_flag("--no-depth", a->no_depth, "Do not write depth/");
  app->add_option("--initial", a->initial,
                  "Also write DIR/initial: the truth as a feed-forward model gives it, for refinement "
                  "benchmarks: every rotation turned by exactly R degrees, every centre moved by C% of "
                  "the scene scale, the focal off by F% (R:C:F, e.g. 5:6:0); R:C:F:D:S adds a drift "
                  "growing to D degrees at the last frame and the centres squashed by S% along their "
                  "thinnest axis (e.g. 1:2:-8:8:15)")
      ->check(CLI::Validator(
          [](std::string& text) {
            return gth::synth::ParseInitialModelError(text)
                       ? std::string()
                       : "expected R:C:F or R:C:F:D:S (degrees, centre %, focal %, drift degrees, squash %), not '" +
                             text + "'";
          },
          "R:C:F[:D:S]"));
  app->add_option("--threads", a->threads, "Worker threads (default: all cores)")
      ->check(gth::tools::kPositiveInteger);
  app->add_flag("--quiet", a->quiet, "No progress or summary on stderr (errors only)");
}

}  // namespace

int main(int argc, char** argv) {
  gth::InstallInterruptHandler(kProgram);
  CLI::App app{"", kProgram};
  Args a;
  AddOptions(&app, &a);
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  try {
    gth::SetLogLevel(a.quiet ? gth::LogLevel::kQuiet : gth::LogLevel::kInfo);
    if (a.threads > 0) gth::SetNumThreads(a.threads);
    gth::synth::SynthOptions& o = a.options;
    o.trajectory = *gth::synth::TrajectoryFromName(a.trajectory);  // checked by the parser
    o.depth = !a.no_depth;
    if (!a.initial.empty()) o.initial = gth::synth::ParseInitialModelError(a.initial);  // checked by the parser
    const gth::synth::SynthSummary s = gth::synth::GenerateSequence(o);
    if (!a.quiet) {
      std::fprintf(stderr,
                   "%s: wrote %d frames (%s, %dx%d) and their ground truth to %s: scene %.2f s, "
                   "rendering %.3f s a frame, writing %.3f s a frame (%d threads); path %.1f m, "
                   "%d revisits; %d points, %llu observations\n",
                   kProgram, s.num_frames, a.trajectory.c_str(), o.width, o.height,
                   o.output_dir.c_str(), s.scene_seconds, s.render_seconds / s.num_frames,
                   s.write_seconds / s.num_frames, gth::NumThreads(), s.path.length,
                   s.path.revisits, s.num_points,
                   static_cast<unsigned long long>(s.num_observations));
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", kProgram, e.what());
    return 1;
  }
}
