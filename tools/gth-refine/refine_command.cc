#include "refine_command.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "core/parallel.h"
#include "refine/features.h"
#include "refine/refine.h"

namespace gth::refine {

namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage = R"(usage: %s <model_dir> --images <dir> -o <out_dir> [options]

Refines a COLMAP sparse model (any, e.g. gth-sfm's feed-forward model or COLMAP's own) by bundle
adjustment: SIFT features in every image, matching between pairs chosen from the initial poses
and descriptor similarity, geometric verification, tracks, triangulation from the initial poses,
and a robust Ceres bundle adjustment with soft priors on the initial poses and focal lengths;
then, in the adjusted geometry, the matches verified and triangulated again and guided matching,
each followed by another adjustment. The input model's points are replaced by the new tracks.
Frames that do not match well enough keep their prior pose and are marked in the report.

arguments:
  <model_dir>                 folder with cameras, images, points3D (.bin or .txt)
  --images DIR                folder with the images, found by the names in the model
  -o, --output DIR            output folder: DIR/sparse/0/*.bin and DIR/refine_report.json

options:
  --overwrite                 replace DIR if it exists (otherwise that is an error)
  --text                      write the model as .txt instead of .bin
  --camera auto|shared|per-image
                              which images share one camera (default auto: same size,
                              camera model and EXIF make/model); parameters averaged
  --shared-intrinsics         the same as --camera shared
  --refine-principal-point    refine cx, cy too (default: held)
  --radial auto|on|off        radial distortion (SIMPLE_PINHOLE -> SIMPLE_RADIAL,
                              PINHOLE -> OPENCV): auto (default) adds it when it lowers the
                              median reprojection error by 10%% without moving the focal by
                              more than 5%%; --radial alone means on
  --fixed-focal               hold the focal lengths (default: refined)
  --no-priors                 no soft priors on the initial poses and focal lengths
  --prior-rotation-deg X      rotation prior sigma (default 3)
  --prior-position X          camera-centre prior sigma, in scene scales (default 0.05)
  --prior-focal X             focal prior sigma, relative (default 0.05)
  --no-guided-matching        no second matching in the adjusted geometry
  --loss NAME                 robust loss: cauchy (default), huber or trivial
  --max-features N            SIFT features per image (default 8192)
  --threads N                 worker threads (default: all cores)
  --quiet                     no progress or summary on stderr (errors only)
  -h, --help                  this text
)";

struct Args {
  std::string model_dir, image_dir, output_dir;
  bool overwrite = false, text = false, quiet = false;
  int threads = 0;
  RefineOptions options;
};

int ParseInt(const std::string& flag, const std::string& value) {
  char* end = nullptr;
  const long v = std::strtol(value.c_str(), &end, 10);
  GTH_USER_CHECK(!value.empty() && end && *end == '\0' && v > 0 && v < (1 << 30))
      << flag << ": expected a positive integer, got '" << value << "'";
  return static_cast<int>(v);
}

double ParsePositive(const std::string& flag, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  GTH_USER_CHECK(!value.empty() && end && *end == '\0' && v > 0 && std::isfinite(v))
      << flag << ": expected a positive number, got '" << value << "'";
  return v;
}

// Returns false when --help was given.
bool Parse(int argc, char** argv, Args* args) {
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      GTH_USER_CHECK(i + 1 < argc) << a << ": missing value";
      return argv[++i];
    };
    if (a == "-h" || a == "--help") return false;
    if (a == "--images")
      args->image_dir = value();
    else if (a == "-o" || a == "--output")
      args->output_dir = value();
    else if (a == "--overwrite")
      args->overwrite = true;
    else if (a == "--text")
      args->text = true;
    else if (a == "--quiet")
      args->quiet = true;
    else if (a == "--shared-intrinsics")
      args->options.camera_sharing = CameraSharing::kShared;
    else if (a == "--camera")
      args->options.camera_sharing = ParseCameraSharing(value());
    else if (a == "--no-priors")
      args->options.priors.enabled = false;
    else if (a == "--prior-rotation-deg")
      args->options.priors.rotation_sigma_deg = ParsePositive(a, value());
    else if (a == "--prior-position")
      args->options.priors.position_sigma = ParsePositive(a, value());
    else if (a == "--prior-focal")
      args->options.priors.focal_sigma = ParsePositive(a, value());
    else if (a == "--no-guided-matching")
      args->options.guided_matching.enabled = false;
    else if (a == "--refine-principal-point")
      args->options.bundle_adjustment.refine_principal_point = true;
    else if (a == "--radial") {
      // An optional value: "--radial" alone is "on".
      const std::string next = i + 1 < argc ? argv[i + 1] : "";
      const bool has_value = next == "auto" || next == "on" || next == "off";
      args->options.radial = has_value ? ParseRadialRule(value()) : RadialRule::kOn;
    }
    else if (a == "--fixed-focal")
      args->options.bundle_adjustment.refine_focal_length = false;
    else if (a == "--loss")
      args->options.bundle_adjustment.loss = ParseLossType(value());
    else if (a == "--max-features")
      args->options.sift.max_num_features = ParseInt(a, value());
    else if (a == "--threads")
      args->threads = ParseInt(a, value());
    else if (!a.empty() && a[0] == '-')
      GTH_FAIL() << "unknown option " << a << " (see --help)";
    else
      positional.push_back(a);
  }
  GTH_USER_CHECK(positional.size() == 1)
      << (positional.empty() ? "missing <model_dir>" : "more than one <model_dir> given")
      << " (see --help)";
  args->model_dir = positional[0];
  GTH_USER_CHECK(!args->image_dir.empty()) << "missing --images <dir> (see --help)";
  GTH_USER_CHECK(!args->output_dir.empty()) << "missing -o <out_dir> (see --help)";
  return true;
}

class UsageError : public Error {
 public:
  using Error::Error;
};

}  // namespace

int RefineCommandMain(int argc, char** argv) {
  InstallInterruptHandler(argc > 0 && argv[0] ? argv[0] : "gth-refine");
  const std::string prog =
      argc > 0 && argv[0] ? fs::path(argv[0]).filename().string() : std::string("gth-refine");
  Args args;
  try {
    try {
      if (!Parse(argc, argv, &args)) {
        std::printf(kUsage, prog.c_str());
        return 0;
      }
    } catch (const Error& e) {
      throw UsageError(e.what());
    }
    SetLogLevel(args.quiet ? LogLevel::kQuiet : LogLevel::kInfo);
    if (args.threads > 0) {
      SetNumThreads(args.threads);
      args.options.bundle_adjustment.num_threads = args.threads;
    }
    args.options.Check();
    std::error_code ec;
    GTH_USER_CHECK(fs::is_directory(args.model_dir, ec))
        << args.model_dir << ": model folder not found";
    // Fails now, before any work, when the output exists and --overwrite is not given.
    StagedDirectory out(args.output_dir, args.overwrite, {args.model_dir, args.image_dir});
    colmap::Reconstruction rec = colmap::ReadReconstruction(args.model_dir);
    GTH_USER_CHECK(!rec.images.empty()) << args.model_dir << ": the model has no images";
    CheckImagesExist(args.image_dir, rec);
    GTH_LOG(kInfo) << prog << ": " << rec.images.size() << " images, " << rec.cameras.size()
                   << " cameras from " << args.model_dir;

    const RefineReport report = RefineReconstruction(args.options, args.image_dir, &rec);

    const fs::path model_dir = out.path() / "sparse" / "0";
    fs::create_directories(model_dir, ec);
    GTH_USER_CHECK(!ec) << model_dir.string() << ": cannot create (" << ec.message() << ")";
    colmap::WriteReconstruction(model_dir.string(), rec,
                                args.text ? colmap::Format::kText : colmap::Format::kBinary);
    WriteTextFileAtomic((out.path() / "refine_report.json").string(), report.ToJson());
    out.Commit();
    if (!args.quiet) {
      std::fputs(report.Summary().c_str(), stderr);
      std::fprintf(stderr, "%s: wrote %s\n", prog.c_str(),
                   (fs::path(args.output_dir) / "sparse" / "0").string().c_str());
    }
    return 0;
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: error: %s\n", prog.c_str(), e.what());
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", prog.c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", prog.c_str(), e.what());
    return 1;
  }
}

}  // namespace gth::refine
