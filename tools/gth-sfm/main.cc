// gth-sfm: an image folder in, a COLMAP sparse model out.
//   gth-sfm <image_dir> -o <out_dir> [--weights model.safetensors] [--config config.json] ...
//   gth-sfm doctor | refine | import ...   (the sub-commands; `gth-sfm <command> --help`)
// Exit codes: 0 success, 1 the run failed (message on stderr), 2 bad command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <utility>
#include <vector>

#include "../common/cli_parse.h"
#include "core/check.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/processes.h"
#include "doctor.h"
#include "import_command.h"
#include "refine_command.h"
#include "sfm/pipeline.h"
#include "sfm/weights_cache.h"
#include "shared_flags.h"

namespace fs = std::filesystem;

namespace {

constexpr const char* kProgram = "gth-sfm";

// <cache>/vggt-1b/model.safetensors, the cache being $GTH_WEIGHTS, else ~/.cache/gth-sfm; missing,
// partial or wrong-size weights stop the run here with the command that fetches them.
std::string FindDefaultWeights(gth::sfm::NetworkKind network) {
  if (network == gth::sfm::NetworkKind::kPi3)
    return gth::sfm::FindCachedWeights(gth::sfm::DefaultWeightsSetup(GTH_SOURCE_DIR), "pi3", "pi3/model.safetensors", "Pi3");
  return gth::sfm::FindCachedWeights(gth::sfm::DefaultWeightsSetup(GTH_SOURCE_DIR), "vggt",
                                     "vggt-1b/model.safetensors", "VGGT-1B");
}

// The sub-commands, each parsed into its own struct; main options cannot be combined with them.
struct SubCommands {
  CLI::App* doctor = nullptr;
  CLI::App* refine = nullptr;
  CLI::App* import = nullptr;
  DoctorCommand doctor_command;
  gth::refine::RefineCommand refine_command;
  ImportCommand import_command;
};

void AddSubCommands(CLI::App& app, SubCommands* subs) {
  const std::vector<CLI::Option*> main_options = app.get_options();
  subs->doctor = app.add_subcommand("doctor");
  AddDoctorCommand(subs->doctor, &subs->doctor_command);
  subs->refine = app.add_subcommand("refine");
  gth::refine::AddRefineCommand(subs->refine, &subs->refine_command);
  subs->import = app.add_subcommand("import");
  AddImportCommand(subs->import, &subs->import_command);
  // Only one command runs: a main option given with a sub-command would be ignored.
  for (CLI::App* sub : {subs->doctor, subs->refine, subs->import})
    for (CLI::Option* opt : main_options) sub->excludes(opt);
  app.require_subcommand(0, 1);
}

int Run(int argc, char** argv) {
  CLI::App app{
      "gth-sfm: feed-forward Structure-from-Motion. Reads every image of a folder, runs VGGT with "
      "GoToHunt token selection, and writes a COLMAP sparse model with points, a database, and a "
      "report.\n"
      "Other commands: 'gth-sfm doctor' (what is installed and what is missing), "
      "'gth-sfm refine <model_dir> --images <dir> -o <out>' (bundle adjustment of any COLMAP "
      "model), 'gth-sfm import <predictions.npz> --images <dir> -o <out>' (a COLMAP model from "
      "VGGT or Pi3 predictions made by the official code); 'gth-sfm <command> --help' for each.",
      kProgram};
  app.set_version_flag("--version", std::string("gth-sfm ") + GTH_VERSION);
  gth::sfm::SfmOptions o;
  bool dense = false;
  int k = 25, sigma = 3, l_local = 2, l_sample = 9, l_late = -1;
  std::string mode = "crop", descriptors = "auto";
  gth::tools::SharedFlags shared_flags;
  std::string network = "vggt";
  // Not required() for CLI11: a required positional would take a sub-command's name as its value.
  // The callback below requires it (and -o) of the main command.
  CLI::Option* image_dir = app.add_option(
      "image_dir", o.inputs.image_dir,
      "Folder of images (JPEG, PNG, TIFF, BMP), taken in natural order; required (a folder named "
      "like a command: ./doctor)");
  CLI::Option* output =
      app.add_option("-o,--output", o.output.dir,
                     "Output folder (created; must not exist unless --overwrite); required");
  app.add_option("--model", network, "Network: vggt (VGGT-1B) or pi3 (Pi3; no reference frame, intrinsics fitted to its local points)")
      ->check(CLI::IsMember({"vggt", "pi3"}));
  app.add_option("--weights", o.network.weights, "The network's model.safetensors (default: the weights cache, $GTH_WEIGHTS or ~/.cache/gth-sfm)");
  app.add_option("--config", o.network.config, "Model config JSON (the Hugging Face config.json, or one like vggt_1b.json); default VGGT-1B");
  shared_flags.AddModel(app, &o);
  app.add_option("--max-frames", o.inputs.max_frames,
                 "Use at most this many images (after --stride); 0 = all")
      ->check(gth::tools::kNonNegativeInteger);
  app.add_option("--stride", o.inputs.stride, "Use every N-th image")->check(gth::tools::kPositiveInteger);
  app.add_flag("--skip-bad-images", o.inputs.skip_bad_images, "Skip unreadable images with a warning instead of stopping");
  app.add_option("--mode", mode, "Preprocessing as VGGT's loader: crop (width 518, centre crop) or pad (longer side 518, white padding)")
      ->check(CLI::IsMember({"crop", "pad"}));
  app.add_flag("--dense", dense, "Plain dense global attention (no token selection; memory and time grow as N^2)");
  app.add_option("--k", k, "GoToHunt: anchor frames K shared by every query")
      ->check(gth::tools::kPositiveInteger);
  app.add_option("--sigma", sigma, "GoToHunt: patch stride in the strided layers")
      ->check(gth::tools::kPositiveInteger);
  app.add_option("--l-local", l_local,
                 "GoToHunt: global layers below this attend within their own frame")
      ->check(gth::tools::kNonNegativeInteger);
  app.add_option("--l-sample", l_sample,
                 "GoToHunt: global layers below this (and >= l-local) see strided anchor tokens")
      ->check(gth::tools::kNonNegativeInteger);
  app.add_option("--l-late", l_late,
                 "GoToHunt: global layers from this one on are strided again (-1 = none)")
      ->check(gth::tools::IntegerCheck([](long long n) { return n >= -1; },
                                       "-1 (none) or a layer index", ">= -1"));
  app.add_option("--descriptors", descriptors, "Frame descriptors for anchor selection: auto (MegaLoc if its weights are given or cached, else dino), dino (VGGT's own DINO tokens, mean-pooled) or megaloc")
      ->check(CLI::IsMember({"auto", "dino", "megaloc"}));
  app.add_option("--descriptor-weights", o.descriptors.weights, "MegaLoc model.safetensors (for --descriptors megaloc; default: the weights cache)");
  app.add_option("--descriptor-config", o.descriptors.config, "MegaLoc config JSON (only for other than the published MegaLoc)");
  std::string retain = "auto";
  app.add_option("--retain", retain, "Keep the layers the heads read in memory, on disk (a temporary file in $TMPDIR), or auto (disk only when memory would not fit)")
      ->check(CLI::IsMember({"auto", "memory", "disk"}));
  app.add_option("--memory-fraction", o.memory.fraction,
                 "Refuse runs whose estimated peak exceeds this fraction of available memory")
      ->check(
          gth::tools::NumberCheck([](double f) { return f > 0 && f <= 1; }, "in (0, 1]", "(0, 1]"));
  app.add_flag("--bf16", o.network.bf16,
               "bf16 matrix products in the transformer (faster where bf16 outruns float32, e.g. "
               "Zen 4; warns where it does not; VGGT only; docs/performance.md gives the error)");
  bool layer_major = false;
  app.add_option("--batch", o.network.batch,
                 "Frames per batch when streaming (the anchors first, then the other frames "
                 "against their cached keys; 0 = all at once)")
      ->check(gth::tools::kNonNegativeInteger);
  app.add_flag("--layer-major", layer_major, "Run all frames layer by layer instead of streaming them (more memory; the same result)");
  bool no_resume = false;
  app.add_flag("--no-resume", no_resume, "Compute every frame again instead of resuming the finished frames a killed run of the same output left");
  shared_flags.AddRun(app);
  SubCommands subs;
  AddSubCommands(app, &subs);
  app.callback([&] {
    if (!app.get_subcommands().empty()) return;
    for (const CLI::Option* required : {image_dir, output})
      if (required->count() == 0) throw CLI::RequiredError(required->get_name());
    o.network.kind = network == "pi3" ? gth::sfm::NetworkKind::kPi3 : gth::sfm::NetworkKind::kVggt;
    // The paper's layer indices count global layers. Whether the layer bounds fit them and each
    // other is the library's check, and a command-line error.
    const int global_layers = gth::sfm::GlobalLayerCount(o.network.kind);
    try {
      o.hunt =
          dense ? gth::hunt::HuntOptions::Dense()
                : gth::hunt::HuntOptions::Paper(k, sigma, l_local, l_sample, l_late, global_layers);
    } catch (const gth::Error& e) {
      throw CLI::ValidationError(e.what());
    }
    shared_flags.Apply(&o);
  });
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  if (*subs.doctor) return RunDoctor(subs.doctor_command);
  if (*subs.refine)
    return gth::refine::RunRefineCommand(std::move(subs.refine_command), "gth-sfm refine");
  if (*subs.import) return RunImport(subs.import_command);
  o.network.stream = !layer_major;
  o.network.resume = !no_resume;
  o.network.mode = mode == "pad" ? gth::image::VggtMode::kPad : gth::image::VggtMode::kCrop;
  using gth::sfm::DescriptorKind;
  o.descriptors.kind = descriptors == "megaloc" ? DescriptorKind::kMegaloc
                       : descriptors == "dino"  ? DescriptorKind::kDino
                                                : DescriptorKind::kAuto;
  using Retain = gth::sfm::MemoryOptions::Retain;
  o.memory.retain = retain == "disk" ? Retain::kDisk : retain == "memory" ? Retain::kMemory : Retain::kAuto;
  if (const char* tmp = std::getenv("TMPDIR"); tmp && *tmp) o.memory.spill_dir = tmp;
  if (o.network.weights.empty()) o.network.weights = FindDefaultWeights(o.network.kind);
  if (o.descriptors.weights.empty() && o.descriptors.kind != DescriptorKind::kDino && !dense) {
    // MegaLoc from the cache: required for --descriptors megaloc, used when present for auto.
    const gth::sfm::WeightsSetup setup = gth::sfm::DefaultWeightsSetup(GTH_SOURCE_DIR);
    std::error_code ec;
    if (o.descriptors.kind == DescriptorKind::kMegaloc ||
        fs::is_regular_file(setup.cache_dir + "/megaloc/model.safetensors", ec))
      o.descriptors.weights =
          gth::sfm::FindCachedWeights(setup, "megaloc", "megaloc/model.safetensors", "MegaLoc");
  }
  gth::sfm::RunSfm(o);
  if (gth::Processes::World().is_root()) GTH_LOG(kInfo) << "wrote " << o.output.dir;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  gth::InstallInterruptHandler(kProgram);
  // An MPI job's rank when started by mpirun or srun (nothing otherwise); before the parse, as
  // MPI_Init may take its own arguments out of argv.
  gth::InitProcesses(&argc, &argv);
  const gth::Processes& ps = gth::Processes::World();
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    if (ps.size() == 1) {
      std::fprintf(stderr, "%s: error: %s\n", kProgram, e.what());
      return 1;
    }
    // One rank's error stops every rank (rank 0's interrupt handler removes its staging folder).
    std::fprintf(stderr, "%s: error (rank %d of %d): %s\n", kProgram, ps.rank(), ps.size(), e.what());
    std::fflush(stderr);
    ps.Abort(1);
  }
}
