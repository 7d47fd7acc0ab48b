#include "refine_command.h"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>

#include "../common/cli_parse.h"
#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/parallel.h"
#include "refine/features.h"
#include "refine/refine.h"

namespace gth::refine {

namespace {

namespace fs = std::filesystem;

constexpr const char* kAbout =
    "Refines a COLMAP sparse model (any, e.g. gth-sfm's feed-forward model or COLMAP's own) by "
    "bundle adjustment";

constexpr const char* kMethod =
    "Method: SIFT features in every image, matching between pairs chosen from the initial poses\n"
    "and descriptor similarity, geometric verification, tracks, triangulation from the initial\n"
    "poses, and a robust Ceres bundle adjustment with soft priors on the initial poses and\n"
    "focal lengths; then, in the adjusted geometry, the matches verified and triangulated again\n"
    "and guided matching, each followed by another adjustment. The input model's points are\n"
    "replaced by the new tracks. Frames that do not match well enough keep their prior pose and\n"
    "are marked in the report.\n"
    "\n"
    "Writes DIR/sparse/0/*.bin (or .txt) and DIR/refine_report.json; DIR appears only when\n"
    "complete. Exit status: 0 success, 1 the refinement failed (one line on stderr, nothing\n"
    "written), 2 bad command line.";

}  // namespace

void AddRefineCommand(CLI::App* app, RefineCommand* cmd) {
  RefineOptions& o = cmd->options;
  cmd->camera = CameraSharingName(o.camera_sharing);
  cmd->radial = RadialRuleName(o.radial);
  cmd->loss = LossTypeName(o.bundle_adjustment.loss);
  app->description(kAbout);
  app->footer(kMethod);
  app->add_option("model_dir", cmd->model_dir,
                  "Folder with cameras, images, points3D (.bin or .txt)")
      ->required();
  app->add_option("--images", cmd->image_dir,
                  "Folder with the images, found by the names in the model")
      ->required();
  app->add_option("-o,--output", cmd->output_dir,
                  "Output folder DIR: DIR/sparse/0/*.bin and DIR/refine_report.json")
      ->required();
  app->add_flag("--overwrite", cmd->overwrite,
                "Replace DIR if it exists (otherwise that is an error)");
  app->add_flag("--text", cmd->text, "Write the model as .txt instead of .bin");
  app->add_option("--camera", cmd->camera,
                  "Which images share one camera (default auto: same size, camera model and EXIF "
                  "make/model; shared: every image of one size and model; per-image: the model's "
                  "own assignment); parameters averaged")
      ->check(CLI::IsMember({"auto", "shared", "per-image"}));
  app->add_flag("--refine-principal-point", o.bundle_adjustment.refine_principal_point,
                "Refine cx, cy too (default: held)");
  // An optional value: "--radial" alone is "on" (CLI11 gives an option without its value the
  // default_str). A word after it that is no choice is taken as its value and refused, so
  // `--radial <model_dir>` is an error rather than a silent guess.
  app->add_option("--radial", cmd->radial,
                  "Radial distortion (SIMPLE_PINHOLE -> SIMPLE_RADIAL, PINHOLE -> OPENCV): auto "
                  "(default) adds it when it lowers the median reprojection error by 10% without "
                  "moving the focal by more than 5%; --radial alone means on")
      ->expected(0, 1)
      ->default_str(RadialRuleName(RadialRule::kOn))
      ->option_text("[auto|on|off]")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app->add_flag("--fixed-focal", cmd->fixed_focal, "Hold the focal lengths (default: refined)");
  app->add_flag("--no-priors", cmd->no_priors,
                "No soft priors on the initial poses and focal lengths");
  app->add_option("--prior-rotation-deg", o.priors.rotation_sigma_deg,
                  "Rotation prior sigma, degrees (default 3)")
      ->check(gth::tools::kPositiveNumber);
  app->add_option("--prior-position", o.priors.position_sigma,
                  "Camera-centre prior sigma, in scene scales (default 0.05)")
      ->check(gth::tools::kPositiveNumber);
  app->add_option("--prior-focal", o.priors.focal_sigma,
                  "Focal prior sigma, relative (default 0.05)")
      ->check(gth::tools::kPositiveNumber);
  app->add_flag("--no-guided-matching", cmd->no_guided_matching,
                "No second matching in the adjusted geometry");
  app->add_option("--max-guided-rounds", o.guided_matching.max_rounds,
                  "Guided matching runs 2 rounds, then more while a round turns a camera by more "
                  "than 0.1 deg, up to this many (default 5; 1 or 2: that many)")
      ->check(gth::tools::kPositiveInteger);
  app->add_option("--loss", cmd->loss, "Robust loss: cauchy (default), huber or trivial")
      ->check(CLI::IsMember({"cauchy", "huber", "trivial"}));
  app->add_option("--max-features", o.sift.max_num_features,
                  "SIFT features per image (default 8192)")
      ->check(gth::tools::kPositiveInteger);
  app->add_option("--thin-solves", o.bundle_adjustment.thin_observations_per_image,
                  "Above 300,000 observations a solve adjusts the points that give each image K "
                  "observations (longest tracks first) and re-fits the others with the poses held "
                  "(default 512; 0: every point in every solve)")
      ->check(gth::tools::kNonNegativeInteger);
  app->add_option("--threads", cmd->threads, "Worker threads (default: all cores)")
      ->check(gth::tools::kPositiveInteger);
  app->add_flag("--quiet", cmd->quiet, "No progress or summary on stderr (errors only)");
}

int RunRefineCommand(RefineCommand cmd, const std::string& command) {
  RefineOptions& options = cmd.options;
  try {
    // The choices passed the parser's check: these cannot fail.
    options.camera_sharing = ParseCameraSharing(cmd.camera);
    options.radial = ParseRadialRule(cmd.radial);
    options.bundle_adjustment.loss = ParseLossType(cmd.loss);
    if (cmd.no_priors) options.priors.enabled = false;
    if (cmd.no_guided_matching) options.guided_matching.enabled = false;
    options.guided_matching.min_rounds =
        std::min(options.guided_matching.min_rounds, options.guided_matching.max_rounds);
    if (cmd.fixed_focal) options.bundle_adjustment.refine_focal_length = false;
    SetLogLevel(cmd.quiet ? LogLevel::kQuiet : LogLevel::kInfo);
    if (cmd.threads > 0) {
      SetNumThreads(cmd.threads);
      options.bundle_adjustment.num_threads = cmd.threads;
    }
    options.Check();
    std::error_code ec;
    GTH_USER_CHECK(fs::is_directory(cmd.model_dir, ec))
        << cmd.model_dir << ": model folder not found";
    // Fails now, before any work, when the output exists and --overwrite is not given.
    StagedDirectory out(cmd.output_dir, cmd.overwrite, {cmd.model_dir, cmd.image_dir});
    colmap::Reconstruction rec = colmap::ReadReconstruction(cmd.model_dir);
    GTH_USER_CHECK(!rec.images.empty()) << cmd.model_dir << ": the model has no images";
    CheckImagesExist(cmd.image_dir, rec);
    GTH_LOG(kInfo) << command << ": " << rec.images.size() << " images, " << rec.cameras.size()
                   << " cameras from " << cmd.model_dir;

    RefineMatches matches;
    const RefineReport report = RefineReconstruction(options, cmd.image_dir, &rec, &matches);

    const fs::path model_dir = out.path() / "sparse" / "0";
    fs::create_directories(model_dir, ec);
    GTH_USER_CHECK(!ec) << model_dir.string() << ": cannot create (" << ec.message() << ")";
    colmap::WriteReconstruction(model_dir.string(), rec,
                                cmd.text ? colmap::Format::kText : colmap::Format::kBinary);
    colmap::WriteDatabase((out.path() / "database.db").string(), RefinementDatabase(rec, matches));
    WriteTextFileAtomic((out.path() / "refine_report.json").string(), report.ToJson());
    out.Commit();
    if (!cmd.quiet) {
      std::fputs(report.Summary().c_str(), stderr);
      std::fprintf(stderr, "%s: wrote %s\n", command.c_str(),
                   (fs::path(cmd.output_dir) / "sparse" / "0").string().c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", command.c_str(), e.what());
    return 1;
  }
}

}  // namespace gth::refine
