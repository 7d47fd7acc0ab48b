// The command-line options shared by `gth-sfm <images>` and `gth-sfm import`, so that both read
// the same way: those that shape the COLMAP model, and threads and verbosity.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "sfm/options.h"

namespace gth::tools {

struct SharedFlags {
  std::string camera_model = "PINHOLE", points = "depth", subsample = "voxel";
  std::string camera_params, exif_focal = "prior";  // as typed
  // --refine-radial as typed: refine::RadialRule's names, as `gth-sfm refine --radial` takes them.
  std::string refine_radial;
  int threads = 0;
  bool quiet = false, verbose = false;
  // Adds the model options to `app`, writing into *o (which must outlive the parse).
  void AddModel(CLI::App& app, sfm::SfmOptions* o);
  // Adds --threads, --quiet, --verbose (last in --help).
  void AddRun(CLI::App& app);
  // After the parse (from the command's callback): the choices given as words into *o, the known
  // cameras checked (a bad --camera-params is a usage error: CLI::ValidationError); the log level
  // and threads set.
  void Apply(sfm::SfmOptions* o) const;
};

}  // namespace gth::tools
