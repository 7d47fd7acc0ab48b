// gth-sfm's main job: an image folder in, a COLMAP sparse model out. The stages, each a function
// with a typed result, are in sfm/stages.h:
//   inputs (listed, every image checked) -> weights bound -> the network's input geometry ->
//   memory and disk planned (a run that would not fit stops with what to change) -> frame
//   descriptors (MegaLoc, or the network's DINO tokens) -> forward pass (frame-streamed with
//   checkpoints and MPI ranks, or layer-major) -> model (cameras, poses, points and tracks in
//   original-image pixels) -> refinement (optional) -> outputs (sparse/0, points.ply,
//   database.db, report.json, report.html), written to a staging folder renamed into place
//   when complete.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sfm/networks.h"
#include "sfm/options.h"

namespace gth::sfm {

// Runs the pipeline; returns the report (also written to <output_dir>/report.json). Throws
// gth::Error on any failure, leaving no output folder behind (a streamed pass's finished frames
// stay in the checkpoint folder for the next start). In an MPI job (core/processes.h) every rank
// calls it: rank 0 does all but its share of the frame pass and returns the report; the others
// run their share and return null.
nlohmann::json RunSfm(const SfmOptions& options);

}  // namespace gth::sfm
