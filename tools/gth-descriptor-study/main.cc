// gth-descriptor-study: how good are frame descriptors as a proxy for co-visibility, on real
// scenes with ground-truth cameras (shared/data layout: images/, gt/ COLMAP TEXT model).
//
// Ground truth: the visual-hull surface visibility overlap of covisibility.h. Candidates: the
// weight-free descriptors of weight_free.h, the GT optical-axis cosine (an oracle, for reference),
// and, when weights are given, MegaLoc (--megaloc-weights) and the VGGT DINO mean-pool fallback
// (--vggt-weights). Per scene: Spearman rank correlation between descriptor similarity and overlap
// over all frame pairs, and the coverage (mean over frames of the max overlap to an anchor) of the
// K anchors that farthest point sampling picks on the similarity, next to FPS on the GT overlap
// itself, evenly spaced indices and random anchors. Prints a Markdown table.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "../common/cli_parse.h"
#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "covisibility.h"
#include "hunt/frame_selection.h"
#include "image/image.h"
#include "image/preprocess.h"
#include "models/megaloc.h"
#include "models/vggt.h"
#include "sfm/descriptors.h"
#include "study.h"
#include "weight_free.h"

namespace fs = std::filesystem;

namespace {

using gth::study::PinholeView;

struct SceneSpec {
  Eigen::AlignedBox3d box;
  std::string mask = "threshold";  // "threshold" (max(R,G,B) > threshold) or "alpha" (alpha > 127)
  double threshold = 0.1;
};

SceneSpec ReadSceneSpec(const nlohmann::json& all,
                        const std::string& name,
                        const std::string& label) {
  GTH_USER_CHECK(all.contains(name)) << label << ": no entry for scene '" << name << "'";
  const nlohmann::json& j = all.at(name);
  SceneSpec s;
  try {
    const auto lo = j.at("box").at(0).get<std::vector<double>>(),
               hi = j.at("box").at(1).get<std::vector<double>>();
    GTH_USER_CHECK(lo.size() == 3 && hi.size() == 3)
        << label << ": " << name << ".box must be [[x,y,z],[x,y,z]]";
    const double pad = j.value("pad", 0.0);
    Eigen::Vector3d a(lo[0], lo[1], lo[2]), b(hi[0], hi[1], hi[2]);
    const Eigen::Vector3d margin = pad * (b - a);
    s.box = Eigen::AlignedBox3d(a - margin, b + margin);
    s.mask = j.value("mask", s.mask);
    s.threshold = j.value("threshold", s.threshold);
  } catch (const nlohmann::json::exception& e) {
    GTH_FAIL() << label << ": scene '" << name << "': " << e.what();
  }
  GTH_USER_CHECK(s.mask == "threshold" || s.mask == "alpha")
      << label << ": " << name << ".mask must be threshold or alpha";
  return s;
}

struct Scene {
  std::string name;
  std::vector<std::string> image_paths;
  std::vector<PinholeView> views;
  std::vector<gth::image::RgbImage> images;
  std::vector<std::vector<uint8_t>> masks;
};

Scene LoadScene(const std::string& dir, const SceneSpec& spec) {
  Scene s;
  s.name = fs::path(dir).filename().string();
  if (s.name.empty()) s.name = fs::path(dir).parent_path().filename().string();
  const gth::colmap::Reconstruction rec = gth::colmap::ReadReconstruction(dir + "/gt");
  std::vector<const gth::colmap::Image*> images;
  for (const auto& [id, im] : rec.images) images.push_back(&im);
  std::sort(images.begin(), images.end(), [](auto* a, auto* b) { return a->name < b->name; });
  for (const gth::colmap::Image* im : images) {
    const gth::colmap::Camera& cam = rec.cameras.at(im->camera_id);
    PinholeView v;
    v.K = gth::colmap::CalibrationMatrix(cam);
    const Eigen::Matrix3x4d m = im->cam_from_world.ToMatrix();
    v.R = m.leftCols<3>();
    v.t = m.col(3);
    v.width = static_cast<int>(cam.width);
    v.height = static_cast<int>(cam.height);
    const std::string path = dir + "/images/" + im->name;
    gth::image::RgbImage rgb = gth::image::LoadImage(path).rgb;  // as the pipeline sees it
    GTH_USER_CHECK(rgb.width == v.width && rgb.height == v.height)
        << path << ": image is " << rgb.width << "x" << rgb.height << " but its GT camera is "
        << v.width << "x" << v.height;
    std::vector<uint8_t> mask(static_cast<size_t>(v.width) * v.height, 0);
    if (spec.mask == "alpha") {
      const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
      GTH_USER_CHECK(raw.channels() == 4 && raw.depth() == CV_8U)
          << path << ": mask 'alpha' needs an 8-bit RGBA image";
      for (int y = 0; y < raw.rows; ++y)
        for (int x = 0; x < raw.cols; ++x)
          mask[static_cast<size_t>(y) * v.width + x] = raw.at<cv::Vec4b>(y, x)[3] > 127;
    } else {
      const int t = static_cast<int>(spec.threshold * 255);
      for (size_t p = 0; p < mask.size(); ++p)
        mask[p] = std::max({rgb.data[3 * p], rgb.data[3 * p + 1], rgb.data[3 * p + 2]}) > t;
    }
    s.image_paths.push_back(path);
    s.views.push_back(v);
    s.images.push_back(std::move(rgb));
    s.masks.push_back(std::move(mask));
  }
  GTH_USER_CHECK(s.views.size() >= 3) << dir << "/gt: fewer than 3 images";
  return s;
}

Eigen::MatrixXd Cosine(const Eigen::MatrixXf& d) {
  return gth::sfm::CosineSimilarity(d).cast<double>();
}

void WriteMatrix(const fs::path& path, const Eigen::MatrixXd& m) {
  std::ostringstream out;
  for (int i = 0; i < m.rows(); ++i) {
    for (int j = 0; j < m.cols(); ++j) out << (j ? "," : "") << m(i, j);
    out << "\n";
  }
  gth::WriteTextFileAtomic(path.string(), out.str());
}

struct Options {
  std::vector<std::string> scenes;
  std::string scenes_config;
  std::vector<int> ks{4, 8};
  int resolution = 128;
  double offset_voxels = 1.5, max_angle = 90;
  int random_samples = 20000;
  std::string megaloc_weights, megaloc_config, vggt_weights, vggt_config, output_dir;
};

int Run(const Options& o) {
  const nlohmann::json config =
      nlohmann::json::parse(gth::ReadTextFile(o.scenes_config), nullptr, false);
  GTH_USER_CHECK(config.is_object()) << o.scenes_config << ": not a JSON object";
  std::unique_ptr<gth::models::MegalocModel> megaloc;
  if (!o.megaloc_weights.empty())
    megaloc = std::make_unique<gth::models::MegalocModel>(
        gth::models::MegalocModel::Load(o.megaloc_weights, o.megaloc_config));
  std::unique_ptr<gth::models::WeightSource> vggt_source;
  std::unique_ptr<gth::models::VggtModel> vggt;
  if (!o.vggt_weights.empty()) {
    vggt_source = gth::models::OpenSafetensorsSource(o.vggt_weights);
    gth::models::VggtConfig vc = o.vggt_config.empty()
                                     ? gth::models::VggtConfig()
                                     : gth::models::VggtConfig::FromJsonFile(o.vggt_config);
    vc.enable_camera = vc.enable_depth = vc.enable_point = false;  // the encoder is all we need
    vggt = std::make_unique<gth::models::VggtModel>(gth::models::VggtModel::Load(vc, *vggt_source));
  }
  std::string table = "| scene (S) | frame similarity | Spearman ρ vs GT overlap |";
  for (int k : o.ks) table += " coverage K=" + std::to_string(k) + " (mean / min) |";
  table += "\n|---|---|---|";
  for (size_t i = 0; i < o.ks.size(); ++i) table += "---|";
  table += "\n";
  std::string notes;
  for (const std::string& dir : o.scenes) {
    gth::Timer timer;
    const std::string name = fs::path(dir).filename().empty()
                                 ? fs::path(dir).parent_path().filename().string()
                                 : fs::path(dir).filename().string();
    const SceneSpec spec = ReadSceneSpec(config, name, o.scenes_config);
    const Scene scene = LoadScene(dir, spec);
    const int n = static_cast<int>(scene.views.size());
    gth::study::HullOptions ho;
    ho.box = spec.box;
    ho.resolution = o.resolution;
    ho.offset_voxels = o.offset_voxels;
    ho.max_angle_deg = o.max_angle;
    const gth::study::Covisibility cov =
        gth::study::ComputeCovisibility(scene.views, scene.masks, ho);
    double iou_mean = 0, iou_min = 1, vis_mean = 0;
    for (int i = 0; i < n; ++i) {
      iou_mean += cov.silhouette_iou[i] / n;
      iou_min = std::min(iou_min, cov.silhouette_iou[i]);
      vis_mean += static_cast<double>(cov.visible[i]) / cov.surface_voxels / n;
    }
    double off_mean = 0;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) off_mean += cov.overlap(i, j) / (n * (n - 1) / 2);
    char buf[512];
    std::snprintf(
        buf, sizeof(buf),
        "- %s: %d views; hull %lld voxels (%.4g units), surface %lld; each view sees %.0f%% of the "
        "surface; "
        "hull-vs-mask IoU mean %.2f (min %.2f); pairwise GT overlap mean %.2f (min %.2f); %.1f s\n",
        name.c_str(), n, static_cast<long long>(cov.hull_voxels), cov.voxel_size,
        static_cast<long long>(cov.surface_voxels), 100 * vis_mean, iou_mean, iou_min, off_mean,
        (cov.overlap + 2 * Eigen::MatrixXd::Identity(n, n)).minCoeff(), timer.Seconds());
    notes += buf;
    std::fprintf(stderr, "%s", buf);

    // Candidate similarity matrices.
    std::vector<std::pair<std::string, Eigen::MatrixXd>> sims;
    for (gth::study::WeightFreeKind kind : gth::study::AllWeightFreeKinds())
      sims.push_back({gth::study::WeightFreeName(kind),
                      Cosine(gth::study::WeightFreeDescriptors(scene.images, kind))});
    if (megaloc) {
      const gth::Tensor x =
          gth::image::PreprocessMegaloc(scene.image_paths, gth::image::MegalocPreprocessOptions());
      sims.push_back({"MegaLoc", Cosine(gth::models::MegalocDescriptors(*megaloc, x))});
    }
    if (vggt) {
      const gth::image::VggtBatch batch =
          gth::image::PreprocessVggt(scene.image_paths, gth::image::VggtPreprocessOptions());
      sims.push_back({"VGGT DINO mean-pool", Cosine(gth::sfm::PooledDescriptors(
                                                 gth::models::RunDino(*vggt, batch.images)))});
    }
    Eigen::MatrixXf axes(n, 3);
    for (int i = 0; i < n; ++i)
      axes.row(i) =
          (scene.views[i].R.transpose() * Eigen::Vector3d::UnitZ()).cast<float>().transpose();
    sims.push_back({"*oracle: GT optical-axis cosine*", Cosine(axes)});

    auto coverage_cells = [&](const std::function<std::vector<int>(int)>& pick) {
      std::string s;
      for (int k : o.ks) {
        const gth::study::Coverage c = gth::study::AnchorCoverage(cov.overlap, pick(k));
        std::snprintf(buf, sizeof(buf), " %.3f / %.3f |", c.mean, c.min);
        s += buf;
      }
      return s;
    };
    const std::string scene_cell = name + " (" + std::to_string(n) + ")";
    table += "| " + scene_cell + " | *GT overlap itself (FPS on the truth)* | 1 |" +
             coverage_cells([&](int k) { return gth::study::FpsAnchors(cov.overlap, k); }) + "\n";
    for (const auto& entry : sims) {
      // Not a structured binding: C++17 does not let a lambda capture one (clang rejects it).
      const std::string& label = entry.first;
      const auto& sim = entry.second;
      std::snprintf(buf, sizeof(buf), "%.3f", gth::study::SpearmanUpper(sim, cov.overlap));
      const std::string rho = buf;
      const std::string cells =
          coverage_cells([&](int k) { return gth::study::FpsAnchors(sim, k); });
      table += "| " + scene_cell + " | " + label + " | " + rho + " |" + cells + "\n";
    }
    table +=
        "| " + scene_cell + " | *GT overlap, greedy max-coverage* | — |" +
        coverage_cells([&](int k) { return gth::study::GreedyCoverageAnchors(cov.overlap, k); }) +
        "\n";
    table += "| " + scene_cell + " | evenly spaced indices | — |" + coverage_cells([&](int k) {
               gth::hunt::FrameSelectionOptions eo;
               eo.strategy = gth::hunt::FrameStrategy::kEven;
               eo.top_k = k;
               return gth::hunt::SelectFrames(eo, Eigen::MatrixXf::Zero(n, n),
                                              gth::hunt::CandidateMask())[0];
             }) +
             "\n";
    table += "| " + scene_cell + " | random K frames (expectation) | — |";
    for (int k : o.ks) {
      const gth::study::Coverage c =
          gth::study::RandomCoverage(cov.overlap, k, o.random_samples, 12345);
      std::snprintf(buf, sizeof(buf), " %.3f / %.3f |", c.mean, c.min);
      table += buf;
    }
    table += "\n";
    if (!o.output_dir.empty()) {
      const fs::path out = fs::path(o.output_dir) / name;
      fs::create_directories(out);
      WriteMatrix(out / "gt_overlap.csv", cov.overlap);
      for (int i = 0; i < n; ++i) {
        cv::Mat m(scene.views[i].height, scene.views[i].width, CV_8U,
                  const_cast<uint8_t*>(scene.masks[i].data()));
        cv::imwrite((out / ("mask_" + std::to_string(i) + ".png")).string(), m * 255);
      }
      int idx = 0;
      for (const auto& [label, sim] : sims)
        WriteMatrix(out / ("similarity_" + std::to_string(idx++) + ".csv"), sim);
    }
  }
  std::printf("%s\n%s", table.c_str(), notes.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  constexpr const char* kProgram = "gth-descriptor-study";
  try {
    CLI::App app{
        "gth-descriptor-study: frame descriptors vs ground-truth co-visibility on real scenes",
        kProgram};
    Options o;
    int threads = 0;
    // Missing files and folders are errors about files (exit status 1, below), not about the
    // command line: no CLI::ExistingFile.
    app.add_option("--scene", o.scenes, "Scene folder (images/, gt/); repeatable")->required();
    app.add_option("--scenes-config", o.scenes_config,
                   "Per-scene box and mask rule (tests/data/descriptor_study/scenes.json)")
        ->required();
    app.add_option("--k", o.ks, "Anchor counts K")
        ->delimiter(',')
        ->check(gth::tools::kPositiveInteger);
    app.add_option("--resolution", o.resolution, "Voxels along the scene box's longest side")
        ->check(gth::tools::IntegerCheck([](long long n) { return n > 1; }, "at least 2", ">= 2"));
    app.add_option("--offset-voxels", o.offset_voxels,
                   "Ray-casting start offset along the normal, in voxel sizes");
    app.add_option(
        "--max-angle", o.max_angle,
        "Largest angle (deg) between a surface normal and the view direction that counts as seen");
    app.add_option("--random-samples", o.random_samples, "Draws for the random-anchor expectation")
        ->check(gth::tools::kPositiveInteger);
    app.add_option("--megaloc-weights", o.megaloc_weights,
                   "MegaLoc model.safetensors (adds a MegaLoc row)");
    app.add_option("--megaloc-config", o.megaloc_config,
                   "MegaLoc config JSON (default: the released model)");
    app.add_option("--vggt-weights", o.vggt_weights,
                   "VGGT weights (adds the DINO mean-pool fallback row)");
    app.add_option("--vggt-config", o.vggt_config, "VGGT config JSON (default: VGGT-1B)");
    app.add_option("--output-dir", o.output_dir,
                   "Write the GT overlap and similarity matrices (CSV) here");
    app.add_option("--threads", threads, "Worker threads (0 = all CPUs)")
        ->check(gth::tools::kNonNegativeInteger);
    if (const int rc = gth::tools::ParseCommandLine(app, argc, argv, kProgram); rc >= 0) return rc;
    // Every input before the first scene's work (minutes).
    std::error_code ec;
    for (const std::string& dir : o.scenes)
      GTH_USER_CHECK(fs::is_directory(dir, ec)) << dir << ": scene folder not found";
    for (const std::string* f :
         {&o.scenes_config, &o.megaloc_weights, &o.megaloc_config, &o.vggt_weights, &o.vggt_config})
      GTH_USER_CHECK(f->empty() || fs::is_regular_file(*f, ec)) << *f << ": file not found";
    gth::SetNumThreads(threads);
    return Run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", kProgram, e.what());
    return 1;
  }
}
