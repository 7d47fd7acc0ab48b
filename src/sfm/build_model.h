// Predictions (cameras, depth or point maps, confidences) -> a COLMAP sparse model in the
// coordinates of the ORIGINAL images: one camera per image (or one shared), cam_from_world
// poses, and 3D points that each carry their observation (image id, 2D keypoint), so images'
// points2D and points3D's tracks agree and COLMAP can refine the model. Where an image's camera
// is known (KnownIntrinsics), it replaces the network's, and the image's points lie on its
// (undistorted) rays at the network's depth rescaled by the known focal over the network's
// (docs/cameras.md).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "core/tensor.h"
#include "image/image.h"
#include "image/preprocess.h"
#include "sfm/cameras.h"

namespace gth::sfm {

enum class PointSource { kDepth, kPointMap };
enum class Subsample { kVoxel, kUniform };

struct BuildModelOptions {
  // SIMPLE_PINHOLE (the mean focal), PINHOLE, or SIMPLE_RADIAL, RADIAL, OPENCV (distortion 0
  // unless given).
  colmap::CameraModelId camera_model = colmap::CameraModelId::kPinhole;
  bool shared_camera = false;           // one camera for every image (they must share a size)
  PointSource points = PointSource::kDepth;  // depth unprojected with the predicted cameras
  double conf_threshold = 0;            // keep pixels with confidence >= this (VGGT's is >= 1)
  double conf_percentile = 50;          // and drop the lowest this-% of confidences (0: none)
  int64_t max_points = 100000;          // point budget after filtering (0: no limit)
  Subsample subsample = Subsample::kVoxel;  // how to meet the budget
  uint64_t seed = 0;                    // uniform subsampling
  // Multi-view tracks: each point is also observed in up to this many other frames (from
  // FramePredictions::track_candidates) where it projects onto image content whose predicted depth
  // agrees within `track_depth_tolerance` (relative) and whose confidence passes the filters.
  // 0: one observation per point.
  int max_track_views = 4;
  // Frames tried for a point's track (at least max_track_views), the most related first: bounds
  // the cost of a point and the candidate lists whatever the number of frames (trying every frame
  // made building the model quadratic in them: 8 s at 100 frames, 62 s at 300).
  int max_track_candidates = 32;
  double track_depth_tolerance = 0.03;
  // Points seen in fewer views stay out of the sparse model (points.ply keeps them): COLMAP's
  // models never hold single-view points and its bundle adjusters assert on them.
  int min_track_length = 2;
  void Check() const;                   // throws gth::Error naming the option
};

// One frame's maps in network pixels.
struct FrameMaps {
  Tensor depth, depth_conf;          // [H, W]
  Tensor world_points, points_conf;  // [H, W, 3], [H, W] (the point head)
};

struct FramePredictions {
  std::vector<NetworkCamera> cameras;  // per frame, network pixel convention
  // Every frame's maps, held here ...
  Tensor depth, depth_conf;            // [S, H, W] (kDepth)
  Tensor world_points, points_conf;    // [S, H, W, 3], [S, H, W] (kPointMap)
  // ... or, when these are empty, read one frame at a time (a streamed run's checkpoint), so
  // that building the model needs memory for a few frames only.
  std::function<FrameMaps(int frame)> load_maps;
  FrameMaps Maps(int frame) const;
  int width = 0, height = 0;           // network input size
  // For each frame, the other frames (most related first) its points may also be observed in.
  std::vector<std::vector<int>> track_candidates;
};

struct BuildModelStats {
  // Per frame, {known, network} focal length (geometric mean of fx, fy) in original pixels; known
  // 0 where the network's camera is used.
  std::vector<std::pair<double, double>> focals;
  int64_t candidate_pixels = 0;   // on image content (not padding), finite
  int64_t after_confidence = 0;   // passing both confidence filters
  int64_t points = 0;             // written
  int64_t observations = 0;       // track elements (points + extra views)
  double confidence_cutoff = 0;   // the effective threshold
  std::vector<double> confidence_sample;  // up to 10k confidences for the report's histogram
};

// `names` are the image file names stored in the model (image i + 1 is frame i). `known`: per
// frame, or empty when no camera is known; given cameras (KnownIntrinsics::camera) are all or
// none. Points are gray until ColourPoints. Memory does not grow with the frames: the maps are read frame by frame (a
// few passes, and a small cache for the tracks), and above kMaxCandidatesPerPoint times the point
// budget the confident pixels are thinned evenly (every 2nd, 4th, ... in frame order) before
// the subsampling.
constexpr int64_t kMaxCandidatesPerPoint = 50;
colmap::Reconstruction BuildReconstruction(const BuildModelOptions& options, const FramePredictions& predictions,
                                           const std::vector<image::ImageGeometry>& geometry,
                                           const std::vector<std::string>& names, BuildModelStats* stats,
                                           const std::vector<KnownIntrinsics>& known = {});

// Colours every point from the original image of its first observation, at that keypoint:
// `load_original(frame)` decodes frame `frame`'s original, one image at a time (so the originals
// are never all in memory).
void ColourPoints(colmap::Reconstruction* rec, const std::function<image::RgbImage(int frame)>& load_original);

// The model without the points whose track is shorter than `min_track_length`; points2D are
// re-indexed so tracks and observations stay consistent.
colmap::Reconstruction DropShortTracks(const colmap::Reconstruction& rec, int min_track_length);

// Writes `model` into `dir`/sparse/0 (binary or text).
void WriteSparseModel(const std::string& dir, const colmap::Reconstruction& model, bool text);
// Writes `dir`/database.db: cameras, images, the keypoints behind every observation of `model`,
// and the matches and two-view geometries its tracks imply, with the model's ids.
void WriteTrackDatabase(const std::string& dir, const colmap::Reconstruction& model);

}  // namespace gth::sfm
