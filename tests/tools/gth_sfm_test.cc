// gth-sfm as a user runs it: the tiny fixture model on real images, COLMAP reading the output,
// and every bad input answered with one line naming the problem, a non-zero exit and no output.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/types.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "colmap_plugin/reconstruction_io.h"
#include "core/fs.h"
#include "image/image.h"
#include "image/image_test_util.h"
#include "nn/linear_bf16.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace gth {
namespace {

using testing::BinPath;
using testing::DataPath;
using testing::RunCommand;
using testing::SourcePath;

std::string TinyModel() {
  return " --weights " + DataPath("fixtures/vggt_tiny.safetensors") + " --config " + DataPath("fixtures/vggt_tiny.json");
}

std::string TempleImage(int i) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "data/examples/templeSparseRing/images/templeSR%04d.png", i);
  return SourcePath(buf);
}

bool HaveColmap() { return RunCommand("colmap -h > /dev/null") == 0; }

// The lines of `text` that contain `what`.
std::vector<std::string> LinesWith(const std::string& text, const std::string& what) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.find(what) != std::string::npos) lines.push_back(line);
  return lines;
}

// The same images, poses and focal lengths in two models, within `tol` (relative).
void ExpectSameCameras(const colmap::Reconstruction& a, const colmap::Reconstruction& b, double tol) {
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, img] : a.images) {
    const colmap::Image& other = b.images.at(id);
    EXPECT_LT((img.cam_from_world.translation - other.cam_from_world.translation).norm(),
              tol * (1 + other.cam_from_world.translation.norm()));
    EXPECT_LT(img.cam_from_world.rotation.angularDistance(other.cam_from_world.rotation), tol);
    EXPECT_NEAR(a.cameras.at(img.camera_id).params[0], b.cameras.at(other.camera_id).params[0],
                tol * b.cameras.at(other.camera_id).params[0]);
  }
}

class GthSfm : public ::testing::Test {
 protected:
  // A folder with copies of the first `n` temple images.
  fs::path Images(int n) {
    fs::path dir = tmp_.path() / ("images" + std::to_string(n));
    fs::create_directories(dir);
    for (int i = 1; i <= n; ++i)
      fs::copy_file(TempleImage(i), dir / fs::path(TempleImage(i)).filename(), fs::copy_options::skip_existing);
    return dir;
  }
  // Runs gth-sfm; returns the exit status and the output in *out.
  int Sfm(const std::string& args, std::string* out = nullptr) {
    // An empty weights cache, whatever the machine's own holds.
    return RunCommand("GTH_WEIGHTS=" + (tmp_.path() / "empty-cache").string() + " " + BinPath("gth-sfm") + " " + args +
                          " --quiet --threads 2",
                      out);
  }
  // A bad input: exit 1, a one-line message containing `expect`, no output folder.
  void ExpectRefused(const std::string& args, const std::string& expect, int code = 1) {
    std::string out;
    EXPECT_EQ(Sfm(args + " -o " + (tmp_.path() / "out").string(), &out), code) << out;
    EXPECT_NE(out.find(expect), std::string::npos) << "missing '" << expect << "' in: " << out;
    EXPECT_NE(out.find("gth-sfm: error: "), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(tmp_.path() / "out"));
    for (auto& e : fs::directory_iterator(tmp_.path()))
      EXPECT_EQ(e.path().filename().string().find(".out.tmp"), std::string::npos) << "staging left: " << e.path();
  }
  TempDirectory tmp_;
};

TEST_F(GthSfm, WritesAModelColmapAccepts) {
  const fs::path out = tmp_.path() / "run";
  std::string log;
  ASSERT_EQ(Sfm(Images(3).string() + " -o " + out.string() + TinyModel() + " --k 2 --max-points 5000", &log), 0) << log;
  for (const char* f : {"sparse/0/cameras.bin", "sparse/0/images.bin", "sparse/0/points3D.bin", "points.ply",
                        "database.db", "report.json", "report.html"})
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  const int points = report["counts"]["points3D"];
  // The tiny model's views agree on no depth, so no point has two views: sparse/0 holds the
  // cameras only and points.ply every confident point.
  EXPECT_EQ(points, 0);
  EXPECT_GT(report["counts"]["points_ply"].get<int>(), 1000);
  EXPECT_LE(report["counts"]["points_ply"].get<int>(), 5000);
  EXPECT_EQ(report["anchors"]["frames"].size(), 2u);
  colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  EXPECT_EQ(rec.images.size(), 3u);
  EXPECT_EQ(rec.cameras.at(1).width, 640u);  // original resolution
  EXPECT_EQ(static_cast<int>(rec.points3D.size()), points);
  if (!HaveColmap()) GTEST_SKIP() << "colmap not on PATH";
  std::string a;
  ASSERT_EQ(RunCommand("colmap model_analyzer --path " + (out / "sparse/0").string(), &a), 0) << a;
  EXPECT_NE(a.find("Cameras: 3"), std::string::npos) << a;
  EXPECT_NE(a.find("Registered images: 3"), std::string::npos) << a;
  EXPECT_NE(a.find("Points: " + std::to_string(points)), std::string::npos) << a;
  EXPECT_NE(a.find("Observations: " + std::to_string(report["counts"]["observations"].get<int>())), std::string::npos) << a;
  const fs::path txt = tmp_.path() / "txt", ply = tmp_.path() / "m.ply";
  fs::create_directories(txt);
  EXPECT_EQ(RunCommand("colmap model_converter --input_path " + (out / "sparse/0").string() + " --output_path " +
                       txt.string() + " --output_type TXT"), 0);
  EXPECT_EQ(colmap::ReadReconstruction(txt.string()).points3D.size(), rec.points3D.size());
  EXPECT_EQ(RunCommand("colmap model_converter --input_path " + (out / "sparse/0").string() + " --output_path " +
                       ply.string() + " --output_type PLY"), 0);
  EXPECT_TRUE(fs::file_size(ply) > 0);
  // COLMAP's point_triangulator needs shared points in every image (tests/sfm/build_model_test
  // runs it on a consistent synthetic scene); the report must say they are missing here.
  EXPECT_EQ(report["warnings"].dump().find("shares no point with another image") != std::string::npos, true);
}

// report.html's 3D view of a run with anchors, in headless Chromium: every camera drawn, the
// anchors in red and the others in blue (the tiny model's geometry is random; the temple's
// colours hold no saturated red or blue).
TEST_F(GthSfm, ReportThreeDViewMarksTheAnchors) {
  const fs::path out = tmp_.path() / "run";
  std::string log;
  ASSERT_EQ(Sfm(Images(4).string() + " -o " + out.string() + TinyModel() + " --k 2 --max-points 5000", &log), 0) << log;
  const fs::path png = tmp_.path() / "view.png";
  std::string dom;
  if (!testing::RenderInChromium("file://" + fs::absolute(out / "report.html").string() + "#view3d", png.string(), &dom))
    GTEST_SKIP() << "chromium not found (apt install chromium)";
  EXPECT_NE(dom.find("data-cameras=\"4\""), std::string::npos) << dom.substr(0, 2000);
  EXPECT_NE(dom.find("data-anchors=\"2\""), std::string::npos);
  EXPECT_NE(dom.find("data-drawn-cameras=\"4\""), std::string::npos);
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  int64_t red = 0, blue = 0, points = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // B, G, R
      if (p[2] > 200 && p[1] < 80 && p[0] < 80)
        ++red;
      else if (p[0] > 200 && p[1] < 80 && p[2] < 80)
        ++blue;
      else if (p[0] < 250 || p[1] < 250 || p[2] < 250)
        ++points;
    }
  EXPECT_GT(red, 100) << "anchor frusta";
  EXPECT_GT(blue, 100) << "other frusta";
  EXPECT_GT(points, int64_t{img.rows} * img.cols / 100) << "points";
}

// A run of many frames as a user makes it (here 64; tools/bench-logs.sh measures 1,000), at the
// default verbosity with stderr in a pipe: the tiny model's field of view is out of range in every
// frame, which stderr says in one line with the count and the first frames, report.json keeps
// every instance, and report.html groups them behind a disclosure, names its counts in words (the
// JSON key as the tooltip), draws the similarity matrix as an image and renders headless quickly.
TEST_F(GthSfm, ManyFramesWarnOnceAndTheReportStaysSmall) {
  constexpr int kFrames = 64;
  const fs::path images = tmp_.path() / "many", out = tmp_.path() / "many_out";
  fs::create_directories(images);
  for (int i = 0; i < kFrames; ++i)
    fs::copy_file(TempleImage(1 + i % 16), images / ("copy" + std::to_string(i) + ".png"));
  std::string log;
  ASSERT_EQ(RunCommand("GTH_WEIGHTS=" + (tmp_.path() / "empty-cache").string() + " " + BinPath("gth-sfm") + " " +
                           images.string() + " -o " + out.string() + TinyModel() + " --k 4 --max-points 5000 --threads 2",
                       &log),
            0)
      << log;
  const std::vector<std::string> fov = LinesWith(log, "field of view");
  ASSERT_EQ(fov.size(), 1u) << log;
  EXPECT_NE(fov[0].find("warning: frames whose predicted field of view is outside [1, 179] degrees (clamped): 64 "
                        "(frame 0, frame 1, frame 2, frame 3, frame 4, ...), each in report.json"),
            std::string::npos)
      << fov[0];
  EXPECT_LE(std::count(log.begin(), log.end(), '\n'), 60) << log;

  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  int instances = 0;
  for (const auto& w : report["warnings"]) instances += w.get<std::string>().find(": predicted field of view ") != std::string::npos;
  EXPECT_EQ(instances, kFrames);
  bool grouped = false;
  for (const auto& g : report["warning_groups"])
    if (g["kind"].get<std::string>().find("predicted field of view") != std::string::npos) {
      grouped = true;
      EXPECT_EQ(g["count"], kFrames);
      EXPECT_EQ(g["subjects"].size(), static_cast<size_t>(kFrames));
      EXPECT_EQ(g["subjects"][63], "frame 63");
    }
  EXPECT_TRUE(grouped) << report["warning_groups"].dump();

  const std::string html = ReadTextFile((out / "report.html").string());
  EXPECT_NE(html.find("<details><summary>frames whose predicted field of view is outside [1, 179] degrees (clamped): 64 "),
            std::string::npos);
  size_t listed = 0;
  for (size_t at = html.find("<li>frame "); at != std::string::npos; at = html.find("<li>frame ", at + 1)) ++listed;
  EXPECT_EQ(listed, static_cast<size_t>(kFrames));
  // Every count in words, its key as the tooltip.
  const size_t result = html.find("<h2>Result</h2>");
  ASSERT_NE(result, std::string::npos);
  const std::string table = html.substr(result, html.find("</table>", result) - result);
  for (auto it = report["counts"].begin(); it != report["counts"].end(); ++it) {
    EXPECT_NE(table.find("<th title=\"" + it.key() + "\">"), std::string::npos) << it.key();
    EXPECT_EQ(table.find("<th>" + it.key() + "</th>"), std::string::npos) << it.key();
  }
  EXPECT_NE(table.find("<th title=\"points3D\">Points in sparse/0"), std::string::npos) << table;
  EXPECT_NE(html.find("href=\"data:image/png;base64,"), std::string::npos) << "the similarity matrix as an image";
  EXPECT_LT(fs::file_size(out / "report.html"), 2u << 20);

  // The render's time less Chromium's start: an empty page's screenshot, just before.
  const fs::path png = tmp_.path() / "many.png", blank = tmp_.path() / "blank.html";
  std::ofstream(blank) << "<!DOCTYPE html><html><body></body></html>\n";
  std::string dom;
  double empty_seconds = 0, seconds = 0;
  if (!testing::RenderInChromium("file://" + blank.string(), png.string(), &dom, 1200, 900, &empty_seconds))
    GTEST_SKIP() << "chromium not found (apt install chromium)";
  testing::RenderInChromium("file://" + fs::absolute(out / "report.html").string(), png.string(), &dom, 1200, 900,
                            &seconds);
  EXPECT_NE(dom.find("data-drawn-cameras=\"64\""), std::string::npos) << "the 3D view ran";
  EXPECT_FALSE(cv::imread(png.string()).empty());
  // 1.3 s over the empty page on the 2-core build VM with other jobs running: a bound for CI.
  EXPECT_LT(seconds - empty_seconds, 5 * testing::TimeScale()) << seconds << " s, an empty page " << empty_seconds;
  std::printf("report.html: %.0f KB, screenshot in %.1f s (an empty page: %.1f s)\n",
              fs::file_size(out / "report.html") / 1e3, seconds, empty_seconds);
}

TEST_F(GthSfm, SingleImageTextAndPadMode) {
  const fs::path out = tmp_.path() / "one";
  std::string log;
  ASSERT_EQ(Sfm(Images(1).string() + " -o " + out.string() + TinyModel() + " --text --mode pad --max-points 1000", &log), 0)
      << log;
  EXPECT_TRUE(fs::is_regular_file(out / "sparse/0/images.txt"));
  colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  EXPECT_EQ(rec.images.size(), 1u);
  EXPECT_EQ(rec.cameras.size(), 1u);
}

TEST_F(GthSfm, ImagesOfDifferentSizesGetTheirOwnCameras) {
  fs::path dir = tmp_.path() / "mixed";
  fs::create_directories(dir);
  cv::Mat a = cv::imread(TempleImage(1)), b;
  cv::resize(a, b, cv::Size(320, 400));  // portrait, other aspect
  cv::imwrite((dir / "a.png").string(), a);
  cv::imwrite((dir / "b.jpg").string(), b);
  const fs::path out = tmp_.path() / "mixed_out";
  std::string log;
  ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --max-points 1000", &log), 0) << log;
  colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  ASSERT_EQ(rec.cameras.size(), 2u);
  EXPECT_EQ(rec.cameras.at(1).width, 640u);
  EXPECT_EQ(rec.cameras.at(2).width, 320u);
  EXPECT_EQ(rec.cameras.at(2).height, 400u);
}

TEST_F(GthSfm, BadFoldersAndImages) {
  ExpectRefused((tmp_.path() / "nope").string() + TinyModel(), "nope");
  fs::create_directories(tmp_.path() / "empty");
  ExpectRefused((tmp_.path() / "empty").string() + TinyModel(), "no image");
  fs::create_directories(tmp_.path() / "text");
  std::ofstream(tmp_.path() / "text/readme.txt") << "hello";
  ExpectRefused((tmp_.path() / "text").string() + TinyModel(), "no image");
  fs::path dir = Images(2);
  std::ofstream(dir / "templeSR0003.png") << "not a png at all";
  ExpectRefused(dir.string() + TinyModel(), "templeSR0003.png");
  // --skip-bad-images goes on without it and says so.
  const fs::path out = tmp_.path() / "skipped";
  std::string log;
  ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --skip-bad-images --max-points 500", &log), 0) << log;
  EXPECT_NE(log.find("templeSR0003.png"), std::string::npos) << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["counts"]["images"], 2);
  int skipped = 0;
  for (const auto& wmsg : report["warnings"]) skipped += wmsg.get<std::string>().find("templeSR0003.png") != std::string::npos;
  EXPECT_EQ(skipped, 1);
}

TEST_F(GthSfm, BadWeights) {
  const std::string images = Images(2).string();
  const std::string cfg = " --config " + DataPath("fixtures/vggt_tiny.json");
  ExpectRefused(images + " --weights " + (tmp_.path() / "missing.safetensors").string() + cfg, "missing.safetensors");
  // Truncated: half of the tiny checkpoint.
  const fs::path half = tmp_.path() / "half.safetensors";
  {
    std::ifstream in(DataPath("fixtures/vggt_tiny.safetensors"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(half, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  ExpectRefused(images + " --weights " + half.string() + cfg, "truncated");
  ExpectRefused(images + " --weights " + DataPath("fixtures/megaloc_tiny.safetensors") + cfg, "megaloc_tiny.safetensors");
  ExpectRefused(images + " --weights " + DataPath("fixtures/vggt_tiny.safetensors") + " --config " +
                    DataPath("fixtures/vggt_1b.json"),
                "config and weights belong to different models");
}

TEST_F(GthSfm, NoWeightsAnywhereFailsFastWithTheFetchCommand) {
  // Best of three: the limit is about our work before the check, not about a loaded machine's
  // process start-up.
  double sec = 1e9;
  std::string out;
  int rc = 0;
  for (int attempt = 0; attempt < 3; ++attempt) {
    const auto t0 = std::chrono::steady_clock::now();
    rc = RunCommand("GTH_WEIGHTS=" + (tmp_.path() / "cache").string() + " " + BinPath("gth-sfm") + " " +
                        Images(2).string() + " -o " + (tmp_.path() / "out").string(),
                    &out);
    sec = std::min(sec, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  EXPECT_EQ(rc, 1) << out;
  EXPECT_LT(sec, 1.0 * testing::TimeScale());
  EXPECT_NE(out.find("tools/download-weights.sh vggt"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(tmp_.path() / "out"));
}

// Pi3 runs frame-streamed too (its heads are per frame): the layer-major pass's model.
TEST_F(GthSfm, Pi3AndMegalocDescriptors) {
  const fs::path out = tmp_.path() / "pi3", layer_major = tmp_.path() / "pi3-layer-major";
  const std::string args = Images(4).string() + " --model pi3 --weights " + DataPath("fixtures/pi3_tiny.safetensors") +
                           " --config " + DataPath("fixtures/pi3_tiny.json") +
                           " --k 2 --max-points 2000 --descriptors megaloc --descriptor-weights " +
                           DataPath("fixtures/megaloc_tiny.safetensors") + " --descriptor-config " +
                           DataPath("fixtures/megaloc_tiny.json");
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  ASSERT_EQ(Sfm(args + " -o " + layer_major.string() + " --layer-major", &log), 0) << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["execution"]["mode"], "streamed");
  EXPECT_EQ(nlohmann::json::parse(ReadTextFile((layer_major / "report.json").string()))["execution"]["mode"],
            "layer-major");
  const colmap::Reconstruction a = colmap::ReadReconstruction((out / "sparse/0").string());
  ExpectSameCameras(a, colmap::ReadReconstruction((layer_major / "sparse/0").string()), 1e-4);
  EXPECT_EQ(report["settings"]["network"], "pi3");
  EXPECT_EQ(report["settings"]["descriptors"].get<std::string>().rfind("megaloc", 0), 0u);
  EXPECT_EQ(report["anchors"]["layer_plan"].size(), 18u);  // Pi3's global layers
  EXPECT_EQ(report["anchors"]["frames"].size(), 2u);
  EXPECT_EQ(a.images.size(), 4u);
  // MegaLoc requested without weights: the cache is empty, so the fetch command is named.
  ExpectRefused(Images(2).string() + TinyModel() + " --descriptors megaloc", "tools/download-weights.sh megaloc");
  ExpectRefused(Images(2).string() + TinyModel() + " --model pi3", "config is for model \"vggt\", expected \"pi3\"");
}

TEST_F(GthSfm, ExistingOutputNeedsOverwrite) {
  fs::create_directories(tmp_.path() / "out");
  std::ofstream(tmp_.path() / "out/keep.txt") << "mine";
  std::string out;
  EXPECT_EQ(Sfm(Images(1).string() + " -o " + (tmp_.path() / "out").string() + TinyModel(), &out), 1);
  EXPECT_NE(out.find("already exists (pass --overwrite"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(tmp_.path() / "out/keep.txt"));
  EXPECT_EQ(Sfm(Images(1).string() + " -o " + (tmp_.path() / "out").string() + TinyModel() + " --overwrite --max-points 100", &out), 0)
      << out;
  EXPECT_FALSE(fs::exists(tmp_.path() / "out/keep.txt"));
  EXPECT_TRUE(fs::exists(tmp_.path() / "out/report.json"));
}

TEST_F(GthSfm, TooManyFramesForMemoryIsRefusedWithAdvice) {
  ExpectRefused(Images(2).string() + TinyModel() + " --memory-fraction 0.000001", "--max-frames");
}

TEST_F(GthSfm, UsageErrorsExitWithTwo) {
  std::string out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " " + Images(1).string(), &out), 2) << out;
  EXPECT_NE(out.find("--output"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " x -o y --mode sideways", &out), 2) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " --help", &out), 0);
  for (const char* flag : {"--max-frames", "--stride", "--conf-percentile", "--max-points", "--dense", "--k", "--sigma",
                           "--l-local", "--l-sample", "--threads", "--quiet", "--overwrite", "--skip-bad-images"})
    EXPECT_NE(out.find(flag), std::string::npos) << flag;
}

// ------------------------------------------------------------------ outputs and the user's data

// -o equal to, or above, the image folder would replace the images with --overwrite: refused
// before any work, for every program that writes an output folder.
TEST_F(GthSfm, NeverWritesOverItsInputs) {
  const fs::path images = Images(2);
  const size_t before = std::distance(fs::directory_iterator(images), fs::directory_iterator());
  std::string out;
  for (const fs::path& o : {images, images.parent_path(), images / "..", images / "."}) {
    EXPECT_EQ(Sfm(images.string() + " -o " + o.string() + TinyModel() + " --overwrite", &out), 1) << o << out;
    EXPECT_NE(out.find("replacing it would delete"), std::string::npos) << out;
  }
  // Through a symbolic link too.
  fs::create_directory_symlink(images, tmp_.path() / "link");
  EXPECT_EQ(Sfm(images.string() + " -o " + (tmp_.path() / "link").string() + TinyModel() + " --overwrite", &out), 1);
  EXPECT_NE(out.find("replacing it would delete the input"), std::string::npos) << out;
  // The weights file is an input as well.
  const fs::path w = tmp_.path() / "w.safetensors";
  fs::copy_file(DataPath("fixtures/vggt_tiny.safetensors"), w);
  EXPECT_EQ(Sfm(images.string() + " -o " + w.string() + " --weights " + w.string() + " --config " +
                    DataPath("fixtures/vggt_tiny.json") + " --overwrite",
                &out),
            1);
  EXPECT_TRUE(fs::is_regular_file(w));
  // gth-sfm refine, gth-refine and gth-compare refuse the same.
  const fs::path model = tmp_.path() / "model";
  ASSERT_EQ(Sfm(images.string() + " -o " + model.string() + TinyModel() + " --max-points 200", &out), 0) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-sfm") + " refine " + (model / "sparse/0").string() + " --images " + images.string() +
                           " -o " + images.string() + " --overwrite",
                       &out),
            1);
  EXPECT_NE(out.find("gth-sfm refine: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("replacing it would delete the input"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-refine") + " " + (model / "sparse/0").string() + " --images " + images.string() +
                           " -o " + model.string() + " --overwrite",
                       &out),
            1);
  EXPECT_NE(out.find("replacing it would delete the input"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(BinPath("gth-compare") + " " + images.string() + " -o " + tmp_.path().string() +
                           " --overwrite --skip-gth-sfm",
                       &out),
            1);
  EXPECT_NE(out.find("replacing it would delete the input"), std::string::npos) << out;
  EXPECT_EQ(static_cast<size_t>(std::distance(fs::directory_iterator(images), fs::directory_iterator())), before);
  EXPECT_TRUE(fs::is_regular_file(model / "sparse/0/images.bin"));
}

// "-o out/" is the folder out, not a staging folder inside it.
TEST_F(GthSfm, TrailingSlashInTheOutputPath) {
  const fs::path out = tmp_.path() / "slash";
  std::string log;
  ASSERT_EQ(Sfm(Images(1).string() + " -o " + out.string() + "/" + TinyModel() + " --max-points 100", &log), 0) << log;
  EXPECT_TRUE(fs::is_regular_file(out / "report.json"));
  for (auto& e : fs::directory_iterator(out)) EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos);
  for (auto& e : fs::directory_iterator(tmp_.path()))
    EXPECT_EQ(e.path().filename().string().find(".slash.tmp"), std::string::npos) << e.path();
}

// Starts gth-sfm in the background; returns its pid. Its exit status lands in `rc_file`. (The
// subshell must not hold RunCommand's pipe, or RunCommand would wait for it.)
pid_t StartSfm(const std::string& args, const fs::path& log, const fs::path& rc_file) {
  const fs::path pid_file = rc_file.string() + ".pid";
  const std::string cmd = "(" + BinPath("gth-sfm") + " " + args + " --threads 2 > " + log.string() + " 2>&1 & p=$!; echo $p > " +
                          pid_file.string() + "; wait $p; echo $? > " + rc_file.string() + ") > /dev/null 2>&1 < /dev/null &";
  EXPECT_EQ(RunCommand(cmd), 0);
  for (int i = 0; i < 5000 && !fs::exists(pid_file); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the shell writes the file
  return static_cast<pid_t>(std::stol(ReadTextFile(pid_file.string())));
}

// Waits for the staging folder of `out` (".<name>.tmp-<pid>") to appear; false after 60 s.
bool WaitForStaging(const fs::path& out, pid_t pid) {
  const fs::path staging = out.parent_path() / ("." + out.filename().string() + ".tmp-" + std::to_string(pid));
  for (int i = 0; i < 60000; ++i) {
    if (fs::exists(staging)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

int WaitForExit(const fs::path& rc_file) {
  for (int i = 0; i < 120000 && !fs::exists(rc_file); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  return std::stoi(ReadTextFile(rc_file.string()));
}

// SIGTERM and Ctrl-C (SIGINT) in the middle of a run remove the staging folder and say so; a
// SIGKILL (what the OOM killer sends) cannot be caught: the next run names what it left.
TEST_F(GthSfm, InterruptsLeaveNothingAndKillsAreNamedNextTime) {
  const fs::path images = Images(16);
  const std::string args = images.string() + TinyModel() + " --max-points 20000";
  for (int sig : {SIGTERM, SIGINT}) {
    const fs::path out = tmp_.path() / ("sig" + std::to_string(sig)), log = tmp_.path() / "sig.log",
                   rc = tmp_.path() / ("rc" + std::to_string(sig));
    const pid_t pid = StartSfm(args + " -o " + out.string(), log, rc);
    ASSERT_TRUE(WaitForStaging(out, pid));
    // Stopped first so that the signal surely arrives mid-run, however fast the machine.
    ::kill(pid, SIGSTOP);
    ::kill(pid, sig);
    ::kill(pid, SIGCONT);
    EXPECT_EQ(WaitForExit(rc), 128 + sig);
    const std::string text = ReadTextFile(log.string());
    EXPECT_NE(text.find(sig == SIGTERM ? "interrupted by SIGTERM" : "interrupted by SIGINT"), std::string::npos) << text;
    EXPECT_NE(text.find("removed the unfinished output"), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(out));
    for (auto& e : fs::directory_iterator(tmp_.path()))
      EXPECT_EQ(e.path().filename().string().find("." + out.filename().string() + ".tmp"), std::string::npos)
          << e.path();
  }
  const fs::path out = tmp_.path() / "killed", log = tmp_.path() / "kill.log", rc = tmp_.path() / "rc9";
  const pid_t pid = StartSfm(args + " -o " + out.string(), log, rc);
  ASSERT_TRUE(WaitForStaging(out, pid));
  ::kill(pid, SIGKILL);
  EXPECT_EQ(WaitForExit(rc), 128 + SIGKILL);
  const fs::path staging = tmp_.path() / (".killed.tmp-" + std::to_string(pid));
  ASSERT_TRUE(fs::exists(staging));
  std::string next;
  ASSERT_EQ(Sfm(Images(1).string() + " -o " + out.string() + TinyModel() + " --max-points 100", &next), 0) << next;
  EXPECT_NE(
      next.find(": 1 folder of unfinished output left by earlier runs that were killed (their "
                "processes are gone), not used: remove them with rm -r '" +
                staging.string() + "'\n"),
      std::string::npos)
      << next;
  EXPECT_TRUE(fs::exists(staging));  // named, never deleted behind the user's back
  EXPECT_TRUE(fs::is_regular_file(out / "report.json"));
}

// ------------------------------------------------------------------ CI on any CPU

// Where oneDNN has no bf16 products (here: oneDNN held to AVX2, as on an AVX2-only CPU), --bf16
// stops at once with one line saying what the CPU lacks, before any output.
TEST_F(GthSfm, Bf16WithoutAvx512FailsAtOnceSayingWhy) {
  std::string out;
  EXPECT_EQ(RunCommand("ONEDNN_MAX_CPU_ISA=AVX2 GTH_WEIGHTS=" + (tmp_.path() / "none").string() + " " + BinPath("gth-sfm") +
                           " " + Images(1).string() + " -o " + (tmp_.path() / "out").string() + TinyModel() + " --bf16",
                       &out),
            1)
      << out;
  EXPECT_NE(out.find("gth-sfm: error: --bf16: this CPU lacks AVX-512"), std::string::npos) << out;
  EXPECT_NE(out.find("oneDNN found AVX2"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_FALSE(fs::exists(tmp_.path() / "out"));
}

// Where it has them, --bf16 runs, and warns in one line when this CPU's bf16 products measure
// slower than its float32 ones (both rates measured here too; only asserted where they differ
// by more than a fifth, so that two processes' measurements agree).
TEST_F(GthSfm, Bf16RunsAndWarnsWhereItIsSlower) {
  std::string why;
  if (!nn::Bf16MatmulSupported(&why)) GTEST_SKIP() << why;
  std::string out;
  ASSERT_EQ(
      Sfm(Images(1).string() + " -o " + (tmp_.path() / "out").string() + TinyModel() + " --bf16",
          &out),
      0)
      << out;
  EXPECT_TRUE(fs::is_regular_file(tmp_.path() / "out" / "report.json"));
  const nn::Bf16Rates& r = nn::MeasureBf16Rates();
  const bool warned =
      out.find("warning: --bf16: this CPU runs bf16 products at ") != std::string::npos;
  if (r.bf16_gflops < 0.8 * r.f32_gflops) {
    EXPECT_TRUE(warned) << out;
  }
  if (r.bf16_gflops > 1.2 * r.f32_gflops) {
    EXPECT_FALSE(warned) << out;
  }
  std::printf("bf16 %.0f GFLOP/s, float32 %.0f: %s\n", r.bf16_gflops, r.f32_gflops,
              warned ? "warned" : "no warning");
}

// ------------------------------------------------------------------ failing before the compute

// Every check that needs only the names and sizes runs before the weights are read: with a
// weights file that is not even a safetensors file, these runs must fail on the images.
TEST_F(GthSfm, ImageProblemsAreFoundBeforeTheWeightsAreRead) {
  const fs::path junk = tmp_.path() / "junk.safetensors";
  std::ofstream(junk) << "not weights";
  const std::string bad_weights = " --weights " + junk.string() + " --config " + DataPath("fixtures/vggt_tiny.json");
  // A name with a space under --text.
  fs::path spaced = tmp_.path() / "spaced";
  fs::create_directories(spaced);
  fs::copy_file(TempleImage(1), spaced / "my image.png");
  ExpectRefused(spaced.string() + bad_weights + " --text", "my image.png: COLMAP's text format cannot hold a name");
  // --shared-camera with two sizes.
  fs::path mixed = tmp_.path() / "mixed2";
  fs::create_directories(mixed);
  cv::Mat a = cv::imread(TempleImage(1)), b;
  cv::resize(a, b, cv::Size(320, 240));
  cv::imwrite((mixed / "a.png").string(), a);
  cv::imwrite((mixed / "b.png").string(), b);
  ExpectRefused(mixed.string() + bad_weights + " --shared-camera", "--shared-camera needs images of one size");
  // An image too elongated for VGGT's preprocessing is a bad image: named, and skippable.
  fs::path thin = tmp_.path() / "thin";
  fs::create_directories(thin);
  fs::copy_file(TempleImage(1), thin / "a.png");
  cv::imwrite((thin / "b.png").string(), cv::Mat(4, 4000, CV_8UC3, cv::Scalar(90, 90, 90)));
  ExpectRefused(thin.string() + bad_weights, "b.png");
  ExpectRefused(thin.string() + bad_weights + " --skip-bad-images", "junk.safetensors");
  std::string log;
  const fs::path out = tmp_.path() / "thin_out";
  ASSERT_EQ(Sfm(thin.string() + " -o " + out.string() + TinyModel() + " --skip-bad-images --max-points 100", &log), 0)
      << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["counts"]["images"], 1);
  EXPECT_EQ(report["counts"]["skipped_images"], 1);
}

// A file name that is not UTF-8 is kept byte for byte in the model; the reports stay valid JSON
// and say so.
TEST_F(GthSfm, NonUtf8FileNames) {
  fs::path dir = tmp_.path() / "latin1";
  fs::create_directories(dir);
  const std::string name = "caf\xE9.png";  // Latin-1 e-acute
  fs::copy_file(TempleImage(1), dir / name);
  fs::copy_file(TempleImage(2), dir / "b.png");
  const fs::path out = tmp_.path() / "latin1_out";
  std::string log;
  ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --max-points 500", &log), 0) << log;
  const colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  bool found = false;
  for (const auto& [id, img] : rec.images) found = found || img.name == name;
  EXPECT_TRUE(found);
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_NE(report["warnings"].dump().find("caf\\\\xE9.png"), std::string::npos) << report["warnings"].dump();
  EXPECT_TRUE(fs::is_regular_file(out / "report.html"));
}

// A corrupt JPEG that still ends with its end marker decodes with grey blocks: a bad image.
// Symbolic link loops, dangling links and other files are logged with the reason and counted.
TEST_F(GthSfm, CorruptJpegsAndOddFilesAreNamed) {
  fs::path dir = tmp_.path() / "odd";
  fs::create_directories(dir);
  fs::copy_file(TempleImage(1), dir / "a.png");
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", cv::imread(TempleImage(2)), jpeg);
  // Overwrite a stretch of the entropy-coded data in the middle; the end marker stays.
  for (size_t i = jpeg.size() / 2; i < jpeg.size() / 2 + 64; ++i) jpeg[i] = static_cast<uint8_t>(i * 37);
  std::ofstream(dir / "b.jpg", std::ios::binary).write(reinterpret_cast<const char*>(jpeg.data()), jpeg.size());
  fs::create_symlink("missing.png", dir / "dangling.png");
  fs::create_symlink("loop2.png", dir / "loop1.png");
  fs::create_symlink("loop1.png", dir / "loop2.png");
  std::ofstream(dir / "notes.txt") << "x";
  ExpectRefused(dir.string() + TinyModel(), "b.jpg: corrupt JPEG data (libjpeg: Corrupt JPEG data");
  const fs::path out = tmp_.path() / "odd_out";
  std::string log;
  ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --skip-bad-images --max-points 100", &log), 0)
      << log;
  EXPECT_NE(log.find("dangling.png: not used (broken symbolic link"), std::string::npos) << log;
  // The two loops, one reason: one line.
  EXPECT_NE(log.find("entries not used (symbolic link loop): 2 (loop1.png, loop2.png)"), std::string::npos) << log;
  EXPECT_EQ(log.find("Corrupt JPEG data: "), log.find("b.jpg: corrupt JPEG data (libjpeg: Corrupt JPEG data") +
                                                 std::string("b.jpg: corrupt JPEG data (libjpeg: ").size())
      << "libjpeg printed on its own: " << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["counts"]["images"], 1);
  EXPECT_EQ(report["counts"]["skipped_images"], 1);
  EXPECT_EQ(report["counts"]["skipped_files"], 4);  // dangling, two loops, notes.txt
  std::string reasons = report["inputs"]["skipped_files"].dump();
  EXPECT_NE(reasons.find("not an image file name"), std::string::npos) << reasons;
}

// ------------------------------------------------------------------ the official behaviour

// As COLMAP, VGGT's and MegaLoc's loaders: the stored pixels, not the EXIF-rotated ones, so the
// cameras have the size of the pixels COLMAP reads.
TEST_F(GthSfm, ExifOrientationIsNotAppliedAsInColmap) {
  fs::path dir = tmp_.path() / "exif";
  fs::create_directories(dir);
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", cv::imread(TempleImage(1)), jpeg);  // 640 x 480 stored
  const std::vector<uint8_t> tagged = image::testing::InsertJpegExif(jpeg, 6);  // "rotate 90 to view"
  std::ofstream(dir / "phone.jpg", std::ios::binary).write(reinterpret_cast<const char*>(tagged.data()), tagged.size());
  EXPECT_EQ(image::LoadImage((dir / "phone.jpg").string()).exif.orientation, 6);
  const fs::path out = tmp_.path() / "exif_out";
  std::string log;
  ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --max-points 100", &log), 0) << log;
  const colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  EXPECT_EQ(rec.cameras.at(1).width, 640u);
  EXPECT_EQ(rec.cameras.at(1).height, 480u);
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["inputs"]["images"][0]["exif_orientation"], 6);
  EXPECT_NE(report["warnings"].dump().find("the stored pixels are used, not rotated"), std::string::npos);
}

// ------------------------------------------------------------------ known cameras and poses

// The PARAMS of camera `id` in a cameras.txt, as printed.
std::vector<std::string> PrintedParams(const fs::path& cameras_txt, int id) {
  std::istringstream in(ReadTextFile(cameras_txt.string()));
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string first, model, w, h;
    if (!(words >> first >> model >> w >> h) || first != std::to_string(id)) continue;
    std::vector<std::string> params;
    for (std::string p; words >> p;) params.push_back(p);
    return params;
  }
  return {};
}

// The example: the temple's calibration for every image. cameras.txt holds it to the
// printed digits, and every observation of sparse/0 reprojects onto its point through it.
TEST_F(GthSfm, GivenIntrinsicsComeOutExactlyAndTheObservationsReprojectWithThem) {
  const fs::path out = tmp_.path() / "known";
  std::string log;
  ASSERT_EQ(Sfm(Images(4).string() + " -o " + out.string() + TinyModel() +
                    " --k 2 --max-points 3000 --text --min-track-length 1 --camera-model PINHOLE --shared-camera"
                    " --camera-params \"1520.4,1525.9,302.32,246.87\"",
                &log),
            0)
      << log;
  const std::vector<std::string> printed = PrintedParams(out / "sparse/0/cameras.txt", 1);
  ASSERT_EQ(printed.size(), 4u);
  const std::vector<double> given{1520.4, 1525.9, 302.32, 246.87};
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(std::strtod(printed[i].c_str(), nullptr), given[i]) << printed[i];
  const colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  ASSERT_EQ(rec.cameras.size(), 1u);
  ASSERT_GT(rec.points3D.size(), 100u);
  double worst = 0;
  for (const auto& [id, pt] : rec.points3D)
    for (const colmap::TrackElement& el : pt.track) {
      const colmap::Image& img = rec.images.at(el.image_id);
      const Eigen::Vector3d x = img.cam_from_world * pt.xyz;
      const Eigen::Vector2d uv(1520.4 * x.x() / x.z() + 302.32, 1525.9 * x.y() / x.z() + 246.87);
      worst = std::max(worst, (uv - img.points2D.at(el.point2D_idx).xy).norm());
    }
  EXPECT_LT(worst, 1e-3);
  // The tiny network's focal length is far from the temple's: one warning line says so.
  size_t lines = 0;
  for (size_t at = log.find("differs from the known one by more than 20%"); at != std::string::npos;
       at = log.find("differs from the known one by more than 20%", at + 1))
    ++lines;
  EXPECT_EQ(lines, 1u) << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["known"]["cameras"]["source"], "--camera-params");
  EXPECT_EQ(report["known"]["cameras"]["images"], 4);
  EXPECT_EQ(report["known"]["cameras"]["focal_vs_network"]["beyond_bound"], 4);
}

// --cameras: each image's camera from a COLMAP model by name (the temple's ground truth), and its
// poses as priors: without --refine the model is moved into their frame by the similarity of the
// camera centres, which puts the centres' centroid on the priors'.
TEST_F(GthSfm, CamerasPerImageAndPosePriorsFromAColmapModel) {
  const fs::path gt = SourcePath("data/examples/templeSparseRing/gt");
  const fs::path out = tmp_.path() / "per_image";
  std::string log;
  ASSERT_EQ(Sfm(Images(4).string() + " -o " + out.string() + TinyModel() + " --k 2 --max-points 1000 --cameras " +
                    gt.string() + " --pose-priors " + gt.string(),
                &log),
            0)
      << log;
  const colmap::Reconstruction truth = colmap::ReadCamerasAndImages(gt.string());
  const colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
  ASSERT_EQ(rec.images.size(), 4u);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), truth_centroid = Eigen::Vector3d::Zero();
  for (const auto& [id, img] : rec.images) {
    const colmap::Image* t = nullptr;
    for (const auto& [tid, timg] : truth.images)
      if (timg.name == img.name) t = &timg;
    ASSERT_TRUE(t) << img.name;
    EXPECT_EQ(rec.cameras.at(img.camera_id).params, truth.cameras.at(t->camera_id).params) << img.name;
    centroid += img.ProjectionCenter() / 4;
    truth_centroid += t->ProjectionCenter() / 4;
  }
  EXPECT_LT((centroid - truth_centroid).norm(), 1e-6 * (1 + truth_centroid.norm()));
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["known"]["pose_priors"]["images"], 4);
  EXPECT_NE(report["known"]["cameras"]["source"].get<std::string>().find("--cameras"), std::string::npos);
}

// The EXIF focal length (FocalLengthIn35mmFilm) replaces the network's where no camera is given.
TEST_F(GthSfm, ExifFocalLengthReplacesTheNetworks) {
  const fs::path dir = tmp_.path() / "exif_focal";
  fs::create_directories(dir);
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", cv::imread(TempleImage(1)), jpeg);
  image::testing::ExifTags tags;
  tags.focal_35mm = 50;
  image::testing::WriteBytes((dir / "a.jpg").string(),
                             image::testing::InsertJpegApp1(jpeg, image::testing::CameraExifBlock(tags, false)));
  for (const char* use : {"prior", "off"}) {
    const fs::path out = tmp_.path() / (std::string("exif_focal_") + use);
    std::string log;
    ASSERT_EQ(Sfm(dir.string() + " -o " + out.string() + TinyModel() + " --max-points 100 --exif-focal " + use, &log), 0)
        << log;
    const colmap::Reconstruction rec = colmap::ReadReconstruction((out / "sparse/0").string());
    const double want = 50 * std::hypot(640, 480) / std::hypot(36, 24);
    if (std::string(use) == "prior")
      EXPECT_NEAR(rec.cameras.at(1).params[0], want, 1e-9);
    else
      EXPECT_GT(std::abs(rec.cameras.at(1).params[0] - want), 1);
  }
}

// Bad known cameras: a usage error (exit 2) for the options, one line naming the folder or the
// image (exit 1) for a model that does not fit; no output folder either way.
TEST_F(GthSfm, BadKnownCamerasAreOneLineBeforeAnyCompute) {
  const std::string images = Images(2).string() + TinyModel();
  const std::string gt = SourcePath("data/examples/templeSparseRing/gt");
  ExpectRefused(images + " --camera-params 1520.4,302.32,246.87", "PINHOLE takes 4 values (fx,fy,cx,cy), got 3", 2);
  ExpectRefused(images + " --camera-model SIMPLE_PINHOLE --camera-params 1520,302,246,1", "takes 3 values (f,cx,cy)",
                2);
  ExpectRefused(images + " --camera-params 1,2,3,4 --cameras " + gt, "both give the cameras", 2);
  ExpectRefused(images + " --cameras " + gt + " --shared-camera", "--shared-camera does not apply", 2);
  ExpectRefused(images + " --camera-params 1,2,3,4 --points pointmap", "need --points depth", 2);
  ExpectRefused(images + " --cameras " + (tmp_.path() / "none").string(), "--cameras " + (tmp_.path() / "none").string() + ": not a folder");
  const fs::path other = Images(2) / "other.png";
  fs::copy_file(TempleImage(3), other);
  ExpectRefused(Images(2).string() + TinyModel() + " --cameras " + gt, "no image 'other.png' in the model");
  fs::remove(other);
  ExpectRefused(images + " --pose-priors " + (tmp_.path() / "none.txt").string(), "no such file or folder");
  ExpectRefused(images + " --pose-priors gps", "0 of 2 images have a pose prior");
}

// Pi3 holds its two decoder layers in memory: --retain disk says it has no effect, and the report
// does not claim a temporary file.
TEST_F(GthSfm, Pi3RetainIsReportedTruthfully) {
  const fs::path out = tmp_.path() / "pi3disk";
  std::string log;
  ASSERT_EQ(Sfm(Images(2).string() + " -o " + out.string() + " --model pi3 --weights " +
                    DataPath("fixtures/pi3_tiny.safetensors") + " --config " + DataPath("fixtures/pi3_tiny.json") +
                    " --retain disk --max-points 200",
                &log),
            0)
      << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["memory"]["retained_layers"], "memory, one batch at a time");  // streamed
  EXPECT_NE(report["warnings"].dump().find("--retain disk has no effect with pi3"), std::string::npos);
}

// The default plan streams (anchors first, then the other frames in batches against the anchor
// cache): the same model as the layer-major pass, within float rounding.
TEST_F(GthSfm, StreamedAndLayerMajorRunsGiveTheSameModel) {
  const std::string images = Images(5).string();
  std::string log;
  const fs::path streamed = tmp_.path() / "streamed", layer_major = tmp_.path() / "layer_major";
  ASSERT_EQ(Sfm(images + " -o " + streamed.string() + TinyModel() + " --k 2 --batch 2 --max-points 3000", &log), 0) << log;
  ASSERT_EQ(Sfm(images + " -o " + layer_major.string() + TinyModel() + " --k 2 --layer-major --max-points 3000", &log), 0)
      << log;
  const nlohmann::json a = nlohmann::json::parse(ReadTextFile((streamed / "report.json").string()));
  const nlohmann::json b = nlohmann::json::parse(ReadTextFile((layer_major / "report.json").string()));
  EXPECT_EQ(a["execution"]["mode"], "streamed");
  EXPECT_EQ(a["execution"]["batch"], 2);
  EXPECT_GT(a["execution"]["anchor_cache_bytes"].get<int64_t>(), 0);
  EXPECT_EQ(b["execution"]["mode"], "layer-major");
  EXPECT_EQ(a["anchors"]["frames"], b["anchors"]["frames"]);
  EXPECT_EQ(a["anchors"]["layer_plan"], b["anchors"]["layer_plan"]);
  const colmap::Reconstruction ra = colmap::ReadReconstruction((streamed / "sparse/0").string());
  ASSERT_EQ(ra.images.size(), 5u);
  ExpectSameCameras(ra, colmap::ReadReconstruction((layer_major / "sparse/0").string()), 1e-4);
}

// ------------------------------------------------------------------ resume and MPI

int CountFrameFiles(const fs::path& dir) {
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    n += e.path().filename().string().rfind("frame_", 0) == 0 && e.path().extension() == ".bin";
  return n;
}

// The checkpoint folder beside `out` (sfm/checkpoint.h).
fs::path CheckpointOf(const fs::path& out) {
  return out.parent_path() / ("." + out.filename().string() + ".checkpoint");
}

// Byte equality of every file of two model folders (sparse/0, points.ply).
void ExpectSameModelFiles(const fs::path& a, const fs::path& b) {
  for (const char* f : {"sparse/0/cameras.bin", "sparse/0/images.bin", "sparse/0/points3D.bin", "points.ply"})
    EXPECT_TRUE(ReadTextFile((a / f).string()) == ReadTextFile((b / f).string())) << f << " differs";
}

// SIGKILL in the middle of the frame pass leaves the finished frames in the checkpoint folder;
// the same command then skips them and writes the same model, bit for bit. A changed option
// never reuses them.
TEST_F(GthSfm, KilledRunResumesToTheSameModel) {
  const fs::path images = Images(8);
  const std::string args = images.string() + TinyModel() + " --k 2 --max-points 20000";
  const fs::path reference = tmp_.path() / "reference";
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + reference.string(), &log), 0) << log;
  EXPECT_FALSE(fs::exists(tmp_.path() / ".reference.checkpoint")) << "removed after the model was written";

  const fs::path out = tmp_.path() / "resumed", checkpoint = tmp_.path() / ".resumed.checkpoint";
  int finished = 0;
  for (int attempt = 0; attempt < 5 && (finished <= 2 || finished >= 8); ++attempt) {
    const fs::path rc = tmp_.path() / ("rc" + std::to_string(attempt)), run_log = tmp_.path() / "run.log";
    const pid_t pid = StartSfm(args + " -o " + out.string(), run_log, rc);
    // The two anchors and at least one other frame, then stopped and killed mid-pass.
    for (int i = 0; i < 60000 && CountFrameFiles(checkpoint) < 3 && !fs::exists(rc); ++i)
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    ::kill(pid, SIGSTOP);
    ::kill(pid, SIGKILL);
    WaitForExit(rc);
    finished = CountFrameFiles(checkpoint);
    fs::remove_all(out);
  }
  ASSERT_GT(finished, 2);
  ASSERT_LT(finished, 8) << "every run finished before it could be killed";
  EXPECT_FALSE(fs::exists(out));
  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  // The anchors run again (their keys and values are not kept); every other finished frame is read.
  EXPECT_EQ(report["execution"]["frames_resumed"].get<int>(), finished - 2) << log;
  ExpectSameModelFiles(out, reference);
  EXPECT_FALSE(fs::exists(checkpoint));

  // Stopped by SIGTERM, which names the finished frames it keeps; then started with another
  // option: nothing is reused, and it says so.
  const fs::path rc = tmp_.path() / "rc-other", run_log = tmp_.path() / "other.log", other = tmp_.path() / "other";
  const pid_t pid = StartSfm(args + " -o " + other.string(), run_log, rc);
  const fs::path other_checkpoint = tmp_.path() / ".other.checkpoint";
  for (int i = 0; i < 60000 && CountFrameFiles(other_checkpoint) < 3 && !fs::exists(rc); ++i)
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ::kill(pid, SIGSTOP);
  ::kill(pid, SIGTERM);
  ::kill(pid, SIGCONT);
  const int stopped = WaitForExit(rc);
  fs::remove_all(other);
  if (stopped == 128 + SIGTERM) {
    const std::string text = ReadTextFile(run_log.string());
    EXPECT_NE(text.find("kept " + other_checkpoint.string() + " (the finished frames: the same command resumes)"),
              std::string::npos)
        << text;
  }
  if (CountFrameFiles(other_checkpoint) > 0) {
    ASSERT_EQ(RunCommand(BinPath("gth-sfm") + " " + args + " --sigma 2 -o " + other.string() + " --threads 2", &log), 0)
        << log;
    EXPECT_NE(log.find("not resuming"), std::string::npos) << log;
    EXPECT_NE(log.find("the options changed"), std::string::npos) << log;
    const nlohmann::json r = nlohmann::json::parse(ReadTextFile((other / "report.json").string()));
    EXPECT_EQ(r["execution"]["frames_resumed"].get<int>(), 0);
  }
}

// Runs `args -o out` in the background and SIGKILLs it (stopped first) once `at_least` frame files
// are finished, trying again from scratch while a run got past its frame pass (`frames` in all).
// Returns the finished frames; the killed runs' pids go to *killed.
int KillMidPass(const fs::path& tmp,
                const std::string& args,
                const fs::path& out,
                int at_least,
                int frames,
                std::vector<pid_t>* killed) {
  const fs::path checkpoint = CheckpointOf(out);
  int finished = 0;
  for (int attempt = 0; attempt < 5 && (finished < at_least || finished >= frames); ++attempt) {
    fs::remove_all(out);
    fs::remove_all(checkpoint);  // each try from the start, so that it can stop mid-pass
    const fs::path rc = tmp / ("kill-rc" + std::to_string(attempt)), log = tmp / "kill.log";
    const pid_t pid = StartSfm(args + " -o " + out.string(), log, rc);
    for (int i = 0; i < 60000 && CountFrameFiles(checkpoint) < at_least && !fs::exists(rc); ++i)
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    ::kill(pid, SIGSTOP);
    ::kill(pid, SIGKILL);
    if (WaitForExit(rc) == 128 + SIGKILL) killed->push_back(pid);  // its staging folder is left
    finished = CountFrameFiles(checkpoint);
  }
  fs::remove_all(out);
  return finished;
}

// frame_%06d.bin's frame numbers, sorted.
std::vector<int> FrameFiles(const fs::path& dir) {
  std::vector<int> frames;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("frame_", 0) == 0 && e.path().extension() == ".bin")
      frames.push_back(std::stoi(name.substr(6)));
  }
  std::sort(frames.begin(), frames.end());
  return frames;
}

std::string FrameFile(int frame) {
  char name[32];
  std::snprintf(name, sizeof(name), "frame_%06d.bin", frame);
  return name;
}

// What a crash of the storage leaves: one finished frame file with 64 bytes of its data flipped,
// another cut to half, an anchor's file gone. The same command finds them, says so in one line,
// computes those frames again and writes the uninterrupted run's model; the staging folders of the
// killed runs are named in one line, and removed by a run with --overwrite.
TEST_F(GthSfm, DamagedCheckpointIsComputedAgain) {
  const int n = 8;
  const std::string args = Images(n).string() + TinyModel() + " --k 2 --max-points 20000";
  const fs::path reference = tmp_.path() / "reference";
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + reference.string(), &log), 0) << log;
  const nlohmann::json reference_report =
      nlohmann::json::parse(ReadTextFile((reference / "report.json").string()));
  const std::vector<int> anchors = reference_report["anchors"]["frames"].get<std::vector<int>>();
  ASSERT_EQ(anchors.size(), 2u);
  ASSERT_NE(std::find(anchors.begin(), anchors.end(), 0), anchors.end())
      << "VGGT's reference frame is an anchor";

  const fs::path out = tmp_.path() / "resumed", checkpoint = tmp_.path() / ".resumed.checkpoint";
  std::vector<pid_t> killed;
  const int finished = KillMidPass(tmp_.path(), args, out, 5, n, &killed);
  ASSERT_GE(finished, 5);
  ASSERT_LT(finished, n) << "every run finished before it could be killed";
  std::vector<int> others;
  for (int f : FrameFiles(checkpoint))
    if (std::find(anchors.begin(), anchors.end(), f) == anchors.end()) others.push_back(f);
  ASSERT_GE(others.size(), 3u);
  const fs::path flipped = checkpoint / FrameFile(others[0]),
                 halved = checkpoint / FrameFile(others[1]);
  {
    std::string bytes = ReadTextFile(flipped.string());
    for (size_t i = bytes.size() / 2; i < bytes.size() / 2 + 64; ++i)
      bytes[i] = static_cast<char>(~bytes[i]);
    std::ofstream(flipped, std::ios::binary) << bytes;
  }
  fs::resize_file(halved, fs::file_size(halved) / 2);
  ASSERT_TRUE(fs::remove(checkpoint / FrameFile(0)));

  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  const std::vector<std::string> damaged = LinesWith(log, "damaged since they were written");
  ASSERT_EQ(damaged.size(), 1u) << log;
  EXPECT_NE(
      damaged[0].find("warning: " + checkpoint.string() + ": 2 finished frame file(s) damaged"),
      std::string::npos)
      << damaged[0];
  EXPECT_NE(damaged[0].find(flipped.filename().string() + " (checksum mismatch"), std::string::npos)
      << damaged[0];
  EXPECT_NE(damaged[0].find(halved.filename().string() + " (cut short ("), std::string::npos)
      << damaged[0];
  EXPECT_EQ(damaged[0].find(FrameFile(0)), std::string::npos)
      << "a missing anchor is no damage: " << damaged[0];
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["execution"]["frames_resumed"].get<int>(), static_cast<int>(others.size()) - 2)
      << log;
  ExpectSameModelFiles(out, reference);
  EXPECT_FALSE(fs::exists(checkpoint));

  // Every killed run's staging folder, in one line with the command that removes them; kept.
  const std::vector<std::string> staging =
      LinesWith(log, "of unfinished output left by earlier runs");
  ASSERT_EQ(staging.size(), 1u) << log;
  for (pid_t pid : killed) {
    const fs::path p = tmp_.path() / (".resumed.tmp-" + std::to_string(pid));
    EXPECT_NE(staging[0].find(" '" + p.string() + "'"), std::string::npos) << staging[0];
    EXPECT_TRUE(fs::is_directory(p)) << p;
  }
  const std::string folders =
      std::to_string(killed.size()) + (killed.size() == 1 ? " folder" : " folders");
  EXPECT_NE(staging[0].find(": " + folders + " of unfinished output"), std::string::npos)
      << staging[0];
  // --overwrite replaces this output: the dead runs' folders go, said in one line.
  ASSERT_EQ(Sfm(Images(1).string() + " -o " + out.string() + TinyModel() +
                    " --max-points 100 --overwrite",
                &log),
            0)
      << log;
  EXPECT_EQ(
      LinesWith(log, "removed " + folders + " of unfinished output left by earlier runs").size(),
      1u)
      << log;
  for (auto& e : fs::directory_iterator(tmp_.path()))
    EXPECT_EQ(e.path().filename().string().find(".resumed.tmp-"), std::string::npos) << e.path();
}

// Images changed while the run was down: no finished frame is reused, whatever the frames the
// change touched; the model is the one of the changed images.
TEST_F(GthSfm, ChangedImagesAreNotResumed) {
  const int n = 8;
  const fs::path images = Images(n);
  const std::string args = images.string() + TinyModel() + " --k 2 --max-points 20000";
  const fs::path out = tmp_.path() / "resumed", checkpoint = tmp_.path() / ".resumed.checkpoint";
  std::vector<pid_t> killed;
  const int finished = KillMidPass(tmp_.path(), args, out, 3, n, &killed);
  ASSERT_GE(finished, 3);
  ASSERT_LT(finished, n) << "every run finished before it could be killed";
  // A finished frame that is no anchor: reusing it would change the model.
  const nlohmann::json manifest =
      nlohmann::json::parse(ReadTextFile((checkpoint / "manifest.json").string()));
  int changed = -1;
  for (int f : FrameFiles(checkpoint))
    if (changed < 0 && !manifest["anchors"].is_null() &&
        std::find(manifest["anchors"].begin(), manifest["anchors"].end(), f) ==
            manifest["anchors"].end())
      changed = f;
  ASSERT_GE(changed, 0) << manifest.dump();
  const fs::path image = images / fs::path(TempleImage(changed + 1)).filename();
  cv::Mat pixels = cv::imread(image.string());
  cv::rectangle(pixels, cv::Rect(200, 150, 240, 180), cv::Scalar(0, 200, 255), cv::FILLED);
  ASSERT_TRUE(cv::imwrite(image.string(), pixels));

  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  EXPECT_EQ(LinesWith(log, "not resuming").size(), 1u) << log;
  EXPECT_NE(log.find(checkpoint.string() + ": not resuming " + std::to_string(finished) +
                     " finished frame(s): the images changed; computing every frame again"),
            std::string::npos)
      << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["execution"]["frames_resumed"].get<int>(), 0);
  const fs::path reference = tmp_.path() / "reference";
  ASSERT_EQ(Sfm(args + " -o " + reference.string(), &log), 0) << log;
  ExpectSameModelFiles(out, reference);
}

// ------------------------------------------------------------------ a full disk

// The run the full-disk cases stop: 4 frames (2 anchors) and 250,000 points, so that points.ply
// (3.75 MB), its first output, is the largest file it writes: larger than a frame's checkpoint
// (1.6 MB) and than the network's input pixels (2.4 MB), which the staging folder holds until the
// model is built.
std::string FullDiskArgs(const fs::path& images) {
  return images.string() + TinyModel() + " --k 2 --max-points 250000";
}

// The one line of a run that a full disk stopped, checked for `parts` in order, the last at its
// end; with it, no output folder, no staging folder and no partial frame file beside the output.
void ExpectStoppedCleanly(const std::string& log,
                          const fs::path& out,
                          const std::vector<std::string>& parts) {
  const std::vector<std::string> errors = LinesWith(log, "gth-sfm: error: ");
  ASSERT_EQ(errors.size(), 1u) << log;
  size_t at = 0;
  for (const std::string& part : parts) {
    at = errors[0].find(part, at);
    ASSERT_NE(at, std::string::npos) << "missing '" << part << "' in order in: " << errors[0];
  }
  EXPECT_EQ(at + parts.back().size(), errors[0].size()) << errors[0];
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().find("." + out.filename().string() + ".tmp-"),
              std::string::npos)
        << e.path();
  for (const auto& e : fs::directory_iterator(CheckpointOf(out)))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

// What the error line adds about the checkpoint folder beside `out`.
std::string Kept(int frames, const fs::path& out) {
  return "; " + std::to_string(frames) + " finished frame(s) kept in " +
         CheckpointOf(out).string() + ": the same command resumes them";
}

// The same command once the limit is lifted or the space freed: every finished frame read back
// whole (none damaged) and `resumed` of them skipped, the uninterrupted run's model.
void ExpectResumedToTheSameModel(const std::string& log,
                                 const fs::path& out,
                                 const fs::path& reference,
                                 int resumed) {
  EXPECT_TRUE(LinesWith(log, "damaged").empty()) << log;
  EXPECT_TRUE(LinesWith(log, "unfinished output").empty()) << log;
  const nlohmann::json report = nlohmann::json::parse(ReadTextFile((out / "report.json").string()));
  EXPECT_EQ(report["execution"]["frames_resumed"].get<int>(), resumed) << log;
  ExpectSameModelFiles(out, reference);
  EXPECT_FALSE(fs::exists(CheckpointOf(out)));
}

// Over the file-size limit (ulimit -f) while writing points.ply: the program ignores SIGXFSZ, so
// the write fails (EFBIG) and says so in one line; the finished frames are kept and, without the
// limit, the same command resumes them. Runs anywhere (no mount needed).
TEST_F(GthSfm, FileSizeLimitWhileWritingTheOutputs) {
  const std::string args = FullDiskArgs(Images(4));
  const fs::path reference = tmp_.path() / "reference", out = tmp_.path() / "out";
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + reference.string(), &log), 0) << log;
  {
    testing::FileSizeLimit limit(static_cast<int64_t>(fs::file_size(reference / "points.ply")) - 1);
    ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 1) << log;
  }
  const std::string too_large = "File too large: over this process's file-size limit (ulimit -f)";
  ExpectStoppedCleanly(log, out,
                       {"gth-sfm: error: " + (tmp_.path() / ".out.tmp-").string(),
                        "/points.ply: write failed (" + too_large + ")" + Kept(4, out)});
  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  ExpectResumedToTheSameModel(log, out, reference, 2);
}

// Starts `args -o out`, stops it once `frames` frame files are finished, fills `disk` and lets it
// go on; returns its exit status, and its log in *log. Its log and status go to `tmp`.
int FillTheDiskAfter(testing::SmallDisk* disk,
                     const fs::path& tmp,
                     const std::string& args,
                     const fs::path& out,
                     int frames,
                     std::string* log) {
  static int run = 0;
  const fs::path rc = tmp / ("fill-rc" + std::to_string(++run)), log_file = tmp / "fill.log";
  const fs::path checkpoint = CheckpointOf(out);
  const pid_t pid = StartSfm(args + " --quiet -o " + out.string(), log_file, rc);
  for (int i = 0; i < 300000 && CountFrameFiles(checkpoint) < frames && !fs::exists(rc); ++i)
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  ::kill(pid, SIGSTOP);
  disk->Fill();
  ::kill(pid, SIGCONT);
  const int status = WaitForExit(rc);
  *log = ReadTextFile(log_file.string());
  return status;
}

// A full disk (a tmpfs of the test's own) while checkpointing: the disk fills up after three of
// the four frames; then, with the space freed, while writing the outputs: it fills up again after
// the last frame. Each time one line naming the file, the reason and what to do, the finished
// frames kept whole, no output or staging folder; with the space freed again, the same command
// resumes and writes the uninterrupted run's model.
TEST_F(GthSfm, FullDiskWhileCheckpointingOrWritingTheOutputs) {
  testing::SmallDisk disk(tmp_.path() / "disk", 32 << 20);
  if (!disk.ok()) GTEST_SKIP() << disk.why();
  const int n = 4;
  const std::string args = FullDiskArgs(Images(n));
  const fs::path reference = tmp_.path() / "reference", out = disk.path() / "out",
                 checkpoint = disk.path() / ".out.checkpoint";
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + reference.string(), &log), 0) << log;

  int status = 0, finished = 0;
  for (int attempt = 0; attempt < 3 && (status == 0 || finished == n); ++attempt) {
    disk.Free();
    fs::remove_all(out);
    fs::remove_all(checkpoint);  // each try from the start, so that it can stop mid-pass
    status = FillTheDiskAfter(&disk, tmp_.path(), args, out, 3, &log);
    finished = CountFrameFiles(checkpoint);
  }
  ASSERT_EQ(status, 1) << log;
  ASSERT_EQ(finished, 3) << "every run finished its frames before the disk filled up";
  const std::string full = "No space left on device: free some disk space";
  ExpectStoppedCleanly(log, out,
                       {"gth-sfm: error: " + (checkpoint / "frame_").string(),
                        ".bin: write failed (" + full + ")" + Kept(3, out)});

  disk.Free();
  ASSERT_EQ(FillTheDiskAfter(&disk, tmp_.path(), args, out, n, &log), 1) << log;
  EXPECT_TRUE(LinesWith(log, "damaged").empty()) << log;
  ExpectStoppedCleanly(log, out,
                       {"gth-sfm: error: " + (disk.path() / ".out.tmp-").string(),
                        "/points.ply: write failed (" + full + ")" + Kept(n, out)});

  disk.Free();
  ASSERT_EQ(Sfm(args + " -o " + out.string(), &log), 0) << log;
  ExpectResumedToTheSameModel(log, out, reference, n - 2);
}

// `mpirun -np 2`: rank 0 runs the anchors and sends their cache, both ranks share the frame pass,
// rank 0 writes the model: the single process's model.
TEST_F(GthSfm, MpirunWithTwoRanksGivesTheSingleProcessModel) {
#ifndef GTH_MPIEXEC
  GTEST_SKIP() << "built without MPI (install libopenmpi-dev and openmpi-bin, then reconfigure)";
#else
  const fs::path images = Images(9);
  const std::string args = images.string() + TinyModel() + " --k 3 --max-points 20000 --quiet";
  const fs::path single = tmp_.path() / "single", ranks = tmp_.path() / "ranks";
  std::string log;
  ASSERT_EQ(Sfm(args + " -o " + single.string(), &log), 0) << log;
  // As root in a container and on 2 cores: the flags Open MPI needs there.
  const std::string mpirun = std::string(GTH_MPIEXEC) +
                             " --allow-run-as-root --oversubscribe --bind-to none --mca btl self,vader -np 2 ";
  ASSERT_EQ(RunCommand("OMPI_MCA_rmaps_base_oversubscribe=1 " + mpirun + BinPath("gth-sfm") + " " + args + " -o " +
                           ranks.string() + " --threads 1",
                       &log),
            0)
      << log;
  const nlohmann::json a = nlohmann::json::parse(ReadTextFile((ranks / "report.json").string()));
  EXPECT_EQ(a["execution"]["ranks"], 2);
  EXPECT_EQ(a["execution"]["mode"], "streamed");
  const colmap::Reconstruction ra = colmap::ReadReconstruction((ranks / "sparse/0").string());
  const colmap::Reconstruction rb = colmap::ReadReconstruction((single / "sparse/0").string());
  ASSERT_EQ(ra.images.size(), 9u);
  ASSERT_EQ(ra.points3D.size(), rb.points3D.size());
  ExpectSameCameras(ra, rb, 1e-5);
  EXPECT_FALSE(fs::exists(tmp_.path() / ".ranks.checkpoint"));

  // A rank that fails stops every rank, with its error, and leaves no output folder.
  const fs::path failed = tmp_.path() / "failed";
  EXPECT_NE(RunCommand(mpirun + BinPath("gth-sfm") + " " + args + " -o " + failed.string() +
                           " --threads 1 --layer-major",
                       &log),
            0);
  EXPECT_NE(log.find("gth-sfm: error (rank 0 of 2): an MPI job shares a streamed pass"), std::string::npos)
      << log;
  EXPECT_FALSE(fs::exists(failed));
#endif
}

}  // namespace
}  // namespace gth
