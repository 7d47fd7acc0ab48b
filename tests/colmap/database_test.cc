// The COLMAP 3.8 database: our schema against `colmap database_creator`'s, our reader against a
// database COLMAP's own feature_extractor + exhaustive_matcher wrote, round trips, atomic
// writes, bad input, and the end-to-end promise: COLMAP's point_triangulator runs on a database
// and model we wrote and recovers the scene's points.
#include "colmap_plugin/database.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iostream>
#include <tuple>

#include "colmap_plugin/reconstruction_io.h"
#include "colmap_test_util.h"
#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth::colmap {
namespace {

namespace fs = std::filesystem;
using testing::HaveColmap;
using testing::RunColmap;

#define REQUIRE_COLMAP()                                                         \
  if (!HaveColmap()) {                                                           \
    GTEST_SKIP() << "colmap is not on PATH (CI installs COLMAP 3.8 to run this)"; \
  }

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// Raw SQL on a database file, for checks and for corrupting files on purpose.
class RawDb {
 public:
  explicit RawDb(const std::string& path) {
    EXPECT_EQ(sqlite3_open(path.c_str(), &db_), SQLITE_OK) << path;
  }
  ~RawDb() { sqlite3_close(db_); }
  void Exec(const std::string& sql) {
    char* err = nullptr;
    EXPECT_EQ(sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK)
        << sql << ": " << (err ? err : "");
    sqlite3_free(err);
  }
  // Every row as strings (NULL -> "NULL").
  std::vector<std::vector<std::string>> Query(const std::string& sql) {
    std::vector<std::vector<std::string>> rows;
    sqlite3_stmt* st = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr), SQLITE_OK) << sql;
    while (st && sqlite3_step(st) == SQLITE_ROW) {
      std::vector<std::string> row;
      for (int c = 0; c < sqlite3_column_count(st); ++c) {
        const unsigned char* t = sqlite3_column_text(st, c);
        row.push_back(t ? reinterpret_cast<const char*>(t) : "NULL");
      }
      rows.push_back(row);
    }
    sqlite3_finalize(st);
    return rows;
  }

 private:
  sqlite3* db_ = nullptr;
};

using gth::testing::ThrowsWith;

TEST(PairId, MatchesColmapsNumbers) {
  // The pair ids COLMAP 3.8 gave images 1, 2, 3 (observed in its matches table).
  EXPECT_EQ(ImagePairToPairId(1, 2), 2147483649u);
  EXPECT_EQ(ImagePairToPairId(2, 1), 2147483649u);
  EXPECT_EQ(ImagePairToPairId(1, 3), 2147483650u);
  EXPECT_EQ(ImagePairToPairId(2, 3), 4294967297u);
  for (auto [a, b] : {std::pair<image_t, image_t>{1, 2}, {7, 2147483646}, {0, 5}}) {
    EXPECT_EQ(PairIdToImagePair(ImagePairToPairId(a, b)), std::make_pair(a, b));
    EXPECT_EQ(PairIdToImagePair(ImagePairToPairId(b, a)), std::make_pair(a, b));
  }
}

TEST(Schema, IdenticalToColmapDatabaseCreator) {
  REQUIRE_COLMAP();
  TempDirectory tmp("colmap-schema");
  std::string theirs = (tmp.path() / "theirs.db").string();
  std::string log;
  ASSERT_EQ(RunColmap("database_creator --database_path " + Quote(theirs), &log), 0) << log;
  std::string ours = (tmp.path() / "ours.db").string();
  WriteDatabase(ours, Database());
  const std::string q = "SELECT type, name, tbl_name, sql FROM sqlite_master ORDER BY rowid";
  auto theirs_rows = RawDb(theirs).Query(q);
  EXPECT_EQ(theirs_rows.size(), 9u);  // 7 tables (with sqlite_sequence), 2 indices
  EXPECT_EQ(RawDb(ours).Query(q), theirs_rows);
  EXPECT_EQ(RawDb(ours).Query("PRAGMA user_version"), RawDb(theirs).Query("PRAGMA user_version"));
  // Nothing left next to it.
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path())) files += e.path().filename() != "theirs.db";
  EXPECT_EQ(files, 1);
}

// A database exercising every column: all camera models, priors present and absent, keypoint
// widths 2 / 4 / 6, descriptors, raw matches, geometries with and without matrices.
Database FullDatabase() {
  Reconstruction rec = testing::MakeSyntheticReconstruction();
  DatabaseFromReconstructionOptions options;
  options.keypoint_cols = 6;
  Database db = DatabaseFromReconstruction(rec, options);
  auto it = db.images.begin();
  it->second.prior_q = Eigen::Vector4d(1, 0, 0, 0);
  it->second.prior_t = Eigen::Vector3d(0.5, -2, 1e-9);
  ++it;
  it->second.prior_t = Eigen::Vector3d(3, 2, 1);
  ++it;
  Keypoints& kp = db.keypoints.at(it->first);
  Keypoints four(kp.rows(), 4);
  four << kp.leftCols<2>(), Keypoints::Constant(kp.rows(), 1, 2.5f), Keypoints::Zero(kp.rows(), 1);
  kp = four;
  ++it;
  db.keypoints.at(it->first) = db.keypoints.at(it->first).leftCols<2>().eval();
  for (const auto& [id, k] : db.keypoints) {
    Descriptors d(k.rows(), 128);
    for (Eigen::Index i = 0; i < d.size(); ++i) d.data()[i] = static_cast<uint8_t>((i * 31 + id) & 0xff);
    db.descriptors[id] = d;
  }
  // A failed pair: no matrices, no matches (COLMAP writes rows 0, cols 2, NULL blobs).
  image_t a = db.images.begin()->first, b = db.images.rbegin()->first;
  TwoViewGeometry failed;
  db.two_view_geometries[{a, b}] = failed;
  db.matches[{a, b}] = {};
  // A geometry with H and no relative pose.
  TwoViewGeometry planar;
  planar.config = static_cast<int>(TwoViewConfig::kPlanar);
  planar.H = Eigen::Matrix3d::Identity() * 2;
  planar.inlier_matches = {{0, 1}, {2, 3}};
  db.SetTwoViewGeometry(std::next(db.images.begin())->first, a, planar);  // given reversed
  return db;
}

void ExpectDatabasesEqual(const Database& x, const Database& y) {
  ASSERT_EQ(x.cameras.size(), y.cameras.size());
  for (const auto& [id, c] : x.cameras) {
    const DatabaseCamera& d = y.cameras.at(id);
    EXPECT_EQ(c.camera.camera_id, d.camera.camera_id);
    EXPECT_EQ(c.camera.model_id, d.camera.model_id);
    EXPECT_EQ(c.camera.width, d.camera.width);
    EXPECT_EQ(c.camera.height, d.camera.height);
    EXPECT_EQ(c.camera.params, d.camera.params);
    EXPECT_EQ(c.prior_focal_length, d.prior_focal_length);
  }
  ASSERT_EQ(x.images.size(), y.images.size());
  for (const auto& [id, i] : x.images) {
    const DatabaseImage& j = y.images.at(id);
    EXPECT_EQ(i.image_id, j.image_id);
    EXPECT_EQ(i.name, j.name);
    EXPECT_EQ(i.camera_id, j.camera_id);
    EXPECT_EQ(i.prior_q, j.prior_q);
    EXPECT_EQ(i.prior_t, j.prior_t);
  }
  ASSERT_EQ(x.keypoints.size(), y.keypoints.size());
  for (const auto& [id, k] : x.keypoints) EXPECT_EQ(k, y.keypoints.at(id)) << id;
  ASSERT_EQ(x.descriptors.size(), y.descriptors.size());
  for (const auto& [id, d] : x.descriptors) EXPECT_EQ(d, y.descriptors.at(id)) << id;
  EXPECT_EQ(x.matches, y.matches);
  ASSERT_EQ(x.two_view_geometries.size(), y.two_view_geometries.size());
  for (const auto& [ids, g] : x.two_view_geometries) {
    const TwoViewGeometry& h = y.two_view_geometries.at(ids);
    EXPECT_EQ(g.config, h.config);
    EXPECT_EQ(g.inlier_matches, h.inlier_matches);
    EXPECT_EQ(g.F, h.F);
    EXPECT_EQ(g.E, h.E);
    EXPECT_EQ(g.H, h.H);
    ASSERT_EQ(g.cam2_from_cam1.has_value(), h.cam2_from_cam1.has_value());
    if (g.cam2_from_cam1) {
      EXPECT_EQ(g.cam2_from_cam1->rotation.coeffs(), h.cam2_from_cam1->rotation.coeffs());
      EXPECT_EQ(g.cam2_from_cam1->translation, h.cam2_from_cam1->translation);
    }
  }
}

TEST(Database, RoundTripAndBlobLayout) {
  Database db = FullDatabase();
  ASSERT_TRUE(ValidateDatabase(db).empty()) << ValidateDatabase(db)[0];
  TempDirectory tmp("colmap-db");
  std::string path = (tmp.path() / "database.db").string();
  WriteDatabase(path, db);
  ExpectDatabasesEqual(ReadDatabase(path), db);

  // The raw layout, decoded here independently: ids, rows/cols, little-endian blobs, NULLs.
  RawDb raw(path);
  const auto& [first_id, first_image] = *db.images.begin();
  auto rows = raw.Query("SELECT prior_qw, prior_tx, typeof(prior_qw) FROM images WHERE image_id=" +
                        std::to_string(first_id));
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0][0], "1.0");
  EXPECT_EQ(rows[0][1], "0.5");
  EXPECT_EQ(raw.Query("SELECT typeof(prior_qw) FROM images WHERE image_id=" +
                      std::to_string(std::next(db.images.begin())->first))[0][0],
            "null");
  const Keypoints& kp = db.keypoints.at(first_id);
  rows = raw.Query("SELECT rows, cols, hex(substr(data, 1, 4)), length(data) FROM keypoints "
                   "WHERE image_id=" + std::to_string(first_id));
  EXPECT_EQ(rows[0][0], std::to_string(kp.rows()));
  EXPECT_EQ(rows[0][1], "6");
  EXPECT_EQ(rows[0][3], std::to_string(kp.rows() * 6 * 4));
  uint32_t bits;
  float x = kp(0, 0);
  std::memcpy(&bits, &x, 4);
  char hex[9];
  std::snprintf(hex, sizeof(hex), "%02X%02X%02X%02X", bits & 0xff, (bits >> 8) & 0xff,
                (bits >> 16) & 0xff, bits >> 24);
  EXPECT_EQ(rows[0][2], hex);
  image_t a = db.images.begin()->first, b = db.images.rbegin()->first;
  rows = raw.Query("SELECT rows, cols, typeof(data), config, typeof(F), typeof(qvec) FROM "
                   "two_view_geometries WHERE pair_id=" + std::to_string(ImagePairToPairId(a, b)));
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"0", "2", "null", "0", "null", "null"}));
  rows = raw.Query("SELECT length(F), length(E), typeof(H), length(qvec), length(tvec), config "
                   "FROM two_view_geometries WHERE config = 2 LIMIT 1");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"72", "72", "null", "32", "24", "2"}));
  // The planar pair was given as (second, first): stored oriented, H inverted, columns swapped.
  image_t second = std::next(db.images.begin())->first;
  const TwoViewGeometry& planar = db.two_view_geometries.at({a, second});
  EXPECT_TRUE(planar.H->isApprox(Eigen::Matrix3d::Identity() * 0.5));
  EXPECT_EQ(planar.inlier_matches[1], (FeatureMatch{3, 2}));
}

TEST(Database, WriteIsAtomicAndReplaces) {
  TempDirectory tmp("colmap-db-atomic");
  std::string path = (tmp.path() / "database.db").string();
  Database small;
  small.cameras[1] = DatabaseCamera{Camera{1, CameraModelId::kPinhole, 10, 10, {1, 1, 5, 5}}, true};
  small.images[1] = DatabaseImage{1, "a.png", 1, std::nullopt, std::nullopt};
  WriteDatabase(path, small);
  WriteTextFileAtomic(path + "-wal", "stale");  // must not be applied to the new file
  Database two = small;
  two.images[2] = DatabaseImage{2, "b.png", 1, std::nullopt, std::nullopt};
  WriteDatabase(path, two);
  EXPECT_EQ(ReadDatabase(path).images.size(), 2u);
  EXPECT_FALSE(fs::exists(path + "-wal"));
  // A database that fails validation leaves the old file untouched and no temporary behind.
  Database bad = two;
  bad.images[3] = DatabaseImage{3, "c.png", 99, std::nullopt, std::nullopt};
  EXPECT_TRUE(ThrowsWith([&] { WriteDatabase(path, bad); },
                         {path, "image 3: camera 99 does not exist"}));
  EXPECT_EQ(ReadDatabase(path).images.size(), 2u);
  // A failure after SQLite's part (the destination is a folder, so the rename fails) leaves no
  // temporary either.
  std::string folder = (tmp.path() / "folder.db").string();
  fs::create_directories(folder + "/x");
  EXPECT_TRUE(ThrowsWith([&] { WriteDatabase(folder, two); }, {folder, "cannot rename"}));
  fs::remove_all(folder);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(tmp.path())) names.push_back(e.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"database.db"});
}

// Where a database with 1.6 MB of keypoints cannot be written over dir/database.db: one line
// naming the file, the reason and what to do (`why`); the old file kept, no temporary or journal
// left.
void ExpectAFailedWriteLeavesTheOldDatabase(const fs::path& dir, const std::string& why) {
  const std::string path = (dir / "database.db").string();
  Database small;
  small.cameras[1] = DatabaseCamera{Camera{1, CameraModelId::kPinhole, 10, 10, {1, 1, 5, 5}}, true};
  small.images[1] = DatabaseImage{1, "a.png", 1, std::nullopt, std::nullopt};
  WriteDatabase(path, small);
  Database big = small;
  big.keypoints[1] = Keypoints::Constant(200000, 2, 1.0f);
  EXPECT_TRUE(ThrowsWith([&] { WriteDatabase(path, big); }, {path + ": ", why}));
  EXPECT_EQ(ReadDatabase(path).images.size(), 1u);
  EXPECT_TRUE(ReadDatabase(path).keypoints.empty());
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{"database.db"});
}

// The file-size limit is an I/O error to SQLite, with EFBIG; a full disk is SQLITE_FULL.
TEST(Database, OverTheFileSizeLimit) {
  TempDirectory tmp("colmap-db-limit");
  ::signal(SIGXFSZ, SIG_IGN);  // as the programs do (core/interrupt.h)
  gth::testing::FileSizeLimit limit(256 << 10);
  ExpectAFailedWriteLeavesTheOldDatabase(
      tmp.path(), "File too large: over this process's file-size limit (ulimit -f)");
}

TEST(Database, OnAFullDisk) {
  TempDirectory tmp("colmap-db-full");
  gth::testing::SmallDisk disk(tmp.path() / "disk", 256 << 10);
  if (!disk.ok()) GTEST_SKIP() << disk.why();
  ExpectAFailedWriteLeavesTheOldDatabase(disk.path(),
                                         "No space left on device: free some disk space");
}

TEST(Database, ValidateFindsProblems) {
  Database db = FullDatabase();
  struct Case {
    const char* needle;
    std::function<void(Database&)> mutate;
  };
  const Case cases[] = {
      {"does not exist", [](Database& d) { d.images.begin()->second.camera_id = 12345; }},
      {"beyond the images' keypoints",
       [](Database& d) { d.matches.begin()->second[0].point2D_idx1 = 1000000; }},
      {"must be ordered",
       [](Database& d) {
         auto m = d.matches.begin()->second;
         d.matches[{d.matches.begin()->first.second, d.matches.begin()->first.first}] = m;
       }},
      {"id must be <",
       [](Database& d) {
         DatabaseImage im = d.images.begin()->second;
         im.image_id = 2147483647;
         im.name = "big.png";
         d.images[2147483647] = im;
       }},
      {"not unique", [](Database& d) {
         d.images.rbegin()->second.name = d.images.begin()->second.name;
       }},
      {"cols (COLMAP reads 2, 4 or 6)",
       [](Database& d) { d.keypoints.begin()->second = Keypoints::Zero(3, 3); }},
      {"takes", [](Database& d) { d.cameras.begin()->second.camera.params.clear(); }},
  };
  for (const Case& c : cases) {
    Database d = db;
    c.mutate(d);
    std::vector<std::string> problems = ValidateDatabase(d);
    ASSERT_FALSE(problems.empty()) << c.needle;
    bool found = false;
    for (const std::string& p : problems) found = found || p.find(c.needle) != std::string::npos;
    EXPECT_TRUE(found) << c.needle << " / first: " << problems[0];
  }
}

TEST(Database, BadFilesAreReportedWithTableAndRow) {
  TempDirectory tmp("colmap-db-bad");
  std::string path = (tmp.path() / "database.db").string();
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "not found"}));
  WriteTextFileAtomic(path, std::string(4096, 'x'));
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "not a readable SQLite database"}));
  WriteDatabase(path, FullDatabase());
  Database db = FullDatabase();
  image_t id = db.keypoints.begin()->first;
  {
    RawDb raw(path);
    raw.Exec("UPDATE keypoints SET rows = rows + 1 WHERE image_id=" + std::to_string(id));
  }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); },
                         {path, "table keypoints, row " + std::to_string(id), "do not match"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("UPDATE keypoints SET rows = 4611686018427387904, cols = 2"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "do not match"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("UPDATE cameras SET model = 42"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "unknown camera model id 42"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("UPDATE cameras SET params = zeroblob(8)"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "table cameras", "parameters"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("UPDATE two_view_geometries SET F = zeroblob(8) WHERE F IS NOT NULL"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "F has 8 bytes"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("UPDATE matches SET cols = 3 WHERE rows > 0"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "table matches", "not 2"}));
  WriteDatabase(path, db);
  { RawDb(path).Exec("DROP TABLE descriptors"); }
  EXPECT_TRUE(ThrowsWith([&] { ReadDatabase(path); }, {path, "no table 'descriptors'"}));
}

// A database COLMAP itself made from real images: our reader decodes it, and the epipolar
// constraint x2^T F x1 = 0 holds with our (row-major) decoding of F on its inlier matches, to
// the tolerance COLMAP chose them by.
TEST(ColmapWrittenDatabase, FeaturesMatchesAndGeometry) {
  REQUIRE_COLMAP();
  std::string data = testing::SharedDataDir();
  fs::path images = fs::path(data) / "templeSparseRing" / "images";
  if (data.empty() || !fs::exists(images)) {
    GTEST_SKIP() << "shared scene templeSparseRing not found (set GTH_SHARED_DATA)";
  }
  TempDirectory tmp("colmap-db-real");
  fs::create_directories(tmp.path() / "images");
  const std::vector<std::string> names = {"templeSR0001.png", "templeSR0002.png",
                                          "templeSR0003.png"};
  for (const std::string& n : names) fs::copy_file(images / n, tmp.path() / "images" / n);
  std::string db_path = (tmp.path() / "database.db").string();
  std::string log;
  ASSERT_EQ(RunColmap("feature_extractor --database_path " + Quote(db_path) + " --image_path " +
                          Quote((tmp.path() / "images").string()) +
                          " --ImageReader.single_camera 1 --SiftExtraction.use_gpu 0"
                          " --SiftExtraction.num_threads 2",
                      &log),
            0)
      << log;
  ASSERT_EQ(RunColmap("exhaustive_matcher --database_path " + Quote(db_path) +
                          " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2",
                      &log),
            0)
      << log;
  Database db = ReadDatabase(db_path);
  ASSERT_EQ(db.cameras.size(), 1u);
  EXPECT_EQ(db.cameras.begin()->second.camera.model_id, CameraModelId::kSimpleRadial);
  EXPECT_EQ(db.cameras.begin()->second.camera.width, 640u);
  ASSERT_EQ(db.images.size(), 3u);
  for (const auto& [id, image] : db.images) {
    EXPECT_NE(std::find(names.begin(), names.end(), image.name), names.end());
    EXPECT_FALSE(image.prior_q || image.prior_t);
    ASSERT_TRUE(db.keypoints.count(id));
    EXPECT_EQ(db.keypoints.at(id).cols(), 6);
    EXPECT_GT(db.keypoints.at(id).rows(), 100);
    EXPECT_EQ(db.descriptors.at(id).cols(), 128);
    EXPECT_EQ(db.descriptors.at(id).rows(), db.keypoints.at(id).rows());
  }
  EXPECT_EQ(db.matches.size(), 3u);  // every pair of the three, keyed (smaller, larger)
  const TwoViewGeometry* best = nullptr;
  std::pair<image_t, image_t> best_ids;
  for (const auto& [ids, g] : db.two_view_geometries) {
    if (!best || g.inlier_matches.size() > best->inlier_matches.size()) {
      best = &g;
      best_ids = ids;
    }
  }
  ASSERT_TRUE(best && best->F && best->inlier_matches.size() >= 30);
  // No focal prior (PNGs without EXIF): the pair is uncalibrated and its inliers are the F
  // model's, each within --SiftMatching.max_error (4 px, the default) in Sampson distance. That
  // holds whatever RANSAC drew; the transposed layout breaks it for a large share of them.
  ASSERT_EQ(best->config, static_cast<int>(TwoViewConfig::kUncalibrated));
  const double max_error = 4.0;
  auto count_outside = [&](const Eigen::Matrix3d& f) {
    const Keypoints& k1 = db.keypoints.at(best_ids.first);
    const Keypoints& k2 = db.keypoints.at(best_ids.second);
    size_t outside = 0;
    for (const FeatureMatch& m : best->inlier_matches) {
      Eigen::Vector3d x1(k1(m.point2D_idx1, 0), k1(m.point2D_idx1, 1), 1);
      Eigen::Vector3d x2(k2(m.point2D_idx2, 0), k2(m.point2D_idx2, 1), 1);
      Eigen::Vector3d l2 = f * x1, l1 = f.transpose() * x2;
      double e = x2.dot(l2);
      double sampson2 = e * e / (l2.head<2>().squaredNorm() + l1.head<2>().squaredNorm());
      outside += sampson2 > max_error * max_error * (1 + 1e-6);
    }
    return outside;
  };
  EXPECT_EQ(count_outside(*best->F), 0u);
  EXPECT_GT(count_outside(best->F->transpose()), best->inlier_matches.size() / 10);
  // Round trip of a COLMAP-made database through our writer.
  std::string copy = (tmp.path() / "copy.db").string();
  WriteDatabase(copy, db);
  ExpectDatabasesEqual(ReadDatabase(copy), db);
}

// The end-to-end promise: a database + model we wrote, and COLMAP triangulates the scene.
TEST(PointTriangulator, RunsOnOurDatabaseAndRecoversThePoints) {
  REQUIRE_COLMAP();
  testing::SyntheticOptions o;
  o.models = {CameraModelId::kPinhole};
  o.cameras_per_model = 1;
  o.num_images = 8;
  o.num_points = 150;
  Reconstruction truth = testing::MakeSyntheticReconstruction(o);
  TempDirectory tmp("colmap-tri");
  std::string db_path = (tmp.path() / "database.db").string();
  WriteDatabase(db_path, DatabaseFromReconstruction(truth));
  // The input model: poses and points2D, no points3D (point_triangulator reads pixels only to
  // colour the points, and just warns when the images are missing: no image files needed).
  Reconstruction input = truth;
  input.points3D.clear();
  for (auto& [id, image] : input.images) {
    for (Point2D& p : image.points2D) p.point3D_id = kInvalidPoint3DId;
  }
  std::string model = (tmp.path() / "model").string();
  WriteReconstruction(model, input, Format::kBinary);
  fs::create_directories(tmp.path() / "images");
  fs::create_directories(tmp.path() / "out");
  std::string log;
  int rc = RunColmap("point_triangulator --database_path " + Quote(db_path) + " --image_path " +
                         Quote((tmp.path() / "images").string()) + " --input_path " +
                         Quote(model) + " --output_path " + Quote((tmp.path() / "out").string()),
                     &log);
  ASSERT_EQ(rc, 0) << log.substr(log.size() > 3000 ? log.size() - 3000 : 0);
  Reconstruction out = ReadReconstruction((tmp.path() / "out").string());
  ASSERT_EQ(out.images.size(), truth.images.size());
  for (const auto& [id, image] : out.images) {
    EXPECT_EQ(image.name, truth.images.at(id).name);  // same ids on both sides
    EXPECT_EQ(image.camera_id, truth.images.at(id).camera_id);
  }
  size_t multi_view = 0;
  for (const auto& [id, p] : truth.points3D) multi_view += p.track.size() >= 2;
  EXPECT_GE(out.points3D.size(), multi_view * 9 / 10);
  // Each triangulated point lies where its observations say the true point is.
  double worst = 0;
  for (const auto& [id, p] : out.points3D) {
    ASSERT_GE(p.track.size(), 2u);
    point3D_t true_id = kInvalidPoint3DId;
    for (const TrackElement& el : p.track) {
      point3D_t t = truth.images.at(el.image_id).points2D.at(el.point2D_idx).point3D_id;
      if (true_id == kInvalidPoint3DId) true_id = t;
      EXPECT_EQ(t, true_id) << "track mixes observations of different true points";
    }
    ASSERT_NE(true_id, kInvalidPoint3DId);
    worst = std::max(worst, (p.xyz - truth.points3D.at(true_id).xyz).norm());
  }
  EXPECT_LT(worst, 1e-3);
  std::cout << "point_triangulator: " << out.points3D.size() << " points (" << multi_view
            << " true points seen twice or more), worst position error " << worst << "\n";
}

}  // namespace
}  // namespace gth::colmap
