#include "import_command.h"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "../common/cli_parse.h"
#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"

namespace {

constexpr const char* kCommand = "gth-sfm import";

}  // namespace

void AddImportCommand(CLI::App* app, ImportCommand* cmd) {
  gth::sfm::ImportOptions& io = cmd->options;
  gth::sfm::SfmOptions& o = io.sfm;
  app->description(
      "A COLMAP sparse model, points, database and report from predictions the official VGGT or "
      "Pi3 code wrote (.npz from numpy.savez, or .safetensors)");
  app->footer(
      "VGGT: pose_enc (or the demo's extrinsic and intrinsic), depth, depth_conf (world_points, "
      "world_points_conf for --points pointmap); Pi3: points, local_points, conf, camera_poses. "
      "Frame i is the i-th image in sorted file-name order (as the official demos read a folder) "
      "unless --image-list says otherwise.");
  app->add_option("predictions", io.predictions, "Predictions file (.npz or .safetensors)")
      ->required();
  app->add_option("--images", o.inputs.image_dir,
                  "The folder of the images the predictions were made from")
      ->required();
  app->add_option("-o,--output", o.output.dir,
                  "Output folder (created; must not exist unless --overwrite)")
      ->required();
  app->add_option("--model", cmd->network,
                  "Which network wrote the file: auto (from its arrays), vggt or pi3")
      ->check(CLI::IsMember({"auto", "vggt", "pi3"}));
  app->add_option("--mode", cmd->mode,
                  "How the images became the network input: auto (the one that gives the arrays' "
                  "size), crop or pad (VGGT's loader), resize (every image resized to the arrays' "
                  "size: Pi3's loader)")
      ->check(CLI::IsMember({"auto", "crop", "pad", "resize"}));
  app->add_option("--target-size", io.target_size, "VGGT's loader target size (crop and pad modes)")
      ->check(gth::tools::kPatchMultiple);
  app->add_option("--image-list", io.image_list,
                  "Text file naming the images (files of --images) in frame order, one per line");
  cmd->shared_flags.AddModel(*app, &o);
  cmd->shared_flags.AddRun(*app);
  app->callback([cmd] { cmd->shared_flags.Apply(&cmd->options.sfm); });
}

int RunImport(ImportCommand& cmd) {
  try {
    gth::sfm::ImportOptions& io = cmd.options;
    io.network = cmd.network == "vggt"  ? gth::sfm::ImportNetwork::kVggt
                 : cmd.network == "pi3" ? gth::sfm::ImportNetwork::kPi3
                                        : gth::sfm::ImportNetwork::kAuto;
    io.layout = cmd.mode == "crop"     ? gth::sfm::ImportLayout::kCrop
                : cmd.mode == "pad"    ? gth::sfm::ImportLayout::kPad
                : cmd.mode == "resize" ? gth::sfm::ImportLayout::kResize
                                       : gth::sfm::ImportLayout::kAuto;
    gth::sfm::RunImport(io);
    GTH_LOG(kInfo) << "wrote " << io.sfm.output.dir;
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", kCommand, e.what());
    return 1;
  }
}
