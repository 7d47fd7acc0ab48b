// The options of one gth-sfm run: one struct per stage (each with a Check() that throws
// gth::Error naming the option), gathered in SfmOptions. The stages (sfm/stages.h) take the
// parts they use; what several stages need from more than one part (the network's input, the
// checks on the images) is derived once per run (InputChecksFor).
#pragma once

#include <string>
#include <vector>

#include "hunt/plan.h"
#include "image/preprocess.h"
#include "refine/options.h"
#include "refine/pose_priors.h"
#include "sfm/build_model.h"
#include "sfm/networks.h"

namespace gth::sfm {

// The images (ReadInputs).
struct InputOptions {
  std::string image_dir;
  // When set, exactly these files (of image_dir) in this order instead of the folder's listing
  // (gth-sfm import: the order the predictions were made in).
  std::vector<std::string> image_paths;
  int max_frames = 0;            // 0: all
  int stride = 1;                // every stride-th image
  bool skip_bad_images = false;  // skip unreadable images with a warning instead of stopping
  void Check() const;
};

// The network and its forward pass (LoadNetwork, InputFrames, RunForward).
struct NetworkOptions {
  NetworkKind kind = NetworkKind::kVggt;
  std::string weights;  // the network's model.safetensors
  std::string config;   // optional config JSON (defaults: VGGT-1B)
  image::VggtMode mode = image::VggtMode::kCrop;
  bool bf16 = false;  // bf16 products in the transformer blocks (docs/performance.md: the error)
  // Frame streaming whenever the plan has one shared anchor set: the anchors first, then the
  // other frames in batches of `batch` (0: all at once) against their cached keys and values.
  bool stream = true;
  int batch = 1;
  // A streamed pass checkpoints every finished frame beside the output (sfm/checkpoint.h); false:
  // finished frames of an earlier run of the same output are discarded, not reused.
  bool resume = true;
  // The network's input as VGGT's loader makes it (padded to the set's size later, InputFrames).
  image::VggtPreprocessOptions Preprocessing() const;
  void Check() const;
};

// kAuto: MegaLoc when its weights are set, else the DINO fallback.
enum class DescriptorKind { kAuto, kDino, kMegaloc };

// The frame descriptors that choose the anchors (ComputeDescriptors).
struct DescriptorOptions {
  DescriptorKind kind = DescriptorKind::kAuto;
  std::string weights;  // MegaLoc model.safetensors
  std::string config;   // optional MegaLoc config JSON (default: the real MegaLoc)
  bool megaloc() const {
    return kind == DescriptorKind::kMegaloc || (kind == DescriptorKind::kAuto && !weights.empty());
  }
  void Check() const;
};

// Memory and disk (PlanMemory).
struct MemoryOptions {
  // Refuse to run when the estimated peak exceeds this fraction of the available memory.
  double fraction = 0.9;
  // Where the layers the heads read are kept: kAuto = memory when it fits, else a temporary file.
  enum class Retain { kAuto, kMemory, kDisk } retain = Retain::kAuto;
  std::string spill_dir;  // temporary file location for kDisk (default $TMPDIR or /tmp)
  void Check() const;
};

// How an image's EXIF focal length is used (--exif-focal, docs/cameras.md): in place of the
// network's, as the refinement's focal prior (kPrior) or held by it like a given camera (kFixed);
// or not at all (kOff).
enum class ExifFocalUse { kPrior, kFixed, kOff };
const char* ExifFocalUseName(ExifFocalUse use);  // "prior", "fixed", "off"

// The cameras known before the network runs (ReadKnownCameras): every image's, of
// BuildModelOptions::camera_model (--camera-params), each image's from a COLMAP model
// (--cameras), or the EXIF focal length where neither is given. Given cameras are exported as
// they are and held by the refinement.
struct CameraOptions {
  std::vector<double> params;  // ORIGINAL pixels, CameraParamNames' order; empty: none given
  std::string model_dir;       // a COLMAP model whose images name each image's camera
  ExifFocalUse exif_focal = ExifFocalUse::kPrior;
  bool given() const { return !params.empty() || !model_dir.empty(); }
  // With the model options they go with (the camera model, --shared-camera, --points).
  void Check(const BuildModelOptions& model) const;
};


// Where the outputs go (WriteOutputs).
struct OutputOptions {
  std::string dir;
  bool overwrite = false;
  bool text = false;  // the model as TXT instead of BIN
  void Check() const;
};

struct SfmOptions {
  InputOptions inputs;
  NetworkOptions network;
  hunt::HuntOptions hunt = hunt::HuntOptions::Paper();
  DescriptorOptions descriptors;
  MemoryOptions memory;
  BuildModelOptions model;
  CameraOptions cameras;
  refine::PosePriorOptions pose_priors;  // refine/pose_priors.h
  bool refine = false;  // bundle adjustment of the feed-forward model (src/refine)
  refine::RefineOptions refine_options;
  OutputOptions output;
  void Check() const;  // every part, and the combinations
};

// What ReadInputs checks besides the images themselves, from the other stages' options: the
// network's input (each image is placed for it while decoded), names COLMAP's text format can
// hold (--text), one size for one shared camera (--shared-camera), and MegaLoc's own input.
struct InputChecks {
  image::VggtPreprocessOptions network_input;
  bool text_names = false;
  bool one_size = false;
  bool megaloc_input = false;
  // How a later stage decodes an original again (the colours, the import's check): as the
  // network's input was decoded, without repeating the decoder's messages heard in ReadInputs.
  image::LoadOptions Reread() const {
    image::LoadOptions load = network_input.load;
    load.log_warnings = false;
    return load;
  }
};
InputChecks InputChecksFor(const SfmOptions& options);

}  // namespace gth::sfm
