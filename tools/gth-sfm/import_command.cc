#include "import_command.h"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "../common/cli_parse.h"
#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "shared_flags.h"
#include "sfm/import.h"

namespace {

constexpr const char* kProgram = "gth-sfm import";

int Run(int argc, char** argv) {
  CLI::App app{"gth-sfm import: a COLMAP sparse model, points, database and report from predictions the official "
               "VGGT or Pi3 code wrote (.npz from numpy.savez, or .safetensors). VGGT: pose_enc (or the demo's "
               "extrinsic and intrinsic), depth, depth_conf (world_points, world_points_conf for --points pointmap); "
               "Pi3: points, local_points, conf, camera_poses. Frame i is the i-th image in sorted file-name order "
               "(as the official demos read a folder) unless --image-list says otherwise.",
               "gth-sfm import"};
  gth::sfm::ImportOptions io;
  gth::sfm::SfmOptions& o = io.sfm;
  gth::tools::SharedFlags shared_flags;
  std::string network = "auto", mode = "auto";
  app.add_option("predictions", io.predictions, "Predictions file (.npz or .safetensors)")->required();
  app.add_option("--images", o.image_dir, "The folder of the images the predictions were made from")->required();
  app.add_option("-o,--output", o.output_dir, "Output folder (created; must not exist unless --overwrite)")->required();
  app.add_option("--model", network, "Which network wrote the file: auto (from its arrays), vggt or pi3")
      ->check(CLI::IsMember({"auto", "vggt", "pi3"}));
  app.add_option("--mode", mode,
                 "How the images became the network input: auto (the one that gives the arrays' size), crop or pad "
                 "(VGGT's loader), resize (every image resized to the arrays' size: Pi3's loader)")
      ->check(CLI::IsMember({"auto", "crop", "pad", "resize"}));
  app.add_option("--target-size", io.target_size, "VGGT's loader target size (crop and pad modes)");
  app.add_option("--image-list", io.image_list, "Text file naming the images (files of --images) in frame order, one per line");
  shared_flags.AddModel(app, &o);
  shared_flags.AddRun(app);
  if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
  shared_flags.Apply(&o);
  io.network = network == "vggt" ? gth::sfm::ImportNetwork::kVggt
               : network == "pi3" ? gth::sfm::ImportNetwork::kPi3
                                  : gth::sfm::ImportNetwork::kAuto;
  io.layout = mode == "crop"     ? gth::sfm::ImportLayout::kCrop
              : mode == "pad"    ? gth::sfm::ImportLayout::kPad
              : mode == "resize" ? gth::sfm::ImportLayout::kResize
                                 : gth::sfm::ImportLayout::kAuto;
  gth::sfm::RunImport(io);
  GTH_LOG(kInfo) << "wrote " << o.output_dir;
  return 0;
}

}  // namespace

int ImportCommandMain(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", kProgram, e.what());
    return 1;
  }
}
