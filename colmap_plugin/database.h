// COLMAP 3.8's SQLite feature database (database.db): cameras, images, keypoints, descriptors,
// raw matches and verified two-view geometries, with the exact schema `colmap database_creator`
// makes, so that COLMAP's own tools (point_triangulator, mapper, the GUI) read what we write.
//
// Facts of the format (checked against COLMAP 3.8's own databases, see tests/colmap):
//  - cameras(camera_id, model, width, height, params, prior_focal_length): params are the
//    model's parameters as float64 little-endian; prior_focal_length is 0 or 1.
//  - images(image_id, name UNIQUE, camera_id, prior_qw..prior_tz): image_id < 2147483647; the
//    priors are NULL when unknown (as COLMAP's feature_extractor leaves them without GPS data).
//  - keypoints / descriptors(image_id, rows, cols, data): rows = number of features; keypoints
//    are float32 with cols 2 (x, y), 4 (x, y, scale, orientation) or 6 (x, y, a11, a12, a21,
//    a22: the affine shape, identity = 1 0 0 1) — COLMAP's SIFT writes 6; descriptors are uint8
//    with cols 128 for SIFT. Keypoint coordinates use the model's convention (top-left corner
//    of the top-left pixel at 0, 0).
//  - matches / two_view_geometries(pair_id, rows, cols = 2, data): uint32 pairs
//    (point2D_idx in image_id1, point2D_idx in image_id2), pair_id = image_id1 * 2147483647 +
//    image_id2 with image_id1 < image_id2; an empty list is stored as rows 0, cols 2, data NULL.
//    two_view_geometries adds config (TwoViewConfig), F, E, H (9 float64, row-major, such that
//    x2^T F x1 = 0) and qvec (4 float64, qw qx qy qz), tvec (3 float64): cam2_from_cam1; COLMAP
//    stores zeros there when it estimated no relative pose, and NULL blobs for failed pairs.
//  - PRAGMA user_version = 3800.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "colmap_plugin/reconstruction.h"

namespace gth::colmap {

// Image ids in a database are below this (COLMAP's kMaxNumImages); pair ids are built from it.
constexpr uint64_t kMaxDatabaseImageId = 2147483647;

// pair_id of two distinct images, independent of their order.
uint64_t ImagePairToPairId(image_t image_id1, image_t image_id2);
// The (smaller, larger) image ids of a pair_id.
std::pair<image_t, image_t> PairIdToImagePair(uint64_t pair_id);

struct FeatureMatch {
  uint32_t point2D_idx1 = 0;  // index into the keypoints of the pair's first (smaller id) image
  uint32_t point2D_idx2 = 0;
  bool operator==(const FeatureMatch& o) const {
    return point2D_idx1 == o.point2D_idx1 && point2D_idx2 == o.point2D_idx2;
  }
};

// COLMAP's TwoViewGeometry::ConfigurationType values.
enum class TwoViewConfig : int {
  kUndefined = 0,
  kDegenerate = 1,
  kCalibrated = 2,
  kUncalibrated = 3,
  kPlanar = 4,
  kPanoramic = 5,
  kPlanarOrPanoramic = 6,
  kWatermark = 7,
  kMultiple = 8,
};

struct TwoViewGeometry {
  int config = static_cast<int>(TwoViewConfig::kUndefined);  // a TwoViewConfig value
  std::vector<FeatureMatch> inlier_matches;
  // Absent = NULL blob. Relative to the pair's order: x2^T F x1 = 0, x2 ~ H x1.
  std::optional<Eigen::Matrix3d> F, E, H;
  std::optional<Rigid3d> cam2_from_cam1;  // qvec / tvec (qvec may be all zero, see above)
  // The same geometry seen from the other image: F, E transposed, H inverted, the relative pose
  // inverted (unless its quaternion is zero), the matches' columns swapped.
  TwoViewGeometry Swapped() const;
};

// Feature rows: keypoints float32 rows x {2, 4, 6}, descriptors uint8 rows x cols.
using Keypoints = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Descriptors = Eigen::Matrix<uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct DatabaseCamera {
  Camera camera;
  bool prior_focal_length = false;  // true: the focal length is known (COLMAP trusts it more)
};

struct DatabaseImage {
  image_t image_id = 0;
  std::string name;  // relative to the --image_path given to COLMAP
  camera_t camera_id = 0;
  std::optional<Eigen::Vector4d> prior_q;  // prior_qw, prior_qx, prior_qy, prior_qz
  std::optional<Eigen::Vector3d> prior_t;  // prior_tx, prior_ty, prior_tz
};

// The whole content of a database in memory. Pairs are keyed (smaller id, larger id) and their
// data is oriented that way; SetMatches / SetTwoViewGeometry take either order and reorient.
struct Database {
  std::map<camera_t, DatabaseCamera> cameras;
  std::map<image_t, DatabaseImage> images;
  std::map<image_t, Keypoints> keypoints;
  std::map<image_t, Descriptors> descriptors;
  std::map<std::pair<image_t, image_t>, std::vector<FeatureMatch>> matches;
  std::map<std::pair<image_t, image_t>, TwoViewGeometry> two_view_geometries;

  // `matches` index keypoints of image_id1 (point2D_idx1) and image_id2 (point2D_idx2).
  void SetMatches(image_t image_id1, image_t image_id2, std::vector<FeatureMatch> matches);
  void SetTwoViewGeometry(image_t image_id1, image_t image_id2, TwoViewGeometry geometry);
};

// A CALIBRATED two-view geometry from a known relative pose: E = [t]x R, F = K2^-T E K1^-1 (the
// cameras' focal lengths and principal points), the pose itself, and these inliers (indices into
// the keypoints of camera1's image, then camera2's).
TwoViewGeometry CalibratedTwoViewGeometry(const Camera& camera1, const Camera& camera2, const Rigid3d& cam2_from_cam1,
                                          std::vector<FeatureMatch> inliers);

struct DatabaseFromReconstructionOptions {
  // Stored in cameras.prior_focal_length (default: the model's intrinsics are known).
  bool prior_focal_length = true;
  // Keypoint columns: 2 (x, y) or 6 (x, y and the identity affine shape, as COLMAP's SIFT).
  int keypoint_cols = 6;
  // Also store, for every pair of images that share points3D, the matches implied by the tracks
  // as raw matches and as a CALIBRATED two-view geometry with E, F (from the poses and the
  // cameras' focal lengths and principal points) and cam2_from_cam1.
  bool matches_from_tracks = true;
  // Pairs with fewer shared points are left out (COLMAP's Mapper.min_num_matches is 15).
  int min_num_matches = 1;
  void Check() const;  // throws gth::Error naming the option
};

// A database with the same camera and image ids as `rec` (which must be valid, see
// ValidateReconstruction): cameras, images (no priors), keypoints = each image's points2D in
// order (so point2D_idx = keypoint row), and the options' matches.
Database DatabaseFromReconstruction(const Reconstruction& rec,
                                    const DatabaseFromReconstructionOptions& options = {});

// Problems that would make COLMAP reject or misread `db` (empty = fine): ids out of range,
// key/id mismatches, images of missing cameras, features of missing images, keypoint cols not
// 2/4/6, pairs not ordered or of missing images, match indices beyond a keypoint count,
// parameter counts that do not match the camera model, duplicate image names.
std::vector<std::string> ValidateDatabase(const Database& db, size_t max_problems = 100);

// Writes `db` as a new COLMAP 3.8 database at `path`, atomically: everything goes into
// `path.tmp-<pid>` in one transaction, which is closed and renamed over `path` (an existing file
// there is replaced, together with any stale `-wal` / `-shm` / `-journal` companion). Throws
// gth::Error naming the path and the problem (validation first, see ValidateDatabase).
void WriteDatabase(const std::string& path, const Database& db);

// Reads a COLMAP database (3.8 schema; also one COLMAP wrote) read-only. Throws gth::Error naming
// the file and the table / row for a missing table, a blob whose size disagrees with rows x cols,
// an unknown camera model or a wrong parameter count.
Database ReadDatabase(const std::string& path);

}  // namespace gth::colmap
