// The command-line options that shape the COLMAP model, shared by `gth-sfm <images>` and
// `gth-sfm import` so that both read the same way.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "sfm/pipeline.h"

namespace gth::tools {

struct ModelFlags {
  std::string camera_model = "PINHOLE", points = "depth", subsample = "voxel";
  bool refine_radial = false;
  // Adds the options to `app`, writing into *o (which must outlive the parse).
  void Add(CLI::App& app, sfm::SfmOptions* o);
  // After the parse: the choices given as words, into *o.
  void Apply(sfm::SfmOptions* o) const;
};

}  // namespace gth::tools
