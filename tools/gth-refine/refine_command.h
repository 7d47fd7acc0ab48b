// The `refine` command: bundle-adjustment refinement of a COLMAP model on disk, the stand-alone
// gth-refine program and gth-sfm's `refine` sub-command alike.
//
//   <command> <model_dir> --images <dir> -o <out_dir> [options]
//
// Reads the model (binary or text, detected), refines it with gth::refine::RefineReconstruction
// and writes <out_dir>/sparse/0/{cameras,images,points3D}.bin (.txt with --text) and
// <out_dir>/refine_report.json. <out_dir> appears only when everything is written.
#pragma once

#include <string>

#include "refine/options.h"

namespace CLI {
class App;
}

namespace gth::refine {

// The command line, as parsed.
struct RefineCommand {
  std::string model_dir, image_dir, output_dir;
  bool overwrite = false, text = false, quiet = false;
  int threads = 0;  // 0: all cores
  // Choices as typed (the library's own names, their defaults `options`' own), turned into
  // `options` by RunRefineCommand.
  std::string camera, radial, loss;
  bool no_priors = false, no_guided_matching = false, fixed_focal = false;
  RefineOptions options;
};

// Adds the command's description, arguments and options to `app` (gth-refine's own App, or the
// `refine` sub-command of gth-sfm's), writing into *cmd, which must outlive the parse.
void AddRefineCommand(CLI::App* app, RefineCommand* cmd);

// Runs a parsed command; returns the exit status (0 success, 1 error). Never throws: errors are
// printed as "<command>: error: <message>" on stderr, `command` being what the user typed
// ("gth-refine", "gth-sfm refine").
int RunRefineCommand(RefineCommand cmd, const std::string& command);

}  // namespace gth::refine
