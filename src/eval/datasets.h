// Readers for the benchmark datasets' folder layouts, with the GoToHunt protocol's frame
// sampling and depth conventions (docs/evaluation.md §5). Each reader returns one
// sequence: frames in order, with image and depth paths, GT camera poses (world_from_cam, OpenCV
// camera axes: x right, y down, z forward) and the depth decoding rule.
//
//   7-Scenes    <scene>/TestSplit.txt ("sequence3" lines) -> <scene>/seq-03/
//               frame-000000.color.png, frame-000000.depth.proj.png (or .depth.png),
//               frame-000000.pose.txt (4x4 camera-to-world). Frames [::2]. Depth: 65535 -> 0,
//               / 1000, then > 10 or < 1e-3 -> 0. K = (525, 525, 320, 240). Depth cap 10.
//   NRGBD       <scene>/images/img<i>.png, depth/depth<i>.png, poses.txt (4 rows per pose,
//               camera-to-world in OpenGL axes, converted to OpenCV by flipping y and z;
//               a pose with "nan" becomes the identity). Frames by index i, [::5]. Depth:
//               / 1000, > 10 or < 1e-3 -> 0. fx = fy = 554.256, cx = 320, cy = 240. Cap 10.
//   TUM RGB-D   rgb.txt / depth.txt / groundtruth.txt ("timestamp tx ty tz qx qy qz qw",
//               camera-to-world); each rgb frame takes the nearest depth and pose within 0.02 s
//               (a frame with none keeps no pose / no depth). Depth / 5000. Sampling as given.
//   TUM-Dyn.    MonST3R's preparation: <seq>/rgb_90/ and groundtruth_90.txt (one pose per image,
//               in order). Without rgb_90/ the raw TUM layout is read and sampled [::3][:90] as
//               that preparation does. Pose only; kf_every 1.
//   Bonn        MonST3R's preparation: <seq>/rgb_110/ and depth_110/ (frames 30-139 of the
//               sequence); without them rgb/ and depth/ sorted by name, [30:140]. Depth / 5000.
//               Depth only (no GT poses are read); kf_every 1. Cap 70.
// Every problem (missing folder or file, malformed line, count mismatch) throws gth::Error
// naming the file.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "eval/depth_metrics.h"
#include "eval/model_eval.h"

namespace gth::eval {

enum class DatasetKind { kSevenScenes, kNrgbd, kTumRgbd, kTumDynamics, kBonn };
// "7scenes", "nrgbd", "tum", "tum-dynamics", "bonn".
const char* DatasetKindName(DatasetKind kind);
// Parses those names; gth::Error otherwise.
DatasetKind ParseDatasetKind(const std::string& name);

struct DatasetFrame {
  std::string name;  // image file name without folders: predictions are matched by it
  std::string image_path;
  std::string depth_path;  // empty where the dataset has no depth
  std::optional<Eigen::Isometry3d> world_from_cam;
  double timestamp = 0;  // TUM timestamps; the frame index elsewhere
};

struct DatasetSequence {
  DatasetKind kind = DatasetKind::kSevenScenes;
  std::string name;                            // the sequence folder
  double fx = 0, fy = 0, cx = 0, cy = 0;       // 0 where the protocol gives no intrinsics
  double depth_divisor = 1000;                 // metres = PNG value / depth_divisor
  bool zero_65535 = false;                     // 7-Scenes: 65535 marks invalid
  std::optional<double> valid_min, valid_max;  // decoded depths outside become 0
  std::optional<double> eval_max_depth;        // the depth protocol's cap (DefaultMaxDepth)
  std::vector<DatasetFrame> frames;
};

struct DatasetOptions {
  // Keep every kf_every-th frame; 0 = the protocol's value (7-Scenes 2, NRGBD 5, others 1).
  int kf_every = 0;
  // Keep at most this many frames after sampling; 0 = all.
  int max_frames = 0;
  void Check() const;
};

// One sequence folder of the given layout.
DatasetSequence ReadDatasetSequence(DatasetKind kind,
                                    const std::string& dir,
                                    const DatasetOptions& options = {});
// 7-Scenes scene folder: the sequences listed in its TestSplit.txt.
std::vector<DatasetSequence> ReadSevenScenesTestSplit(const std::string& scene_dir,
                                                      const DatasetOptions& options = {});

// The frame's depth in metres with the sequence's rules (invalid = 0). gth::Error naming the file
// when it cannot be read or is not a 16-bit (or 8-bit) single-channel PNG.
DepthMap ReadDatasetDepth(const DatasetSequence& seq, const DatasetFrame& frame);

// The frames that have GT poses, in order.
std::vector<NamedPose> SequencePoses(const DatasetSequence& seq);

}  // namespace gth::eval
