// gth-compare: COLMAP's pipeline and gth-sfm on the same images, timed and evaluated against a
// ground truth and against each other. Argument parsing and messages only; the work is in
// gth_eval (eval/compare.h).
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "eval/compare.h"

namespace {

constexpr const char* kUsage = R"(usage: gth-compare <image_dir> -o <out_dir> [options]

Runs COLMAP's own pipeline (feature_extractor, exhaustive or sequential matcher, mapper; CPU) and
gth-sfm on the images of <image_dir>, times every stage, and evaluates both reconstructions
against a ground-truth COLMAP model (when --gt is given) and against each other. Writes
<out_dir>/report.json, report.md (the tables, also printed) and report.html (with plots), plus
each method's model (sparse/, binary) and logs. <out_dir> appears only when complete.

Required:
  <image_dir>            folder of images (png, jpg, jpeg, tif, tiff, bmp)
  -o, --output DIR       output folder (must not exist unless --overwrite)

Ground truth:
  --gt DIR               ground-truth COLMAP model folder (.bin or .txt); images matched by name

gth-sfm:
  --weights FILE         model weights (.safetensors) passed to gth-sfm; without them gth-sfm is
                         not run and COLMAP is reported alone, with a note
  --config FILE          gth-sfm config (.json), passed through
  --gth-sfm PATH         the gth-sfm program (default: next to gth-compare, then on PATH)
  --skip-gth-sfm         do not run gth-sfm

COLMAP:
  --colmap PATH          the colmap program (default: colmap on PATH)
  --matcher NAME         exhaustive (default) or sequential
  --camera-model NAME    feature_extractor camera model (default SIMPLE_RADIAL)
  --no-single-camera     one camera per image instead of one shared camera
  --threads N            COLMAP threads (default -1: all cores)
  --skip-colmap          do not run COLMAP

Run control:
  --stage-timeout S      stop any stage running longer than S seconds (default: no limit)
  --workspace DIR        work in DIR and keep it (default: a temporary folder, removed)
  --keep-workspace       keep the temporary workspace (its path is printed)
  --title TEXT           report title (default: the scene folder's name)
  --overwrite            replace an existing output folder
  --quiet                no progress lines on stderr
  -h, --help             this help

Progress: each stage prints its elapsed time on stderr while it runs. Metrics are over the images
each method registered (matched by name; the unregistered ones are listed); positions are in GT
units after a Sim(3) Umeyama alignment of the camera centres, angles in degrees.

Exit status: 0 when the report was written (also when a method produced no model: that is a
result, shown in the report), 1 on an error (message "gth-compare: error: ...").
)";

gth::eval::CompareOptions Parse(int argc, char** argv) {
  gth::eval::CompareOptions o;
  std::vector<std::string> args(argv + 1, argv + argc);
  std::vector<std::string> positional;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& f = args[i];
    auto value = [&]() -> std::string {
      GTH_USER_CHECK(i + 1 < args.size()) << f << ": missing value";
      return args[++i];
    };
    if (f == "-h" || f == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (f == "-o" || f == "--output") {
      o.output_dir = value();
    } else if (f == "--gt") {
      o.gt_model = value();
    } else if (f == "--weights") {
      o.weights = value();
    } else if (f == "--config") {
      o.config = value();
    } else if (f == "--gth-sfm") {
      o.gth_sfm = value();
    } else if (f == "--skip-gth-sfm") {
      o.run_gth_sfm = false;
    } else if (f == "--colmap") {
      o.colmap = value();
    } else if (f == "--matcher") {
      o.matcher = value();
    } else if (f == "--camera-model") {
      o.camera_model = value();
    } else if (f == "--no-single-camera") {
      o.single_camera = false;
    } else if (f == "--threads") {
      const std::string v = value();
      try {
        size_t used = 0;
        o.num_threads = std::stoi(v, &used);
        GTH_USER_CHECK(used == v.size()) << "--threads: expected an integer, got '" << v << "'";
      } catch (const std::logic_error&) {
        GTH_FAIL() << "--threads: expected an integer, got '" << v << "'";
      }
    } else if (f == "--skip-colmap") {
      o.run_colmap = false;
    } else if (f == "--stage-timeout") {
      const std::string v = value();
      try {
        size_t used = 0;
        o.stage_timeout_s = std::stod(v, &used);
        GTH_USER_CHECK(used == v.size()) << "--stage-timeout: expected seconds, got '" << v << "'";
      } catch (const std::logic_error&) {
        GTH_FAIL() << "--stage-timeout: expected seconds, got '" << v << "'";
      }
    } else if (f == "--workspace") {
      o.workspace = value();
    } else if (f == "--keep-workspace") {
      o.keep_workspace = true;
    } else if (f == "--title") {
      o.title = value();
    } else if (f == "--overwrite") {
      o.overwrite = true;
    } else if (f == "--quiet") {
      gth::SetLogLevel(gth::LogLevel::kWarning);
    } else if (!f.empty() && f[0] == '-') {
      GTH_FAIL() << "unknown option '" << f << "' (see --help)";
    } else {
      positional.push_back(f);
    }
  }
  GTH_USER_CHECK(positional.size() == 1)
      << (positional.empty() ? "no image folder given" : "more than one image folder given")
      << " (usage: gth-compare <image_dir> -o <out_dir>; see --help)";
  o.image_dir = positional[0];
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  gth::InstallInterruptHandler("gth-compare");
  try {
    gth::eval::CompareOptions o = Parse(argc, argv);
    gth::eval::CompareReport report = gth::eval::RunCompare(o);
    std::cout << gth::eval::FormatMarkdown(report);
    std::fprintf(stderr, "gth-compare: wrote %s/{report.json,report.md,report.html}\n",
                 o.output_dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-compare: error: %s\n", e.what());
    return 1;
  }
}
