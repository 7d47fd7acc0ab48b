// gth-sfm import: predictions written by the official PyTorch code (VGGT or Pi3, run anywhere)
// -> the same COLMAP model, tracks, database, refinement and report as a gth-sfm run.
//
// Accepted files: .npz (numpy.savez / savez_compressed), a single .npy is not enough (several
// arrays are needed), and .safetensors. Arrays may carry the leading batch axis of 1 the models
// return, and a trailing axis of 1 on the maps:
//   VGGT, raw outputs:  pose_enc [S, 9], depth [S, H, W(, 1)], depth_conf [S, H, W],
//                       world_points [S, H, W, 3], world_points_conf [S, H, W]
//   VGGT, demo form:    extrinsic [S, 3, 4] (cam_from_world, OpenCV axes) and intrinsic [S, 3, 3]
//                       (network pixels) in place of pose_enc; used when both are present
//   Pi3:                points, local_points [S, H, W, 3], conf [S, H, W(, 1)] (logits),
//                       camera_poses [S, 4, 4] (camera-to-world)
// Frame i is the i-th image of the folder in the order the official demos read it (file names
// sorted by bytes, Python's sorted()), or of --image-list.
//
// Where the network input sat in each original image is found from the arrays' H x W and the
// images' sizes: VGGT's loader in crop or pad mode (target 518), or Pi3's loader (every image
// resized to one size from the first image's), whichever reproduces H x W; or given (--mode,
// --target-size). The cameras are then mapped to original pixels exactly as for gth-sfm's own
// forward pass (sfm/cameras.h).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "image/preprocess.h"
#include "sfm/build_model.h"
#include "sfm/pipeline.h"

namespace gth::sfm {

// How the images were turned into the network input.
enum class ImportLayout {
  kAuto,    // whichever of the others gives the arrays' size (an ambiguity is an error)
  kCrop,    // VGGT's loader, mode="crop"
  kPad,     // VGGT's loader, mode="pad"
  kResize,  // every image resized to the arrays' W x H (Pi3's loader)
};
enum class ImportNetwork { kAuto, kVggt, kPi3 };

struct ImportOptions {
  std::string predictions;  // .npz or .safetensors
  ImportNetwork network = ImportNetwork::kAuto;
  ImportLayout layout = ImportLayout::kAuto;
  int target_size = 518;  // VGGT's loader (crop / pad)
  std::string image_list;  // optional text file: the image file names in frame order
  // The images, the model building, the refinement and the outputs (inputs, model, refine,
  // refine_options, output); the network, descriptors, token selection and memory are not used.
  SfmOptions sfm;
  void Check() const;  // throws gth::Error naming the option
};

// Runs the import; returns the report (also written to <output_dir>/report.json). Throws
// gth::Error naming the file and array on bad input, before anything is written: no output
// folder is left behind.
nlohmann::json RunImport(const ImportOptions& options);

// Pieces exposed for tests.
// The geometry of each image (original sizes {w, h}) in a network input of width x height for
// `layout` (kAuto: the one layout that fits). Throws gth::Error saying which layouts give what.
std::vector<image::ImageGeometry> ImportGeometry(const std::vector<std::array<int, 2>>& sizes, int width, int height,
                                                 ImportLayout layout, int target_size, ImportLayout* chosen);

}  // namespace gth::sfm
