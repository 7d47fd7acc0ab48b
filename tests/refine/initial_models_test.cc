// Refinement of feed-forward-like initial models (label "slow"): the ground truth of each real
// scene in ../shared/data with EVERY frame, one PINHOLE camera per image as gth-sfm writes them
// (fx = fy = the true mean focal times 1 + focal error, principal point at the image centre),
// every rotation turned by exactly r degrees and every centre moved by exactly c times the scene
// scale (RMS distance of the centres from their centroid), in random directions. Refined with the
// defaults (priors, shared camera, acceptance), then compared with the ground truth after the
// rotation that best aligns the orientations (gauge-free) and after Sim(3) alignments of the
// camera centres (all of them, the adjusted frames'). The errors may be structured as a
// feed-forward model makes them (synth::InitialModelError: a drift along the sequence, the centres
// squashed, the focal biased). Asserted: no frame ends more than 0.1 degree worse than it started
// on the orientation alignment; --fixed-focal with the exact focal as good as the free focal;
// temple's mean error (all centres) and focal; lego's well-matched frames within 0.5 degree
// (orientation alignment of the adjusted frames), its focal within 2%, and under structured
// errors its mean within 1 degree.
//
// Environment: GTH_REFINE_SCENES (default "templeSparseRing lego dinoSparseRing"),
// GTH_REFINE_CASES (default the CI subset "5:6:0 1:2:-8:8:15"; "r:c:f" = rotation degrees, centre percent, focal
// percent; "r:c:f:d:s" adds a drift to d degrees at the last frame and the centres squashed by s
// percent along their thinnest axis, synth::InitialModelError), GTH_REFINE_SEEDS (default "1 2": seed 2 of 1:2:-8:8:15 holds lego's weakest adjusted frame, r_60,
// which two fixed guided-matching rounds left 0.55 deg off), GTH_REFINE_COLMAP=1 adds COLMAP's runs on the same
// initial models, GTH_REFINE_MAPPER=1 adds `colmap mapper` on the refinement's database and COLMAP
// from scratch, GTH_REFINE_BENCH_OUT=<file> writes the table as Markdown.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "colmap_plugin/database.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/timer.h"
#include "refine/camera_models.h"
#include "refine/database.h"
#include "refine/refine.h"
#include "synthetic_scene.h"
#include "test_util.h"

namespace gth::refine {
namespace {

namespace fs = std::filesystem;

using Case = synth::InitialModelError;

Case ParseCase(const std::string& word) {
  const std::optional<Case> c = synth::ParseInitialModelError(word);
  GTH_CHECK(c.has_value()) << "GTH_REFINE_CASES: '" << word << "' is not r:c:f or r:c:f:d:s";
  return *c;
}

// Mean over images of their camera's focal length (any model refinement supports).
double MeanFocal(const colmap::Reconstruction& rec) {
  double sum = 0;
  for (const auto& [id, image] : rec.images) {
    sum += MeanFocalLength(rec.cameras.at(image.camera_id));
  }
  return sum / rec.images.size();
}

// The ground truth as a feed-forward model would give it (see the file comment).
colmap::Reconstruction MakeInitialModel(const colmap::Reconstruction& gt, const Case& c, uint64_t seed) {
  return synth::MakeInitialModel(gt, MeanFocal(gt), c, seed);
}

struct Row {
  std::string scene, method;
  Case c;
  uint64_t seed = 0;
  testing::PoseErrors errors;
  double focal_error_percent = 0;
  double seconds = -1;
  int frames_ok = -1, frames = 0;
  // The same model aligned on the centres of the frames gth refine adjusted (its held frames keep
  // the initial centres, up to 10% of the scene scale off, which turn a fit on all centres).
  testing::PoseErrors errors_on_adjusted;
  // The largest error of the frames with many verified matches on the orientation alignment of
  // the adjusted frames (gth refine's rows and the initial model's; -1 elsewhere).
  double strong_max_deg = -1;
};

double FocalErrorPercent(const colmap::Reconstruction& est, const colmap::Reconstruction& gt) {
  return 100 * (MeanFocal(est) / MeanFocal(gt) - 1);
}

std::string Table(const std::vector<Row>& rows) {
  std::ostringstream out;
  char line[512];
  out << "| scene | initial model | seed | method | rotation mean / max (deg) | aligned on the "
         "adjusted frames mean / max | rotation-aligned mean / max | rotation-aligned on the "
         "adjusted frames mean / max | well-matched frames max (the same) | relative mean | ATE | "
         "focal error | frames adjusted | time s |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Row& r : rows) {
    char on_adjusted[64] = "", orientations_on_adjusted[64] = "", strong[32] = "";
    if (r.errors_on_adjusted.num_images > 0) {
      std::snprintf(on_adjusted, sizeof(on_adjusted), "%.3f / %.3f",
                    r.errors_on_adjusted.mean_rotation_deg, r.errors_on_adjusted.max_rotation_deg);
      std::snprintf(orientations_on_adjusted, sizeof(orientations_on_adjusted), "%.3f / %.3f",
                    r.errors_on_adjusted.mean_rotation_aligned_deg,
                    r.errors_on_adjusted.max_rotation_aligned_deg);
    }
    if (r.strong_max_deg >= 0) std::snprintf(strong, sizeof(strong), "%.3f", r.strong_max_deg);
    std::snprintf(line, sizeof(line),
                  "| %s | %s | %llu | %s | %.3f / %.3f | %s | %.3f / %.3f | %s | %s | %.3f | %.5f "
                  "| %+.2f%% | "
                  "%s | %s |\n",
                  r.scene.c_str(), r.c.Name().c_str(), static_cast<unsigned long long>(r.seed),
                  r.method.c_str(), r.errors.mean_rotation_deg, r.errors.max_rotation_deg,
                  on_adjusted, r.errors.mean_rotation_aligned_deg,
                  r.errors.max_rotation_aligned_deg, orientations_on_adjusted, strong,
                  r.errors.mean_relative_rotation_deg, r.errors.ate_rmse, r.focal_error_percent,
                  r.frames_ok >= 0
                      ? (std::to_string(r.frames_ok) + "/" + std::to_string(r.frames)).c_str()
                      : "",
                  r.seconds >= 0 ? std::to_string(r.seconds).substr(0, 5).c_str() : "");
    out << line;
  }
  return out.str();
}

std::set<std::string> AdjustedFrames(const RefineReport& report) {
  std::set<std::string> names;
  for (const FrameReport& f : report.frames) {
    if (f.status == FrameStatus::kOk) names.insert(f.name);
  }
  return names;
}

struct SceneRuns {
  Row initial, refined, fixed_focal, colmap_known_poses, mapper_on_ours, colmap_from_scratch;
  bool has_colmap = false, has_mapper = false;
  RefineReport report;
};

// COLMAP's own SIFT features and exhaustive matches of a scene, made once per scene and process;
// *seconds (when given) receives the time they took.
const std::string& ColmapDatabase(const std::string& scene, double* seconds = nullptr) {
  static std::map<std::string, std::string> databases;
  static std::map<std::string, double> durations;
  static TempDirectory* dir = new TempDirectory("initial_models_colmap");
  auto it = databases.find(scene);
  if (it != databases.end()) {
    if (seconds) *seconds = durations.at(scene);
    return it->second;
  }
  const std::string db = (dir->path() / (scene + ".db")).string();
  const std::string images = testing::SharedDataDir() + "/" + scene + "/images";
  std::string output;
  Timer timer;
  EXPECT_EQ(gth::testing::RunCommand("colmap feature_extractor --database_path " + db +
                                         " --image_path " + images +
                                         " --ImageReader.single_camera 1"
                                         " --ImageReader.camera_model PINHOLE"
                                         " --SiftExtraction.use_gpu 0",
                                     &output),
            0)
      << output;
  EXPECT_EQ(gth::testing::RunCommand("colmap exhaustive_matcher --database_path " + db +
                                         " --SiftMatching.use_gpu 0",
                                     &output),
            0)
      << output;
  durations[scene] = timer.Seconds();
  if (seconds) *seconds = durations[scene];
  return databases[scene] = db;
}

// `colmap mapper` from a database (no matching step), compared with the ground truth; *seconds
// receives its time. COLMAP failing is a result (no registered frame), not a test failure.
testing::PoseErrors ColmapMapper(const std::string& scene, const std::string& db,
                                 const colmap::Reconstruction& gt, double* seconds,
                                 double* focal_error_percent) {
  TempDirectory dir("initial_models_mapper");
  std::string output;
  Timer timer;
  const bool ok = gth::testing::RunCommand("colmap mapper --database_path " + db + " --image_path " +
                                               testing::SharedDataDir() + "/" + scene + "/images --output_path " +
                                               dir.path().string(),
                                           &output) == 0 &&
                  fs::exists(dir.path() / "0" / "images.bin");
  *seconds = timer.Seconds();
  if (!ok) return {};
  // The largest of the models the mapper made.
  colmap::Reconstruction best;
  for (int i = 0; fs::exists(dir.path() / std::to_string(i)); ++i) {
    colmap::Reconstruction rec = colmap::ReadReconstruction((dir.path() / std::to_string(i)).string());
    if (rec.images.size() > best.images.size()) best = std::move(rec);
  }
  *focal_error_percent = FocalErrorPercent(best, gt);
  return testing::ComparePoses(best, gt);
}

// COLMAP's known-poses workflow on the initial model: point_triangulator (poses and intrinsics
// held) on COLMAP's own matches, then bundle_adjuster (focal refined, COLMAP's defaults).
Row RunColmapKnownPoses(const std::string& scene, const colmap::Reconstruction& initial,
                        const colmap::Reconstruction& gt, const Case& c, uint64_t seed) {
  const std::string db_path = ColmapDatabase(scene);
  const colmap::Database db = colmap::ReadDatabase(db_path);
  // The model with the database's ids: one camera (single_camera), images matched by name.
  colmap::Reconstruction model;
  colmap::Camera camera = initial.cameras.begin()->second;
  camera.camera_id = db.cameras.begin()->first;
  model.cameras[camera.camera_id] = camera;
  std::map<std::string, const colmap::Image*> by_name;
  for (const auto& [id, image] : initial.images) by_name[image.name] = &image;
  for (const auto& [id, db_image] : db.images) {
    colmap::Image image;
    image.image_id = id;
    image.name = db_image.name;
    image.camera_id = camera.camera_id;
    image.cam_from_world = by_name.at(db_image.name)->cam_from_world;
    model.images[id] = image;
  }
  TempDirectory dir("initial_models_run");
  const fs::path in = dir.path() / "in", tri = dir.path() / "tri", ba = dir.path() / "ba";
  fs::create_directories(tri);
  fs::create_directories(ba);
  colmap::WriteReconstruction(in.string(), model, colmap::Format::kText);
  std::string output;
  Timer timer;
  // COLMAP failing (no points triangulated, no model written) is a result, not a test failure.
  const bool ok =
      gth::testing::RunCommand("colmap point_triangulator --database_path " + db_path +
                                   " --image_path " + testing::SharedDataDir() + "/" + scene +
                                   "/images --input_path " + in.string() + " --output_path " +
                                   tri.string(),
                               &output) == 0 &&
      gth::testing::RunCommand("colmap bundle_adjuster --input_path " + tri.string() +
                                   " --output_path " + ba.string(),
                               &output) == 0 &&
      fs::exists(ba / "images.bin");
  const double seconds = timer.Seconds();
  if (!ok) {
    return {scene, "colmap point_triangulator + bundle_adjuster: no model", c, seed, {}, 0,
            seconds, -1, static_cast<int>(gt.images.size()), {}};
  }
  const colmap::Reconstruction adjusted = colmap::ReadReconstruction(ba.string());
  return {scene, "colmap point_triangulator + bundle_adjuster", c, seed,
          testing::ComparePoses(adjusted, gt), FocalErrorPercent(adjusted, gt), seconds, -1,
          static_cast<int>(gt.images.size()), {}};
}

SceneRuns RunCase(const std::string& scene, const Case& c, uint64_t seed, bool with_fixed_focal) {
  const std::string root = testing::SharedDataDir() + "/" + scene;
  const colmap::Reconstruction gt = colmap::ReadReconstruction(root + "/gt");
  const colmap::Reconstruction initial = MakeInitialModel(gt, c, seed);
  SceneRuns runs;
  runs.initial = {scene, "initial model", c, seed, testing::ComparePoses(initial, gt),
                  FocalErrorPercent(initial, gt), -1, -1, static_cast<int>(gt.images.size()), {}};
  colmap::Reconstruction refined_model;
  RefineMatches matches;
  auto refine = [&](const RefineOptions& options, const std::string& method, RefineReport* report,
                    bool keep = false) {
    colmap::Reconstruction rec = initial;
    Timer timer;
    *report = RefineReconstruction(options, root + "/images", &rec, keep ? &matches : nullptr);
    if (keep) refined_model = rec;
    const double seconds = timer.Seconds();
    EXPECT_TRUE(colmap::ValidateReconstruction(rec).empty()) << scene;
    Row row{scene,
            method,
            c,
            seed,
            testing::ComparePoses(rec, gt),
            FocalErrorPercent(rec, gt),
            seconds,
            report->num_frames_ok,
            report->num_images, {}};
    row.errors_on_adjusted = testing::ComparePoses(rec, gt, AdjustedFrames(*report));
    return row;
  };
  RefineOptions base;
  const char* with_mapper = std::getenv("GTH_REFINE_MAPPER");
  runs.has_mapper = with_mapper && std::string(with_mapper) == "1";
  runs.refined = refine(base, "**gth refine**", &runs.report, runs.has_mapper);
  runs.initial.errors_on_adjusted = testing::ComparePoses(initial, gt, AdjustedFrames(runs.report));
  if (with_fixed_focal) {
    RefineOptions fixed = base;
    fixed.bundle_adjustment.refine_focal_length = false;
    RefineReport report;
    runs.fixed_focal = refine(fixed, "gth refine --fixed-focal", &report);
  }
  if (runs.has_mapper) {
    // COLMAP's mapper carrying on from the refinement's database (refine/database.h), against
    // COLMAP from scratch (its own features, exhaustive matching, mapper) on the same images.
    TempDirectory dir("initial_models_ours");
    const std::string db = (dir.path() / "database.db").string();
    Timer timer;
    colmap::WriteDatabase(db, RefinementDatabase(refined_model, matches));
    const double write_seconds = timer.Seconds();
    double seconds = 0, focal = 0;
    runs.mapper_on_ours = {scene, "colmap mapper on gth's database", c, seed,
                           ColmapMapper(scene, db, gt, &seconds, &focal), 0, 0, -1,
                           static_cast<int>(gt.images.size()), {}};
    runs.mapper_on_ours.focal_error_percent = focal;
    runs.mapper_on_ours.seconds = seconds + write_seconds;
    double matching_seconds = 0;
    const std::string colmap_db = ColmapDatabase(scene, &matching_seconds);
    runs.colmap_from_scratch = {scene, "COLMAP from scratch (extract, exhaustive match, mapper)", c, seed,
                                ColmapMapper(scene, colmap_db, gt, &seconds, &focal), 0, 0, -1,
                                static_cast<int>(gt.images.size()), {}};
    runs.colmap_from_scratch.focal_error_percent = focal;
    runs.colmap_from_scratch.seconds = matching_seconds + seconds;
    std::printf("%s: colmap mapper on gth's database: %d of %d frames registered, rotation mean %.3f deg, "
                "%.1f s (after gth refine's %.1f s); COLMAP from scratch: %d of %d, %.3f deg, %.1f s "
                "(%.1f s extraction and matching)\n",
                scene.c_str(), runs.mapper_on_ours.errors.num_images, runs.mapper_on_ours.frames,
                runs.mapper_on_ours.errors.mean_rotation_deg, runs.mapper_on_ours.seconds, runs.refined.seconds,
                runs.colmap_from_scratch.errors.num_images, runs.colmap_from_scratch.frames,
                runs.colmap_from_scratch.errors.mean_rotation_deg, runs.colmap_from_scratch.seconds,
                matching_seconds);
  }
  const char* with_colmap = std::getenv("GTH_REFINE_COLMAP");
  if (with_colmap && std::string(with_colmap) == "1") {
    runs.colmap_known_poses = RunColmapKnownPoses(scene, initial, gt, c, seed);
    runs.has_colmap = true;
  }
  return runs;
}

// One figure of each frame, by name.
std::map<std::string, double> ByName(const testing::PoseErrors& errors,
                                     double testing::PoseErrors::PerImage::*figure) {
  std::map<std::string, double> values;
  for (const auto& e : errors.per_image) values[e.name] = e.*figure;
  return values;
}

// "Well matched" for the per-frame figure on lego: the frames whose initial matching verified at
// least this many inliers over their pairs and that the refinement adjusted. A held frame keeps
// its initial error by design, whatever its matches (lego's r_64 has 153 verified matches but
// 19 observations on points two other frames see, and is held under a squash of the scene); the
// never-worse check covers it.
constexpr int kStrongFrameMatches = 150;

TEST(InitialModels, RefinementNeverMakesAFrameWorse) {
  if (!fs::exists(testing::SharedDataDir() + "/templeSparseRing/gt")) {
    GTEST_SKIP() << "no real scenes under " << testing::SharedDataDir() << " (set GTH_SHARED_DATA)";
  }
  SetLogLevel(std::getenv("GTH_REFINE_VERBOSE") ? LogLevel::kInfo : LogLevel::kWarning);
  std::vector<Row> rows;
  for (const std::string& scene : testing::EnvWords("GTH_REFINE_SCENES", "templeSparseRing lego dinoSparseRing")) {
    for (const std::string& word : testing::EnvWords("GTH_REFINE_CASES", "5:6:0 1:2:-8:8:15")) {
      const Case c = ParseCase(word);
      for (const std::string& seed_word : testing::EnvWords("GTH_REFINE_SEEDS", "1 2")) {
        const uint64_t seed = std::stoull(seed_word);
        const bool exact_focal = c.focal_percent == 0;
        SceneRuns runs = RunCase(scene, c, seed, exact_focal);
        const std::string what = scene + ", " + c.Name() + ", seed " + seed_word;
        using PerImage = testing::PoseErrors::PerImage;
        std::map<std::string, const FrameReport*> frame_of;
        for (const FrameReport& f : runs.report.frames) frame_of[f.name] = &f;
        // Each frame's rotation error before and after on four alignments: the orientations' own
        // (gauge-free) over all frames (the never-worse check) and over the adjusted frames (the
        // 0.5 deg check), the centres of all frames and of the adjusted frames.
        struct Measure {
          const char* name;
          std::map<std::string, double> before, after;
          int worse = 0;
          double strong_max_before = 0, strong_max = 0;  // over the well-matched frames
        };
        Measure measures[] = {
            {"the orientations", ByName(runs.initial.errors, &PerImage::rotation_aligned_deg),
             ByName(runs.refined.errors, &PerImage::rotation_aligned_deg)},
            {"the adjusted frames' orientations",
             ByName(runs.initial.errors_on_adjusted, &PerImage::rotation_aligned_deg),
             ByName(runs.refined.errors_on_adjusted, &PerImage::rotation_aligned_deg)},
            {"all centres", ByName(runs.initial.errors, &PerImage::rotation_deg),
             ByName(runs.refined.errors, &PerImage::rotation_deg)},
            {"the adjusted frames' centres",
             ByName(runs.initial.errors_on_adjusted, &PerImage::rotation_deg),
             ByName(runs.refined.errors_on_adjusted, &PerImage::rotation_deg)}};
        const Measure& orientations = measures[0];
        const Measure& orientations_of_adjusted = measures[1];
        int strong = 0;
        for (const auto& [name, f] : frame_of) {
          const bool is_strong =
              f->num_verified_matches >= kStrongFrameMatches && f->status == FrameStatus::kOk;
          strong += is_strong;
          std::string line = "  " + name;
          for (Measure& m : measures) {
            m.worse += m.after.at(name) > m.before.at(name) + 0.1;
            if (is_strong) {
              m.strong_max_before = std::max(m.strong_max_before, m.before.at(name));
              m.strong_max = std::max(m.strong_max, m.after.at(name));
            }
            char cell[64];
            std::snprintf(cell, sizeof(cell), " %6.3f -> %6.3f", m.before.at(name),
                          m.after.at(name));
            line += cell;
          }
          EXPECT_LE(orientations.after.at(name), orientations.before.at(name) + 0.1)
              << what << ": " << name << " (" << FrameStatusName(f->status) << ", "
              << f->num_observations << " observations)";
          if (std::getenv("GTH_REFINE_VERBOSE")) {
            std::printf("%s deg  %-12s %5d obs %5d anchored %5d verified matches\n", line.c_str(),
                        FrameStatusName(f->status), f->num_observations,
                        f->num_anchored_observations, f->num_verified_matches);
          }
        }
        // --fixed-focal with the exact focal: no frame worse than before either, and, where the
        // errors are independent, at least as good as the free focal on every scene (to 0.02 deg,
        // aligned on the orientations). A squashed scene is not: a free focal takes up part of the
        // squash that the held focal leaves in the poses (lego 1:2:0:0:15 seed 2: 0.290 against
        // 0.261 deg mean).
        const bool structured = c.drift_deg != 0 || c.squash_percent != 0;
        if (exact_focal) {
          for (const auto& e : runs.fixed_focal.errors.per_image) {
            EXPECT_LE(e.rotation_aligned_deg, orientations.before.at(e.name) + 0.1)
                << what << " --fixed-focal: " << e.name;
          }
          if (!structured) {
            EXPECT_LE(runs.fixed_focal.errors.mean_rotation_aligned_deg,
                      runs.refined.errors.mean_rotation_aligned_deg + 0.02)
                << what << " --fixed-focal";
          }
        }
        if (scene == "templeSparseRing") {
          EXPECT_LE(runs.refined.errors.mean_rotation_deg, 0.85) << what;
          EXPECT_LE(std::abs(runs.refined.focal_error_percent), 2.0) << what;
          EXPECT_EQ(runs.refined.errors.num_images, 16) << what;
          if (exact_focal) {
            EXPECT_LE(runs.fixed_focal.errors.mean_rotation_deg,
                      runs.refined.errors.mean_rotation_deg + 0.02)
                << what;
          }
        }
        // The frames with many matches (the threshold the README's table uses); the issue's
        // target for them on lego, 0.5 degrees, on the alignment of the frames refinement adjusted
        // (the held ones keep the initial model's errors, which would turn any fit through them).
        std::string line = what + ": " + std::to_string(strong) +
                           " adjusted frames with >= " + std::to_string(kStrongFrameMatches) +
                           " verified matches, at most";
        for (const Measure& m : measures) {
          char cell[96];
          std::snprintf(cell, sizeof(cell), " %.3f deg aligned on %s,", m.strong_max, m.name);
          line += cell;
        }
        line.pop_back();
        std::printf("%s\n", line.c_str());
        runs.initial.strong_max_deg = orientations_of_adjusted.strong_max_before;
        runs.refined.strong_max_deg = orientations_of_adjusted.strong_max;
        if (scene == "lego") {
          EXPECT_LE(orientations_of_adjusted.strong_max, 0.5) << what;
          EXPECT_LE(std::abs(runs.refined.focal_error_percent), 2.0) << what;
          // Under structured errors with little per-frame noise the held frames keep little error:
          // the mean is held to 1 degree there (independent errors of 8 degrees stay in the three or
          // four held frames, 1.2 to 1.5 degrees of mean).
          if (structured && c.rotation_deg <= 2) {
            EXPECT_LE(runs.refined.errors.mean_rotation_aligned_deg, 1.0) << what;
          }
        }
        std::printf("%s: %s\n", what.c_str(), runs.report.Summary().c_str());
        line = what + ": frames more than 0.1 deg worse than they started:";
        for (const Measure& m : measures) {
          line += " " + std::to_string(m.worse) + " aligned on " + m.name + ",";
        }
        line.pop_back();
        std::printf("%s\n", line.c_str());
        std::printf(
            "%s: centre-aligned mean %.3f -> %.3f, rotation-aligned mean %.3f -> %.3f (max %.3f), "
            "relative %.3f -> %.3f deg\n",
            what.c_str(), runs.initial.errors.mean_rotation_deg,
            runs.refined.errors.mean_rotation_deg, runs.initial.errors.mean_rotation_aligned_deg,
            runs.refined.errors.mean_rotation_aligned_deg,
            runs.refined.errors.max_rotation_aligned_deg,
            runs.initial.errors.mean_relative_rotation_deg,
            runs.refined.errors.mean_relative_rotation_deg);
        rows.push_back(runs.initial);
        rows.push_back(runs.refined);
        if (exact_focal) rows.push_back(runs.fixed_focal);
        if (runs.has_colmap) rows.push_back(runs.colmap_known_poses);
        if (runs.has_mapper) {
          rows.push_back(runs.mapper_on_ours);
          rows.push_back(runs.colmap_from_scratch);
        }
        std::printf("%s\n", Table({runs.initial, runs.refined}).c_str());
        std::fflush(stdout);
      }
    }
  }
  const std::string table = Table(rows);
  std::printf("\n%s\n", table.c_str());
  if (const char* path = std::getenv("GTH_REFINE_BENCH_OUT")) WriteTextFileAtomic(path, table);
}

}  // namespace
}  // namespace gth::refine
