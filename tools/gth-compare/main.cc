// gth-compare: COLMAP's pipeline and gth-sfm on the same images, timed and evaluated against a
// ground truth and against each other. Argument parsing and messages only; the work is in
// gth_eval (eval/compare.h).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>

#include "../common/cli_parse.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "eval/compare.h"

namespace {

constexpr const char* kProgram = "gth-compare";

constexpr const char* kAbout =
    "Runs COLMAP's own pipeline (feature_extractor, exhaustive or sequential matcher, mapper;\n"
    "CPU) and gth-sfm on the images of <image_dir>, times every stage, and evaluates both\n"
    "reconstructions against a ground-truth COLMAP model (when --gt is given) and against each\n"
    "other. Writes <out_dir>/report.json, report.md (the tables, also printed) and report.html\n"
    "(with plots), plus each method's model (sparse/, binary) and logs. <out_dir> appears only\n"
    "when complete.";

constexpr const char* kNotes =
    "Progress: each stage prints its elapsed time on stderr while it runs. Metrics are over the\n"
    "images each method registered (matched by name; the unregistered ones are listed);\n"
    "positions are in GT units after a Sim(3) Umeyama alignment of the camera centres, angles\n"
    "in degrees.\n"
    "\n"
    "Exit status: 0 when the report was written (also when a method produced no model: that is\n"
    "a result, shown in the report), 1 on an error (message \"gth-compare: error: ...\"), 2 bad\n"
    "command line.";

int Run(int argc, char** argv) {
  CLI::App app{kAbout, kProgram};
  app.footer(kNotes);
  gth::eval::CompareOptions o;
  bool skip_gth_sfm = false, skip_colmap = false, no_single_camera = false, quiet = false;
  app.add_option("image_dir", o.image_dir, "Folder of images (png, jpg, jpeg, tif, tiff, bmp)")
      ->required();
  app.add_option("-o,--output", o.output_dir, "Output folder (must not exist unless --overwrite)")
      ->required();
  app.add_option("--gt", o.gt_model,
                 "Ground-truth COLMAP model folder (.bin or .txt); images matched by name")
      ->group("Ground truth");
  const std::string gth_sfm = "gth-sfm";
  app.add_option("--weights", o.weights,
                 "Model weights (.safetensors) passed to gth-sfm; without them gth-sfm is not run "
                 "and COLMAP is reported alone, with a note")
      ->group(gth_sfm);
  app.add_option("--config", o.config, "gth-sfm config (.json), passed through")->group(gth_sfm);
  app.add_option("--gth-sfm", o.gth_sfm,
                 "The gth-sfm program (default: next to gth-compare, then on PATH)")
      ->group(gth_sfm);
  app.add_flag("--skip-gth-sfm", skip_gth_sfm, "Do not run gth-sfm")->group(gth_sfm);
  const std::string colmap = "COLMAP";
  app.add_option("--colmap", o.colmap, "The colmap program (default: colmap on PATH)")
      ->group(colmap);
  app.add_option("--matcher", o.matcher, "exhaustive (default) or sequential")
      ->check(CLI::IsMember({"exhaustive", "sequential"}))
      ->group(colmap);
  app.add_option("--camera-model", o.camera_model,
                 "feature_extractor camera model (default SIMPLE_RADIAL)")
      ->group(colmap);
  app.add_flag("--no-single-camera", no_single_camera,
               "One camera per image instead of one shared camera")
      ->group(colmap);
  app.add_option("--threads", o.num_threads, "COLMAP threads (default -1: all cores)")
      ->check(gth::tools::IntegerCheck([](long long n) { return n == -1 || n >= 1; },
                                       "-1 (all cores) or a positive integer", "-1 | N > 0"))
      ->group(colmap);
  app.add_flag("--skip-colmap", skip_colmap, "Do not run COLMAP")->group(colmap);
  const std::string control = "Run control";
  app.add_option("--stage-timeout", o.stage_timeout_s,
                 "Stop any stage running longer than S seconds (default 0: no limit)")
      ->check(gth::tools::kNonNegativeNumber)
      ->group(control);
  app.add_option("--workspace", o.workspace,
                 "Work in DIR and keep it (default: a temporary folder, removed)")
      ->group(control);
  app.add_flag("--keep-workspace", o.keep_workspace,
               "Keep the temporary workspace (its path is printed)")
      ->group(control);
  app.add_option("--title", o.title, "Report title (default: the scene folder's name)")
      ->group(control);
  app.add_flag("--overwrite", o.overwrite, "Replace an existing output folder")->group(control);
  app.add_flag("--quiet", quiet, "No progress lines on stderr")->group(control);
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  o.run_gth_sfm = !skip_gth_sfm;
  o.run_colmap = !skip_colmap;
  o.single_camera = !no_single_camera;
  if (quiet) gth::SetLogLevel(gth::LogLevel::kWarning);
  gth::eval::CompareReport report = gth::eval::RunCompare(o);
  std::cout << gth::eval::FormatMarkdown(report);
  std::fprintf(stderr, "gth-compare: wrote %s/{report.json,report.md,report.html}\n",
               o.output_dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  gth::InstallInterruptHandler(kProgram);
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gth-compare: error: %s\n", e.what());
    return 1;
  }
}
