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

#include "hunt/plan.h"
#include "image/preprocess.h"
#include "sfm/build_model.h"
#include "sfm/networks.h"
#include "refine/options.h"

namespace gth::sfm {

// kAuto: MegaLoc when descriptor_weights is set, else the DINO fallback.
enum class DescriptorKind { kAuto, kDino, kMegaloc };

struct SfmOptions {
  NetworkKind network = NetworkKind::kVggt;
  std::string image_dir;
  // When set, exactly these files (of image_dir) in this order instead of the folder's listing
  // (gth-sfm import: the order the predictions were made in).
  std::vector<std::string> image_paths;
  std::string output_dir;
  std::string weights;  // the network's model.safetensors
  std::string config;   // optional config JSON (defaults: VGGT-1B)
  bool overwrite = false;
  bool text = false;              // write the model as TXT instead of BIN
  bool skip_bad_images = false;   // skip unreadable images with a warning instead of stopping
  int max_frames = 0;             // 0: all
  int stride = 1;                 // every stride-th image
  image::VggtMode mode = image::VggtMode::kCrop;
  hunt::HuntOptions hunt = hunt::HuntOptions::Paper();
  BuildModelOptions model;
  DescriptorKind descriptors = DescriptorKind::kAuto;
  std::string descriptor_weights;  // MegaLoc model.safetensors
  std::string descriptor_config;   // optional MegaLoc config JSON (default: the real MegaLoc)
  // Refuse to run when the estimated peak exceeds this fraction of the available memory.
  double memory_fraction = 0.9;
  // Where the layers the heads read are kept: kAuto = memory when it fits, else a temporary file.
  enum class Retain { kAuto, kMemory, kDisk } retain = Retain::kAuto;
  std::string spill_dir;  // temporary file location for kDisk (default $TMPDIR or /tmp)
  bool bf16 = false;      // bf16 products in the transformer blocks (README: measured error)
  // Frame streaming whenever the plan has one shared anchor set (VGGT): the anchors first, then
  // the other frames in batches of `batch` against their cached keys and values.
  bool stream = true;
  int batch = 1;
  // A streamed pass checkpoints every finished frame beside the output (sfm/checkpoint.h); false:
  // finished frames of an earlier run of the same output are discarded, not reused.
  bool resume = true;
  bool refine = false;    // bundle adjustment of the feed-forward model (src/refine)
  refine::RefineOptions refine_options;
  void Check() const;  // throws gth::Error naming the option
};

// Runs the pipeline; returns the report (also written to <output_dir>/report.json). Throws
// gth::Error on any failure, leaving no output folder behind (a streamed pass's finished frames
// stay in the checkpoint folder for the next start). In an MPI job (core/processes.h) every rank
// calls it: rank 0 does all but its share of the frame pass and returns the report; the others
// run their share and return null.
nlohmann::json RunSfm(const SfmOptions& options);

// Estimated peak memory (bytes) of the run: the network's estimate, the model being built, and
// the largest original image (decoded one at a time for the colours).
int64_t EstimateSfmPeakBytes(const SfmOptions& options, const Network& network, int frames, int width, int height,
                             int64_t largest_original_pixels, bool retained_on_disk);

// Throws gth::Error naming `dir` when its file system has less than `bytes` (plus a margin) free
// for `what`; an unknown free space passes.
void CheckFreeDisk(const std::string& dir, int64_t bytes, const std::string& what);

}  // namespace gth::sfm
