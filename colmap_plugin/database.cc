#include "colmap_plugin/database.h"

#include <fcntl.h>
#include <sqlite3.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>
#include <unordered_set>

#include "colmap_plugin/little_endian.h"
#include "core/check.h"
#include "core/fs.h"

namespace fs = std::filesystem;

namespace gth::colmap {

namespace {

using internal::GetF32;
using internal::GetF64;
using internal::GetU32;
using internal::PutF32;
using internal::PutF64;
using internal::PutU32;

// The schema exactly as COLMAP 3.8 creates it (`colmap database_creator`, then
// `SELECT sql FROM sqlite_master`), in its order; tests compare ours with a real one.
constexpr const char* kSchema[] = {
    "CREATE TABLE cameras   (camera_id            INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,"
    "    model                INTEGER                             NOT NULL,"
    "    width                INTEGER                             NOT NULL,"
    "    height               INTEGER                             NOT NULL,"
    "    params               BLOB,"
    "    prior_focal_length   INTEGER                             NOT NULL)",
    "CREATE TABLE images   (image_id   INTEGER  PRIMARY KEY AUTOINCREMENT  NOT NULL,"
    "    name       TEXT                                NOT NULL UNIQUE,"
    "    camera_id  INTEGER                             NOT NULL,"
    "    prior_qw   REAL,    prior_qx   REAL,    prior_qy   REAL,    prior_qz   REAL,"
    "    prior_tx   REAL,    prior_ty   REAL,    prior_tz   REAL,"
    "CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),"
    "FOREIGN KEY(camera_id) REFERENCES cameras(camera_id))",
    "CREATE UNIQUE INDEX index_name ON images(name)",
    "CREATE TABLE keypoints   (image_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows      INTEGER               NOT NULL,"
    "    cols      INTEGER               NOT NULL,"
    "    data      BLOB,"
    "FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
    "CREATE TABLE descriptors   (image_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows      INTEGER               NOT NULL,"
    "    cols      INTEGER               NOT NULL,"
    "    data      BLOB,"
    "FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
    "CREATE TABLE matches   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows     INTEGER               NOT NULL,"
    "    cols     INTEGER               NOT NULL,"
    "    data     BLOB)",
    "CREATE TABLE two_view_geometries   (pair_id  INTEGER  PRIMARY KEY  NOT NULL,"
    "    rows     INTEGER               NOT NULL,"
    "    cols     INTEGER               NOT NULL,"
    "    data     BLOB,"
    "    config   INTEGER               NOT NULL,"
    "    F        BLOB,"
    "    E        BLOB,"
    "    H        BLOB,"
    "    qvec     BLOB,"
    "    tvec     BLOB)",
};
constexpr int kUserVersion = 3800;  // what COLMAP 3.8 sets (PRAGMA user_version)

// --- sqlite3 handles with the file name in every message.
class Sqlite {
 public:
  Sqlite(const std::string& path, int flags, const std::string& label) : label_(label) {
    int rc = sqlite3_open_v2(path.c_str(), &db_, flags, nullptr);
    if (rc != SQLITE_OK) {
      std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
      sqlite3_close(db_);
      db_ = nullptr;
      GTH_FAIL() << label_ << ": cannot open database (" << msg << ")";
    }
    sqlite3_extended_result_codes(db_, 1);
  }
  ~Sqlite() { Close(); }
  Sqlite(const Sqlite&) = delete;
  Sqlite& operator=(const Sqlite&) = delete;

  void Close() {
    if (db_) sqlite3_close_v2(db_);
    db_ = nullptr;
  }
  void Exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      std::string msg = Why(err ? err : sqlite3_errmsg(db_));
      sqlite3_free(err);
      GTH_FAIL() << label_ << ": " << msg << " (in: " << sql.substr(0, 60) << ")";
    }
  }
  [[noreturn]] void Fail(const std::string& context) const {
    throw Error(label_ + ": " + context + ": " + Why(sqlite3_errmsg(db_)));
  }
  sqlite3* get() const { return db_; }
  const std::string& label() const { return label_; }

 private:
  // SQLite's `message`, or for a failed write the system's reason and what to do (core/fs.h): a
  // full disk is SQLITE_FULL (our files have no page limit), another failed write an I/O error
  // whose errno the file keeps (sqlite3_system_errno is often cleared by the rollback that
  // follows); the file-size limit is EFBIG.
  std::string Why(const std::string& message) const {
    const int code = sqlite3_extended_errcode(db_) & 0xff;
    if (code == SQLITE_FULL) return DescribeWriteError(ENOSPC);
    int err = 0;
    if (code == SQLITE_IOERR &&
        sqlite3_file_control(db_, "main", SQLITE_FCNTL_LAST_ERRNO, &err) == SQLITE_OK && err != 0)
      return DescribeWriteError(err);
    return message;
  }
  sqlite3* db_ = nullptr;
  std::string label_;
};

class Statement {
 public:
  Statement(Sqlite& db, const std::string& sql) : db_(db) {
    if (sqlite3_prepare_v2(db.get(), sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      db.Fail("cannot prepare '" + sql.substr(0, 60) + "'");
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  void BindInt(int i, int64_t v) { Check(sqlite3_bind_int64(stmt_, i, v)); }
  void BindDouble(int i, double v) { Check(sqlite3_bind_double(stmt_, i, v)); }
  void BindNull(int i) { Check(sqlite3_bind_null(stmt_, i)); }
  void BindText(int i, const std::string& s) {
    Check(sqlite3_bind_text(stmt_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT));
  }
  // An empty blob is stored as NULL, as COLMAP does.
  void BindBlob(int i, const std::string& bytes) {
    if (bytes.empty()) {
      BindNull(i);
    } else {
      Check(sqlite3_bind_blob64(stmt_, i, bytes.data(), bytes.size(), SQLITE_TRANSIENT));
    }
  }
  // Runs an INSERT; `what` names the row for the message.
  void Insert(const std::string& what) {
    if (sqlite3_step(stmt_) != SQLITE_DONE) db_.Fail("cannot insert " + what);
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  // SELECT: true while there is a row.
  bool Step() {
    int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) db_.Fail("query failed");
    return false;
  }
  int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  double Double(int col) const { return sqlite3_column_double(stmt_, col); }
  bool IsNull(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
  std::string Text(int col) const {
    const unsigned char* p = sqlite3_column_text(stmt_, col);
    int n = sqlite3_column_bytes(stmt_, col);
    return p ? std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(n)) : "";
  }
  // Blob bytes (empty for NULL); valid until the next Step.
  std::pair<const uint8_t*, size_t> Blob(int col) const {
    const void* p = sqlite3_column_blob(stmt_, col);
    int n = sqlite3_column_bytes(stmt_, col);
    return {static_cast<const uint8_t*>(p), p ? static_cast<size_t>(n) : 0};
  }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK) db_.Fail("cannot bind a value");
  }
  Sqlite& db_;
  sqlite3_stmt* stmt_ = nullptr;
};

// --- blob encodings.
std::string EncodeMatches(const std::vector<FeatureMatch>& matches) {
  std::string out;
  out.reserve(matches.size() * 8);
  for (const FeatureMatch& m : matches) {
    PutU32(out, m.point2D_idx1);
    PutU32(out, m.point2D_idx2);
  }
  return out;
}
std::string EncodeMatrix(const Eigen::Matrix3d& m) {
  std::string out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) PutF64(out, m(r, c));  // row-major
  }
  return out;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

bool QuaternionIsZero(const Eigen::Quaterniond& q) { return q.coeffs().isZero(0); }

// Throws "<label>: <table> row <id>: <problem>".
[[noreturn]] void FailRow(const std::string& label,
                          const char* table,
                          int64_t id,
                          const std::string& problem) {
  throw Error(label + ": table " + table + ", row " + std::to_string(id) + ": " + problem);
}

// rows x cols x elem_size == blob size, with the counts checked before multiplying.
void CheckBlob(const std::string& label,
               const char* table,
               int64_t id,
               int64_t rows,
               int64_t cols,
               size_t elem_size,
               size_t bytes) {
  if (rows < 0 || cols < 0) {
    FailRow(label, table, id,
            "negative rows or cols (" + std::to_string(rows) + " x " + std::to_string(cols) + ")");
  }
  uint64_t r = static_cast<uint64_t>(rows), c = static_cast<uint64_t>(cols);
  // Divisions only, so that absurd counts cannot overflow.
  bool ok = (r == 0 || c == 0) ? bytes == 0 && (r == 0 || c != 0)
                               : bytes % elem_size == 0 && (bytes / elem_size) % r == 0 &&
                                     (bytes / elem_size) / r == c;
  if (r > 0 && c == 0) ok = false;
  if (!ok) {
    FailRow(label, table, id,
            std::to_string(rows) + " x " + std::to_string(cols) + " values of " +
                std::to_string(elem_size) + " bytes do not match the blob's " +
                std::to_string(bytes) + " bytes");
  }
}

std::optional<Eigen::Matrix3d> ReadMatrixBlob(const std::string& label,
                                              int64_t pair_id,
                                              const char* name,
                                              std::pair<const uint8_t*, size_t> blob) {
  if (blob.second == 0) return std::nullopt;
  if (blob.second != 72) {
    FailRow(label, "two_view_geometries", pair_id,
            std::string(name) + " has " + std::to_string(blob.second) + " bytes, not 9 doubles");
  }
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = GetF64(blob.first + 8 * (3 * r + c));
  }
  return m;
}

std::vector<FeatureMatch> DecodeMatches(const std::string& label,
                                        const char* table,
                                        int64_t pair_id,
                                        int64_t rows,
                                        int64_t cols,
                                        std::pair<const uint8_t*, size_t> blob) {
  if (rows > 0 && cols != 2) {
    FailRow(label, table, pair_id, "matches have " + std::to_string(cols) + " cols, not 2");
  }
  CheckBlob(label, table, pair_id, rows, cols, 4, blob.second);
  std::vector<FeatureMatch> matches(static_cast<size_t>(rows));
  for (size_t k = 0; k < matches.size(); ++k) {
    matches[k].point2D_idx1 = GetU32(blob.first + 8 * k);
    matches[k].point2D_idx2 = GetU32(blob.first + 8 * k + 4);
  }
  return matches;
}

// "pair (1, 2)", as the messages about a pair's rows name it.
std::string PairLabel(const std::pair<image_t, image_t>& ids) {
  return "pair (" + std::to_string(ids.first) + ", " + std::to_string(ids.second) + ")";
}

std::pair<image_t, image_t> DecodePairId(const std::string& label,
                                         const char* table,
                                         int64_t pair_id) {
  if (pair_id < 0) FailRow(label, table, pair_id, "negative pair_id");
  std::pair<image_t, image_t> ids = PairIdToImagePair(static_cast<uint64_t>(pair_id));
  if (ids.first >= ids.second || ids.first >= kMaxDatabaseImageId) {
    FailRow(label, table, pair_id, "pair_id does not encode two ordered image ids");
  }
  return ids;
}

}  // namespace

uint64_t ImagePairToPairId(image_t image_id1, image_t image_id2) {
  uint64_t a = std::min(image_id1, image_id2), b = std::max(image_id1, image_id2);
  return a * kMaxDatabaseImageId + b;
}

std::pair<image_t, image_t> PairIdToImagePair(uint64_t pair_id) {
  uint64_t id2 = pair_id % kMaxDatabaseImageId;
  uint64_t id1 = (pair_id - id2) / kMaxDatabaseImageId;
  return {static_cast<image_t>(id1), static_cast<image_t>(id2)};
}

TwoViewGeometry TwoViewGeometry::Swapped() const {
  TwoViewGeometry s = *this;
  for (FeatureMatch& m : s.inlier_matches) std::swap(m.point2D_idx1, m.point2D_idx2);
  if (F) s.F = F->transpose();
  if (E) s.E = E->transpose();
  if (H) s.H = H->inverse();
  if (cam2_from_cam1 && !QuaternionIsZero(cam2_from_cam1->rotation)) {
    s.cam2_from_cam1 = cam2_from_cam1->Inverse();
  }
  return s;
}

void Database::SetMatches(image_t image_id1,
                          image_t image_id2,
                          std::vector<FeatureMatch> pair_matches) {
  GTH_CHECK(image_id1 != image_id2) << "a pair needs two different images (" << image_id1 << ")";
  if (image_id1 > image_id2) {
    for (FeatureMatch& m : pair_matches) std::swap(m.point2D_idx1, m.point2D_idx2);
    std::swap(image_id1, image_id2);
  }
  matches[{image_id1, image_id2}] = std::move(pair_matches);
}

void Database::SetTwoViewGeometry(image_t image_id1, image_t image_id2, TwoViewGeometry geometry) {
  GTH_CHECK(image_id1 != image_id2) << "a pair needs two different images (" << image_id1 << ")";
  if (image_id1 > image_id2) {
    two_view_geometries[{image_id2, image_id1}] = geometry.Swapped();
  } else {
    two_view_geometries[{image_id1, image_id2}] = std::move(geometry);
  }
}

void DatabaseFromReconstructionOptions::Check() const {
  GTH_USER_CHECK(keypoint_cols == 2 || keypoint_cols == 6)
      << "DatabaseFromReconstructionOptions.keypoint_cols: must be 2 or 6, got " << keypoint_cols;
  GTH_USER_CHECK(min_num_matches >= 1)
      << "DatabaseFromReconstructionOptions.min_num_matches: must be >= 1, got " << min_num_matches;
}

TwoViewGeometry CalibratedTwoViewGeometry(const Camera& camera1, const Camera& camera2, const Rigid3d& cam2_from_cam1,
                                          std::vector<FeatureMatch> inliers) {
  TwoViewGeometry geometry;
  geometry.config = static_cast<int>(TwoViewConfig::kCalibrated);
  geometry.inlier_matches = std::move(inliers);
  const Eigen::Matrix3d e = Skew(cam2_from_cam1.translation) * cam2_from_cam1.rotation.toRotationMatrix();
  geometry.E = e;
  geometry.F = CalibrationMatrix(camera2).inverse().transpose() * e * CalibrationMatrix(camera1).inverse();
  geometry.cam2_from_cam1 = cam2_from_cam1;
  return geometry;
}

Database DatabaseFromReconstruction(const Reconstruction& rec,
                                    const DatabaseFromReconstructionOptions& options) {
  options.Check();
  std::vector<ModelProblem> problems = ValidateReconstruction(rec, 1);
  GTH_USER_CHECK(problems.empty())
      << "cannot build a database from an inconsistent model: " << problems.front().message;
  Database db;
  for (const auto& [id, camera] : rec.cameras) {
    db.cameras[id] = DatabaseCamera{camera, options.prior_focal_length};
  }
  for (const auto& [id, image] : rec.images) {
    GTH_USER_CHECK(id < kMaxDatabaseImageId)
        << "image " << id << ": id too large for a COLMAP database (must be < "
        << kMaxDatabaseImageId << ")";
    DatabaseImage& dbi = db.images[id];
    dbi.image_id = id;
    dbi.name = image.name;
    dbi.camera_id = image.camera_id;
    Keypoints kp =
        Keypoints::Zero(static_cast<Eigen::Index>(image.points2D.size()), options.keypoint_cols);
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      Eigen::Index r = static_cast<Eigen::Index>(k);
      kp(r, 0) = static_cast<float>(image.points2D[k].xy.x());
      kp(r, 1) = static_cast<float>(image.points2D[k].xy.y());
      if (options.keypoint_cols == 6) {
        kp(r, 2) = 1;  // a11, a12, a21, a22: identity shape
        kp(r, 5) = 1;
      }
    }
    db.keypoints[id] = std::move(kp);
  }
  if (!options.matches_from_tracks) return db;

  std::map<std::pair<image_t, image_t>, std::vector<FeatureMatch>> pairs;
  for (const auto& [pid, point] : rec.points3D) {
    const std::vector<TrackElement>& track = point.track;
    for (size_t a = 0; a < track.size(); ++a) {
      for (size_t b = a + 1; b < track.size(); ++b) {
        TrackElement e1 = track[a], e2 = track[b];
        if (e1.image_id == e2.image_id) continue;
        if (e1.image_id > e2.image_id) std::swap(e1, e2);
        pairs[{e1.image_id, e2.image_id}].push_back({e1.point2D_idx, e2.point2D_idx});
      }
    }
  }
  for (auto& [ids, pair_matches] : pairs) {
    if (static_cast<int64_t>(pair_matches.size()) < options.min_num_matches) continue;
    const Image& image1 = rec.images.at(ids.first);
    const Image& image2 = rec.images.at(ids.second);
    Rigid3d rel;
    Eigen::Quaterniond q1 = image1.cam_from_world.rotation.normalized();
    Eigen::Quaterniond q2 = image2.cam_from_world.rotation.normalized();
    rel.rotation = (q2 * q1.conjugate()).normalized();
    rel.translation =
        image2.cam_from_world.translation - rel.rotation * image1.cam_from_world.translation;
    db.two_view_geometries[ids] = CalibratedTwoViewGeometry(
        rec.cameras.at(image1.camera_id), rec.cameras.at(image2.camera_id), rel, pair_matches);
    db.matches[ids] = std::move(pair_matches);
  }
  return db;
}

std::vector<std::string> ValidateDatabase(const Database& db, size_t max_problems) {
  std::vector<std::string> problems;
  auto add = [&](const std::string& p) {
    if (problems.size() < max_problems) problems.push_back(p);
  };
  for (const auto& [id, dbc] : db.cameras) {
    const Camera& c = dbc.camera;
    std::string prefix = "camera " + std::to_string(id) + ": ";
    if (c.camera_id != id) add(prefix + "stored under a different key than its camera_id");
    int expected = CameraModelNumParams(c.model_id);
    if (expected < 0) {
      add(prefix + "unknown camera model id " + std::to_string(static_cast<int>(c.model_id)));
    } else if (static_cast<int>(c.params.size()) != expected) {
      add(prefix + "model " + CameraModelName(c.model_id) + " takes " + std::to_string(expected) +
          " parameters, got " + std::to_string(c.params.size()));
    }
    if (c.width > static_cast<uint64_t>(INT64_MAX) || c.height > static_cast<uint64_t>(INT64_MAX)) {
      add(prefix + "width or height out of range");
    }
  }
  std::unordered_set<std::string> names;
  for (const auto& [id, image] : db.images) {
    std::string prefix = "image " + std::to_string(id) + ": ";
    if (image.image_id != id) add(prefix + "stored under a different key than its image_id");
    if (id >= kMaxDatabaseImageId) {
      add(prefix + "id must be < " + std::to_string(kMaxDatabaseImageId));
    }
    if (db.cameras.count(image.camera_id) == 0) {
      add(prefix + "camera " + std::to_string(image.camera_id) + " does not exist");
    }
    if (!names.insert(image.name).second) add(prefix + "name '" + image.name + "' is not unique");
  }
  for (const auto& [id, kp] : db.keypoints) {
    std::string prefix = "keypoints of image " + std::to_string(id) + ": ";
    if (db.images.count(id) == 0) add(prefix + "image does not exist");
    if (kp.rows() > 0 && kp.cols() != 2 && kp.cols() != 4 && kp.cols() != 6) {
      add(prefix + std::to_string(kp.cols()) + " cols (COLMAP reads 2, 4 or 6)");
    }
  }
  for (const auto& [id, d] : db.descriptors) {
    if (db.images.count(id) == 0) {
      add("descriptors of image " + std::to_string(id) + ": image does not exist");
    }
  }
  auto check_pair = [&](const std::pair<image_t, image_t>& ids,
                        const std::vector<FeatureMatch>& matches, const char* what) {
    std::string prefix = std::string(what) + " of " + PairLabel(ids) + ": ";
    if (ids.first >= ids.second) {
      add(prefix + "the pair must be ordered (smaller id first)");
      return;
    }
    for (image_t id : {ids.first, ids.second}) {
      if (db.images.count(id) == 0) add(prefix + "image " + std::to_string(id) + " does not exist");
    }
    auto rows = [&](image_t id) -> int64_t {
      auto it = db.keypoints.find(id);
      return it == db.keypoints.end() ? -1 : static_cast<int64_t>(it->second.rows());
    };
    int64_t n1 = rows(ids.first), n2 = rows(ids.second);
    for (size_t k = 0; k < matches.size(); ++k) {
      if (static_cast<int64_t>(matches[k].point2D_idx1) >= n1 ||
          static_cast<int64_t>(matches[k].point2D_idx2) >= n2) {
        add(prefix + "match " + std::to_string(k) + " (" + std::to_string(matches[k].point2D_idx1) +
            ", " + std::to_string(matches[k].point2D_idx2) + ") is beyond the images' keypoints (" +
            std::to_string(std::max<int64_t>(n1, 0)) + ", " +
            std::to_string(std::max<int64_t>(n2, 0)) + ")");
        break;
      }
    }
  };
  for (const auto& [ids, m] : db.matches) check_pair(ids, m, "matches");
  for (const auto& [ids, g] : db.two_view_geometries) {
    check_pair(ids, g.inlier_matches, "two-view geometry");
  }
  return problems;
}

namespace {

// --- WriteDatabase's steps: the schema, then one table at a time, in kSchema's order.

// COLMAP 3.8's tables and user_version on a new, empty file.
void CreateSchema(Sqlite& sql) {
  // The temporary file is thrown away on any failure, so a rollback journal on disk buys
  // nothing; durability comes from the fsync before the rename.
  sql.Exec("PRAGMA journal_mode=MEMORY");
  sql.Exec("PRAGMA synchronous=OFF");
  for (const char* stmt : kSchema) sql.Exec(stmt);
  sql.Exec("PRAGMA user_version=" + std::to_string(kUserVersion));
}

void InsertCameras(Sqlite& sql, const Database& db) {
  Statement st(sql,
               "INSERT INTO cameras(camera_id, model, width, height, params, "
               "prior_focal_length) VALUES(?, ?, ?, ?, ?, ?)");
  for (const auto& [id, dbc] : db.cameras) {
    const Camera& c = dbc.camera;
    std::string params;
    for (double p : c.params) PutF64(params, p);
    st.BindInt(1, static_cast<int64_t>(id));
    st.BindInt(2, static_cast<int64_t>(c.model_id));
    st.BindInt(3, static_cast<int64_t>(c.width));
    st.BindInt(4, static_cast<int64_t>(c.height));
    st.BindBlob(5, params);
    st.BindInt(6, dbc.prior_focal_length ? 1 : 0);
    st.Insert("camera " + std::to_string(id));
  }
}

// A missing prior is stored as NULLs, as COLMAP does.
void InsertImages(Sqlite& sql, const Database& db) {
  Statement st(sql,
               "INSERT INTO images(image_id, name, camera_id, prior_qw, prior_qx, prior_qy, "
               "prior_qz, prior_tx, prior_ty, prior_tz) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  for (const auto& [id, image] : db.images) {
    st.BindInt(1, id);
    st.BindText(2, image.name);
    st.BindInt(3, image.camera_id);
    for (int k = 0; k < 4; ++k) {
      if (image.prior_q) {
        st.BindDouble(4 + k, (*image.prior_q)[k]);
      } else {
        st.BindNull(4 + k);
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (image.prior_t) {
        st.BindDouble(8 + k, (*image.prior_t)[k]);
      } else {
        st.BindNull(8 + k);
      }
    }
    st.Insert("image " + std::to_string(id));
  }
}

// One row of a (key, rows, cols, data) table: keypoints, descriptors, matches.
void InsertArray(Statement& st, int64_t key, int64_t rows, int64_t cols, const std::string& data,
                 const std::string& what) {
  st.BindInt(1, key);
  st.BindInt(2, rows);
  st.BindInt(3, cols);
  st.BindBlob(4, data);
  st.Insert(what);
}

// Keypoints as row-major float32 values.
void InsertKeypoints(Sqlite& sql, const Database& db) {
  Statement st(sql, "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(?, ?, ?, ?)");
  for (const auto& [id, kp] : db.keypoints) {
    std::string data;
    data.reserve(static_cast<size_t>(kp.size()) * 4);
    for (Eigen::Index r = 0; r < kp.rows(); ++r) {
      for (Eigen::Index c = 0; c < kp.cols(); ++c) PutF32(data, kp(r, c));
    }
    InsertArray(st, id, kp.rows(), kp.cols(), data, "keypoints of image " + std::to_string(id));
  }
}

// Descriptors as their bytes, row-major.
void InsertDescriptors(Sqlite& sql, const Database& db) {
  Statement st(sql, "INSERT INTO descriptors(image_id, rows, cols, data) VALUES(?, ?, ?, ?)");
  for (const auto& [id, d] : db.descriptors) {
    std::string data(reinterpret_cast<const char*>(d.data()), static_cast<size_t>(d.size()));
    InsertArray(st, id, d.rows(), d.cols(), data, "descriptors of image " + std::to_string(id));
  }
}

void InsertMatches(Sqlite& sql, const Database& db) {
  Statement st(sql, "INSERT INTO matches(pair_id, rows, cols, data) VALUES(?, ?, ?, ?)");
  for (const auto& [ids, m] : db.matches) {
    InsertArray(st, static_cast<int64_t>(ImagePairToPairId(ids.first, ids.second)), static_cast<int64_t>(m.size()),
                2, EncodeMatches(m), "matches of " + PairLabel(ids));
  }
}

// Absent matrices and an absent relative pose are stored as NULL blobs.
void InsertTwoViewGeometries(Sqlite& sql, const Database& db) {
  Statement st(sql,
               "INSERT INTO two_view_geometries(pair_id, rows, cols, data, config, F, E, H, "
               "qvec, tvec) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  for (const auto& [ids, g] : db.two_view_geometries) {
    st.BindInt(1, static_cast<int64_t>(ImagePairToPairId(ids.first, ids.second)));
    st.BindInt(2, static_cast<int64_t>(g.inlier_matches.size()));
    st.BindInt(3, 2);
    st.BindBlob(4, EncodeMatches(g.inlier_matches));
    st.BindInt(5, g.config);
    st.BindBlob(6, g.F ? EncodeMatrix(*g.F) : std::string());
    st.BindBlob(7, g.E ? EncodeMatrix(*g.E) : std::string());
    st.BindBlob(8, g.H ? EncodeMatrix(*g.H) : std::string());
    std::string qvec, tvec;
    if (g.cam2_from_cam1) {
      const Eigen::Quaterniond& q = g.cam2_from_cam1->rotation;
      for (double v : {q.w(), q.x(), q.y(), q.z()}) PutF64(qvec, v);
      for (int k = 0; k < 3; ++k) PutF64(tvec, g.cam2_from_cam1->translation[k]);
    }
    st.BindBlob(9, qvec);
    st.BindBlob(10, tvec);
    st.Insert("two-view geometry of " + PairLabel(ids));
  }
}

// Makes the finished temporary file durable and moves it over `path`.
void SyncAndRename(const std::string& tmp, const std::string& path) {
  int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  GTH_USER_CHECK(fd >= 0) << path << ": cannot reopen the new database (" << std::strerror(errno)
                          << ")";
  const int err = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  GTH_USER_CHECK(err == 0) << path << ": fsync failed (" << DescribeWriteError(err) << ")";
  // A stale write-ahead log or journal next to `path` belongs to the old file; SQLite would
  // apply it to the new one.
  std::error_code ec;
  for (const char* suffix : {"-wal", "-shm", "-journal"}) fs::remove(path + suffix, ec);
  GTH_USER_CHECK(::rename(tmp.c_str(), path.c_str()) == 0)
      << path << ": cannot rename into place (" << DescribeWriteError(errno) << ")";
}

// --- ReadDatabase's steps: the file checked, then one table at a time. Each takes the path
// from the handle's label for its messages.

// A readable SQLite file with COLMAP's six tables.
void CheckColmapDatabase(Sqlite& sql) {
  const std::string& path = sql.label();
  {
    // The first read of the file is where SQLite notices that it is not a database at all.
    sqlite3_stmt* probe = nullptr;
    int rc = sqlite3_prepare_v2(sql.get(), "SELECT name FROM sqlite_master", -1, &probe, nullptr);
    if (rc == SQLITE_OK) rc = sqlite3_step(probe);
    sqlite3_finalize(probe);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) {
      GTH_FAIL() << path << ": not a readable SQLite database (" << sqlite3_errmsg(sql.get())
                 << ")";
    }
  }
  Statement st(sql, "SELECT name FROM sqlite_master WHERE type='table'");
  std::set<std::string> tables;
  while (st.Step()) tables.insert(st.Text(0));
  for (const char* t :
       {"cameras", "images", "keypoints", "descriptors", "matches", "two_view_geometries"}) {
    GTH_USER_CHECK(tables.count(t)) << path << ": not a COLMAP database (no table '" << t << "')";
  }
}

// The range checks of the id columns; `row` names the row in the message.
void CheckCameraId(const std::string& label, const char* table, int64_t row, int64_t camera_id) {
  if (camera_id < 0 || camera_id > 0xffffffffll) {
    FailRow(label, table, row, "camera_id out of range");
  }
}
void CheckImageId(const std::string& label, const char* table, int64_t image_id) {
  if (image_id < 0 || image_id >= static_cast<int64_t>(kMaxDatabaseImageId)) {
    FailRow(label, table, image_id, "image_id out of range");
  }
}

void ReadCameras(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql,
               "SELECT camera_id, model, width, height, params, prior_focal_length FROM cameras");
  while (st.Step()) {
    int64_t id = st.Int(0);
    CheckCameraId(path, "cameras", id, id);
    std::optional<CameraModelId> model = CameraModelFromId(st.Int(1));
    if (!model) {
      FailRow(path, "cameras", id, "unknown camera model id " + std::to_string(st.Int(1)));
    }
    DatabaseCamera dbc;
    Camera& c = dbc.camera;
    c.camera_id = static_cast<camera_t>(id);
    c.model_id = *model;
    if (st.Int(2) < 0 || st.Int(3) < 0) FailRow(path, "cameras", id, "negative size");
    c.width = static_cast<uint64_t>(st.Int(2));
    c.height = static_cast<uint64_t>(st.Int(3));
    auto blob = st.Blob(4);
    size_t n = static_cast<size_t>(CameraModelNumParams(c.model_id));
    if (blob.second != 8 * n) {
      FailRow(path, "cameras", id,
              std::string("model ") + CameraModelName(c.model_id) + " takes " + std::to_string(n) +
                  " parameters, the blob has " + std::to_string(blob.second) + " bytes");
    }
    c.params.resize(n);
    for (size_t k = 0; k < n; ++k) c.params[k] = GetF64(blob.first + 8 * k);
    dbc.prior_focal_length = st.Int(5) != 0;
    db->cameras[c.camera_id] = std::move(dbc);
  }
}

// A prior is read only where all of its columns are set.
void ReadImages(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql,
               "SELECT image_id, name, camera_id, prior_qw, prior_qx, prior_qy, prior_qz, "
               "prior_tx, prior_ty, prior_tz FROM images");
  while (st.Step()) {
    int64_t id = st.Int(0);
    CheckImageId(path, "images", id);
    int64_t cam = st.Int(2);
    CheckCameraId(path, "images", id, cam);
    DatabaseImage image;
    image.image_id = static_cast<image_t>(id);
    image.name = st.Text(1);
    image.camera_id = static_cast<camera_t>(cam);
    bool has_q = true, has_t = true;
    for (int k = 0; k < 4; ++k) has_q = has_q && !st.IsNull(3 + k);
    for (int k = 0; k < 3; ++k) has_t = has_t && !st.IsNull(7 + k);
    if (has_q) {
      image.prior_q = Eigen::Vector4d(st.Double(3), st.Double(4), st.Double(5), st.Double(6));
    }
    if (has_t) image.prior_t = Eigen::Vector3d(st.Double(7), st.Double(8), st.Double(9));
    db->images[image.image_id] = std::move(image);
  }
}

void ReadKeypoints(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql, "SELECT image_id, rows, cols, data FROM keypoints");
  while (st.Step()) {
    int64_t id = st.Int(0), rows = st.Int(1), cols = st.Int(2);
    auto blob = st.Blob(3);
    CheckImageId(path, "keypoints", id);
    if (rows > 0 && cols != 2 && cols != 4 && cols != 6) {
      FailRow(path, "keypoints", id, std::to_string(cols) + " cols (expected 2, 4 or 6)");
    }
    CheckBlob(path, "keypoints", id, rows, cols, 4, blob.second);
    Keypoints kp(rows, cols);
    for (Eigen::Index k = 0; k < kp.size(); ++k) kp.data()[k] = GetF32(blob.first + 4 * k);
    db->keypoints[static_cast<image_t>(id)] = std::move(kp);
  }
}

void ReadDescriptors(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql, "SELECT image_id, rows, cols, data FROM descriptors");
  while (st.Step()) {
    int64_t id = st.Int(0), rows = st.Int(1), cols = st.Int(2);
    auto blob = st.Blob(3);
    CheckImageId(path, "descriptors", id);
    CheckBlob(path, "descriptors", id, rows, cols, 1, blob.second);
    Descriptors d(rows, cols);
    if (blob.second > 0) std::memcpy(d.data(), blob.first, blob.second);
    db->descriptors[static_cast<image_t>(id)] = std::move(d);
  }
}

void ReadMatches(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql, "SELECT pair_id, rows, cols, data FROM matches");
  while (st.Step()) {
    int64_t pair_id = st.Int(0);
    auto ids = DecodePairId(path, "matches", pair_id);
    db->matches[ids] = DecodeMatches(path, "matches", pair_id, st.Int(1), st.Int(2), st.Blob(3));
  }
}

// cam2_from_cam1 from the qvec (w, x, y, z) and tvec blobs; none where both are NULL.
std::optional<Rigid3d> ReadRelativePose(const std::string& label,
                                        int64_t pair_id,
                                        std::pair<const uint8_t*, size_t> q,
                                        std::pair<const uint8_t*, size_t> t) {
  if (q.second == 0 && t.second == 0) return std::nullopt;
  if (q.second != 32 || t.second != 24) {
    FailRow(label, "two_view_geometries", pair_id,
            "qvec / tvec have " + std::to_string(q.second) + " / " + std::to_string(t.second) +
                " bytes, not 4 / 3 doubles");
  }
  Rigid3d rel;
  rel.rotation = Eigen::Quaterniond(GetF64(q.first), GetF64(q.first + 8), GetF64(q.first + 16),
                                    GetF64(q.first + 24));
  for (int k = 0; k < 3; ++k) rel.translation[k] = GetF64(t.first + 8 * k);
  return rel;
}

void ReadTwoViewGeometries(Sqlite& sql, Database* db) {
  const std::string& path = sql.label();
  Statement st(sql,
               "SELECT pair_id, rows, cols, data, config, F, E, H, qvec, tvec "
               "FROM two_view_geometries");
  while (st.Step()) {
    int64_t pair_id = st.Int(0);
    auto ids = DecodePairId(path, "two_view_geometries", pair_id);
    TwoViewGeometry g;
    g.inlier_matches =
        DecodeMatches(path, "two_view_geometries", pair_id, st.Int(1), st.Int(2), st.Blob(3));
    g.config = static_cast<int>(st.Int(4));
    g.F = ReadMatrixBlob(path, pair_id, "F", st.Blob(5));
    g.E = ReadMatrixBlob(path, pair_id, "E", st.Blob(6));
    g.H = ReadMatrixBlob(path, pair_id, "H", st.Blob(7));
    g.cam2_from_cam1 = ReadRelativePose(path, pair_id, st.Blob(8), st.Blob(9));
    db->two_view_geometries[ids] = std::move(g);
  }
}

}  // namespace

void WriteDatabase(const std::string& path, const Database& db) {
  std::vector<std::string> problems = ValidateDatabase(db, 1);
  GTH_USER_CHECK(problems.empty())
      << path << ": refusing to write an invalid database: " << problems.front();
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  auto remove_tmp = [&] {
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::remove(tmp + "-journal", ec);
  };
  remove_tmp();
  try {
    Sqlite sql(tmp, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, path);
    CreateSchema(sql);
    sql.Exec("BEGIN TRANSACTION");
    InsertCameras(sql, db);
    InsertImages(sql, db);
    InsertKeypoints(sql, db);
    InsertDescriptors(sql, db);
    InsertMatches(sql, db);
    InsertTwoViewGeometries(sql, db);
    sql.Exec("COMMIT");
    sql.Close();
    SyncAndRename(tmp, path);
  } catch (...) {
    remove_tmp();
    throw;
  }
}

Database ReadDatabase(const std::string& path) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_regular_file(path, ec)) << path << ": database file not found";
  Sqlite sql(path, SQLITE_OPEN_READONLY, path);
  CheckColmapDatabase(sql);
  Database db;
  ReadCameras(sql, &db);
  ReadImages(sql, &db);
  ReadKeypoints(sql, &db);
  ReadDescriptors(sql, &db);
  ReadMatches(sql, &db);
  ReadTwoViewGeometries(sql, &db);
  return db;
}

}  // namespace gth::colmap
