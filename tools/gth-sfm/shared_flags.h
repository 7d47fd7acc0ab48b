// The command-line options shared by `gth-sfm <images>` and `gth-sfm import`, so that both read
// the same way: those that shape the COLMAP model, and threads and verbosity.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "sfm/options.h"

namespace gth::tools {

struct SharedFlags {
  std::string camera_model = "PINHOLE", points = "depth", subsample = "voxel";
  // --refine-radial as typed: refine::RadialRule's names, as `gth-sfm refine --radial` takes them.
  std::string refine_radial;
  int threads = 0;
  bool quiet = false, verbose = false;
  // Adds the model options to `app`, writing into *o (which must outlive the parse).
  void AddModel(CLI::App& app, sfm::SfmOptions* o);
  // Adds --threads, --quiet, --verbose (last in --help).
  void AddRun(CLI::App& app);
  // After the parse: the choices given as words into *o; the log level and threads set.
  void Apply(sfm::SfmOptions* o) const;
};

}  // namespace gth::tools
