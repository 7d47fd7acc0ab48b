#include "eval/compare.h"

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/timer.h"
#include "eval/process.h"
#include "eval/report_json.h"

namespace fs = std::filesystem;

namespace gth::eval {

void CompareOptions::Check() const {
  GTH_USER_CHECK(!image_dir.empty()) << "image folder: not given";
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(image_dir, ec)) << image_dir << ": image folder not found";
  GTH_USER_CHECK(!output_dir.empty()) << "-o/--output: not given";
  GTH_USER_CHECK(matcher == "exhaustive" || matcher == "sequential")
      << "--matcher: expected exhaustive or sequential (got '" << matcher << "')";
  GTH_USER_CHECK(!camera_model.empty()) << "--camera-model: empty";
  GTH_USER_CHECK(num_threads == -1 || num_threads >= 1)
      << "--threads: must be -1 or >= 1 (got " << num_threads << ")";
  GTH_USER_CHECK(stage_timeout_s >= 0) << "--stage-timeout: must be >= 0";
  GTH_USER_CHECK(gt_model.empty() || fs::is_directory(gt_model, ec))
      << gt_model << ": ground-truth model folder not found";
  GTH_USER_CHECK(weights.empty() || fs::is_regular_file(weights, ec))
      << weights << ": weights file not found";
  GTH_USER_CHECK(config.empty() || fs::is_regular_file(config, ec))
      << config << ": config file not found";
  GTH_USER_CHECK(run_colmap || run_gth_sfm) << "nothing to run (both COLMAP and gth-sfm skipped)";
}

std::vector<std::string> ListImages(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
        ext == ".bmp") {
      out.push_back(entry.path().filename().string());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

std::string Join(const std::vector<std::string>& argv) {
  std::string s;
  for (const std::string& a : argv) {
    if (!s.empty()) s += ' ';
    const bool quote = a.find_first_of(" \t'\"") != std::string::npos || a.empty();
    s += quote ? "'" + a + "'" : a;
  }
  return s;
}

// The log line that best explains a failure: the last line with the most specific marker
// found (COLMAP's mapper says "No good initial image pair found." before its generic
// "ERROR: failed to create sparse model").
std::string ReasonFromLog(const std::string& log_path) {
  const std::vector<std::string> keys = {
      "No good initial image pair", "Check failed", "what():", "ERROR", "Error", "error:"};
  std::ifstream in(log_path);
  std::string line, found;
  size_t found_rank = keys.size();
  while (std::getline(in, line)) {
    for (size_t k = 0; k < keys.size() && k <= found_rank; ++k) {
      if (line.find(keys[k]) != std::string::npos) {
        found = line;
        found_rank = k;
        break;
      }
    }
  }
  const size_t b = found.find_first_not_of(" \t=>");
  found = b == std::string::npos ? std::string() : found.substr(b);
  while (!found.empty() && (found.back() == '\r' || found.back() == ' ')) found.pop_back();
  return found;
}

struct Workspace {
  fs::path path;
  std::unique_ptr<TempDirectory> temp;
};

Workspace MakeWorkspace(const CompareOptions& options) {
  Workspace ws;
  if (!options.workspace.empty()) {
    ws.path = options.workspace;
    std::error_code ec;
    fs::create_directories(ws.path, ec);
    GTH_USER_CHECK(!ec) << options.workspace << ": cannot create the workspace (" << ec.message()
                        << ")";
  } else if (options.keep_workspace) {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/gth-compare-XXXXXX";
    std::vector<char> buf(templ.begin(), templ.end());
    buf.push_back('\0');
    GTH_USER_CHECK(::mkdtemp(buf.data()) != nullptr) << templ << ": cannot create the workspace";
    ws.path = buf.data();
  } else {
    ws.temp = std::make_unique<TempDirectory>("gth-compare");
    ws.path = ws.temp->path();
  }
  return ws;
}

MethodResult RunColmap(const CompareOptions& o, const fs::path& ws) {
  MethodResult m;
  m.method = "COLMAP";
  const std::string colmap = FindExecutable(o.colmap);
  if (colmap.empty()) {
    m.note = "COLMAP not run: '" + o.colmap + "' not found";
    return m;
  }
  const fs::path dir = ws / "colmap";
  fs::create_directories(dir / "sparse");
  const std::string db = (dir / "database.db").string();
  const std::string threads = std::to_string(o.num_threads);
  const std::string images = fs::absolute(o.image_dir).string();
  struct Stage {
    std::string name;
    std::vector<std::string> argv;
  };
  std::vector<Stage> stages = {
      {"feature_extractor",
       {colmap, "feature_extractor", "--database_path", db, "--image_path", images,
        "--ImageReader.single_camera", o.single_camera ? "1" : "0", "--ImageReader.camera_model",
        o.camera_model, "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", threads}},
      {o.matcher + "_matcher",
       {colmap, o.matcher + "_matcher", "--database_path", db, "--SiftMatching.use_gpu", "0",
        "--SiftMatching.num_threads", threads}},
      {"mapper",
       {colmap, "mapper", "--database_path", db, "--image_path", images, "--output_path",
        (dir / "sparse").string(), "--Mapper.num_threads", threads}}};
  m.attempted = true;
  Timer total;
  for (const Stage& s : stages) {
    ProcessOptions po;
    po.log_path = (dir / (s.name + ".log")).string();
    po.stage_label = "colmap " + s.name;
    po.timeout_s = o.stage_timeout_s;
    m.commands.push_back(Join(s.argv));
    ProcessResult r = RunProcess(s.argv, po);
    m.stages.push_back({s.name, r.seconds, r.max_rss_bytes, r.ok()});
    // COLMAP 3.8's mapper exits with 1 when it builds no model: that is a result, read below.
    if (!r.ok() && !(s.name == "mapper" && r.started && r.signal == 0)) {
      std::string reason = ReasonFromLog(po.log_path);
      m.note = "COLMAP " + s.name + " failed (" + r.Describe() + ")" +
               (reason.empty() ? "" : ": " + reason);
      m.total_seconds = total.Seconds();
      return m;
    }
  }
  m.total_seconds = total.Seconds();
  // Models: sparse/<k>/ holding a model; the largest is used.
  std::error_code ec;
  size_t best = 0;
  for (const auto& entry : fs::directory_iterator(dir / "sparse", ec)) {
    if (!entry.is_directory() || !colmap::DetectModelFormat(entry.path().string())) continue;
    ++m.num_models;
    colmap::Reconstruction rec = colmap::ReadReconstruction(entry.path().string());
    if (!m.model || rec.images.size() > best) {
      best = rec.images.size();
      m.model = std::move(rec);
    }
  }
  if (!m.model) {
    std::string reason = ReasonFromLog((dir / "mapper.log").string());
    const StageTiming& mapper = m.stages.back();
    m.note = "COLMAP produced no model (mapper" +
             std::string(mapper.ok ? "" : " exited with an error") +
             (reason.empty() ? std::string() : ": " + reason) + ")";
    return m;
  }
  m.succeeded = true;
  if (m.num_models > 1) {
    m.note =
        "the mapper made " + std::to_string(m.num_models) + " models; the largest is evaluated";
  }
  return m;
}

// In the file's order (ordered_json), nested objects as "outer.inner".
void FlattenTimings(const nlohmann::ordered_json& j,
                    const std::string& prefix,
                    std::vector<StageTiming>* out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_number())
      out->push_back({key, it->get<double>(), 0, true});
    else if (it->is_object())
      FlattenTimings(*it, key, out);
  }
}

MethodResult RunGthSfm(const CompareOptions& o, const fs::path& ws) {
  MethodResult m;
  m.method = "gth-sfm";
  std::string exe;
  if (!o.gth_sfm.empty()) {
    exe = FindExecutable(o.gth_sfm);
    if (exe.empty()) {
      m.note = "gth-sfm not run: '" + o.gth_sfm + "' not found";
      return m;
    }
  } else {
    const std::string self = SelfDirectory();
    if (!self.empty()) exe = FindExecutable(self + "/gth-sfm");
    if (exe.empty()) exe = FindExecutable("gth-sfm");
    if (exe.empty()) {
      m.note = "gth-sfm not run: no gth-sfm next to this program or on PATH";
      return m;
    }
  }
  if (o.weights.empty()) {
    m.note = "gth-sfm not run: no --weights given";
    return m;
  }
  const fs::path out = ws / "gth_sfm";
  std::vector<std::string> argv = {
      exe, fs::absolute(o.image_dir).string(), "-o", out.string(), "--weights", o.weights};
  if (!o.config.empty()) {
    argv.push_back("--config");
    argv.push_back(o.config);
  }
  argv.push_back("--overwrite");
  argv.push_back("--quiet");
  m.attempted = true;
  m.commands.push_back(Join(argv));
  ProcessOptions po;
  po.log_path = (ws / "gth_sfm.log").string();
  po.stage_label = "gth-sfm";
  po.timeout_s = o.stage_timeout_s;
  ProcessResult r = RunProcess(argv, po);
  m.total_seconds = r.seconds;
  if (!r.ok()) {
    std::string reason = ReasonFromLog(po.log_path);
    m.stages.push_back({"total", r.seconds, r.max_rss_bytes, false});
    m.note = "gth-sfm failed (" + r.Describe() + ")" + (reason.empty() ? "" : ": " + reason);
    return m;
  }
  std::error_code ec;
  const fs::path report = out / "report.json";
  if (fs::is_regular_file(report, ec)) {
    try {
      nlohmann::ordered_json j = nlohmann::ordered_json::parse(ReadTextFile(report.string()));
      if (j.contains("timings") && j["timings"].is_object())
        FlattenTimings(j["timings"], "", &m.stages);
    } catch (const std::exception& e) {
      m.note = report.string() + ": unreadable (" + e.what() + ")";
    }
  }
  for (StageTiming& s : m.stages) s.max_rss_bytes = 0;
  m.stages.push_back({"total (wall)", r.seconds, r.max_rss_bytes, true});
  const fs::path model = out / "sparse" / "0";
  if (!colmap::DetectModelFormat(model.string())) {
    m.note = "gth-sfm wrote no model in " + model.string();
    return m;
  }
  m.model = colmap::ReadReconstruction(model.string());
  m.succeeded = true;
  return m;
}

std::string TitleFor(const CompareOptions& o) {
  if (!o.title.empty()) return o.title;
  fs::path p = fs::absolute(o.image_dir).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  if (p.filename() == "images" && p.has_parent_path()) return p.parent_path().filename().string();
  return p.filename().string();
}

void CopyIfExists(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  if (fs::is_regular_file(from, ec))
    fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
}

}  // namespace

void EvaluateReport(CompareReport* report) {
  const MethodResult* colmap = nullptr;
  const MethodResult* gth = nullptr;
  for (MethodResult& m : report->methods) {
    if (m.method == "COLMAP" && m.model) colmap = &m;
    if (m.method == "gth-sfm" && m.model) gth = &m;
    if (!m.model || !report->gt) continue;
    m.vs_gt = CompareTrajectories(PosesFromReconstruction(*report->gt),
                                  PosesFromReconstruction(*m.model), {}, "ground truth", m.method);
    const std::vector<Eigen::Vector3d> gt_points = PointsFromReconstruction(*report->gt);
    std::vector<Eigen::Vector3d> points = PointsFromReconstruction(*m.model);
    if (!gt_points.empty() && !points.empty() && m.vs_gt->trajectory.valid) {
      for (auto& p : points) p = m.vs_gt->trajectory.gt_from_pred * p;
      m.points_vs_gt = ComputePointCloudMetrics(points, gt_points);
    }
  }
  if (colmap && gth) {
    report->gth_vs_colmap =
        CompareTrajectories(PosesFromReconstruction(*colmap->model),
                            PosesFromReconstruction(*gth->model), {}, "COLMAP", "gth-sfm");
    std::vector<Eigen::Vector3d> ref = PointsFromReconstruction(*colmap->model);
    std::vector<Eigen::Vector3d> pts = PointsFromReconstruction(*gth->model);
    if (!ref.empty() && !pts.empty() && report->gth_vs_colmap->trajectory.valid) {
      for (auto& p : pts) p = report->gth_vs_colmap->trajectory.gt_from_pred * p;
      report->points_gth_vs_colmap = ComputePointCloudMetrics(pts, ref);
    }
  }
}

CompareReport RunCompare(const CompareOptions& options) {
  options.Check();
  // Claim the output first: a conflict is reported before minutes of work.
  StagedDirectory out(
      options.output_dir, options.overwrite,
      {options.image_dir, options.gt_model, options.weights, options.config, options.workspace});
  CompareReport report;
  report.title = TitleFor(options);
  report.image_dir = options.image_dir;
  report.gt_model = options.gt_model;
  report.num_images = static_cast<int>(ListImages(options.image_dir).size());
  GTH_USER_CHECK(report.num_images > 0) << options.image_dir << ": no image files";
  if (!options.gt_model.empty()) {
    report.gt = colmap::ReadReconstruction(options.gt_model);
    report.num_gt_images = static_cast<int>(report.gt->images.size());
  }
  Workspace ws = MakeWorkspace(options);
  GTH_LOG(kInfo) << "gth-compare: " << report.num_images << " images in " << options.image_dir
                 << ", workspace " << ws.path.string();

  if (options.run_colmap) {
    report.methods.push_back(RunColmap(options, ws.path));
  } else {
    MethodResult m;
    m.method = "COLMAP";
    m.note = "COLMAP skipped (--skip-colmap)";
    report.methods.push_back(m);
  }
  if (options.run_gth_sfm) {
    report.methods.push_back(RunGthSfm(options, ws.path));
  } else {
    MethodResult m;
    m.method = "gth-sfm";
    m.note = "gth-sfm skipped (--skip-gth-sfm)";
    report.methods.push_back(m);
  }
  for (const MethodResult& m : report.methods) {
    if (!m.note.empty()) {
      GTH_LOG(kInfo) << "note: " << m.note;
    }
  }
  EvaluateReport(&report);
  if (ws.temp == nullptr) report.notes.push_back("workspace kept: " + ws.path.string());

  const fs::path dir = out.path();
  for (const MethodResult& m : report.methods) {
    if (!m.model) continue;
    const fs::path mdir = dir / (m.method == "COLMAP" ? "colmap" : "gth_sfm");
    colmap::WriteReconstruction((mdir / "sparse").string(), *m.model, colmap::Format::kBinary);
  }
  if (options.run_colmap) {
    fs::create_directories(dir / "colmap");
    for (const char* log : {"feature_extractor.log", "exhaustive_matcher.log",
                            "sequential_matcher.log", "mapper.log"}) {
      CopyIfExists(ws.path / "colmap" / log, dir / "colmap" / log);
    }
  }
  if (fs::exists(ws.path / "gth_sfm.log")) {
    fs::create_directories(dir / "gth_sfm");
    CopyIfExists(ws.path / "gth_sfm.log", dir / "gth_sfm" / "gth_sfm.log");
    CopyIfExists(ws.path / "gth_sfm" / "report.json", dir / "gth_sfm" / "report.json");
  }
  WriteTextFileAtomic(
      (dir / "report.json").string(),
      ToJson(report).dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  WriteTextFileAtomic((dir / "report.md").string(), FormatMarkdown(report));
  WriteTextFileAtomic((dir / "report.html").string(), FormatHtml(report));
  out.Commit();
  return report;
}

// ---------------------------------------------------------------------------------------------
// JSON and Markdown

namespace {

nlohmann::json MethodJson(const MethodResult& m) {
  nlohmann::json stages = nlohmann::json::array();
  for (const StageTiming& s : m.stages) {
    stages.push_back({{"stage", s.stage},
                      {"seconds", Number(s.seconds)},
                      {"max_rss_mib", s.max_rss_bytes > 0 ? Number(s.max_rss_bytes / 1048576.0)
                                                          : nlohmann::json(nullptr)},
                      {"ok", s.ok}});
  }
  nlohmann::json j = {{"method", m.method},
                      {"attempted", m.attempted},
                      {"succeeded", m.succeeded},
                      {"note", m.note},
                      {"commands", m.commands},
                      {"stages", stages},
                      {"total_seconds", Number(m.total_seconds)}};
  if (m.method == "COLMAP") j["num_models"] = m.num_models;
  if (m.model) {
    double err = 0;
    int n = 0;
    for (const auto& [id, p] : m.model->points3D) {
      if (p.error >= 0) {
        err += p.error;
        ++n;
      }
    }
    j["model"] = {
        {"images", m.model->images.size()},
        {"cameras", m.model->cameras.size()},
        {"points3D", m.model->points3D.size()},
        {"mean_reprojection_error_px", n > 0 ? Number(err / n) : nlohmann::json(nullptr)}};
  }
  if (m.vs_gt) j["vs_gt"] = ToJson(*m.vs_gt);
  if (m.points_vs_gt) j["points_vs_gt"] = ToJson(*m.points_vs_gt);
  return j;
}

std::string Fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

}  // namespace

nlohmann::json ToJson(const CompareReport& r) {
  nlohmann::json methods = nlohmann::json::array();
  for (const MethodResult& m : r.methods) methods.push_back(MethodJson(m));
  nlohmann::json j = {
      {"title", r.title},
      {"image_dir", r.image_dir},
      {"num_images", r.num_images},
      {"gt_model", r.gt_model.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.gt_model)},
      {"num_gt_images", r.num_gt_images},
      {"methods", methods},
      {"notes", r.notes},
      {"conventions",
       {{"matching", "images matched by name; metrics over registered images"},
        {"alignment", "Umeyama Sim(3) of camera centres, prediction onto reference"},
        {"units", "reference (GT) units; angles in degrees"},
        {"rpe",
         "consecutive registered frames in name order; rpe_rot_rmse_deg is "
         "the paper protocol's (evo) RPE-rot, rpe_rot_mean_deg the mean"},
        {"auc",
         "AUC@30 over pairs, error max(RRE, RTE); 'all' counts pairs with an "
         "unregistered image as failures"}}}};
  if (r.gth_vs_colmap) j["gth_sfm_vs_colmap"] = ToJson(*r.gth_vs_colmap);
  if (r.points_gth_vs_colmap) j["points_gth_sfm_vs_colmap"] = ToJson(*r.points_gth_vs_colmap);
  return j;
}

namespace {

void ComparisonRows(std::ostringstream& md, const std::string& name, const ModelComparison& c) {
  const TrajectoryMetrics& t = c.trajectory;
  const RelativePoseMetrics& p = c.pairs;
  md << "| " << name << " | " << c.num_registered << "/" << c.num_reference << " | ";
  if (t.valid) {
    md << Fmt(t.ate_rmse) << " | " << Fmt(t.ate_mean) << " / " << Fmt(t.ate_median) << " / "
       << Fmt(t.ate_max) << " | " << Fmt(t.rot_mean_deg, "%.3f") << " / "
       << Fmt(t.rot_median_deg, "%.3f") << " / " << Fmt(t.rot_max_deg, "%.3f") << " | "
       << Fmt(t.rpe_trans_rmse) << " | " << Fmt(t.rpe_rot_rmse_deg, "%.3f") << " / "
       << Fmt(t.rpe_rot_mean_deg, "%.3f") << " | ";
  } else {
    md << "n/a (" << t.invalid_reason << ") | | | | | ";
  }
  md << Fmt(p.rre_mean_deg, "%.3f") << " / " << Fmt(p.rte_mean_deg, "%.3f") << " | "
     << Fmt(p.auc_registered.count(30) ? p.auc_registered.at(30) : NAN, "%.3f") << " / "
     << Fmt(p.auc.count(30) ? p.auc.at(30) : NAN, "%.3f") << " |\n";
}

const char* kComparisonHeader =
    "| method | registered | ATE RMSE | position err mean / median / max | rotation err mean / "
    "median / max (deg) | RPE-trans RMSE | RPE-rot RMSE / mean (deg) | RRE / RTE mean (deg) | "
    "AUC@30 registered / all pairs |\n|---|---|---|---|---|---|---|---|---|\n";

// "Against the ground truth", where any method was compared with it: the table, then what each
// method did not register, its focal length error and its points' errors.
void GroundTruthMarkdown(std::ostringstream& md, const CompareReport& r) {
  bool any_gt = false;
  for (const MethodResult& m : r.methods) any_gt |= m.vs_gt.has_value();
  if (!any_gt) return;
  md << "## Against the ground truth\n\nAfter a Sim(3) Umeyama alignment of the registered "
        "camera centres onto the GT; GT units, angles in degrees.\n\n"
     << kComparisonHeader;
  for (const MethodResult& m : r.methods) {
    if (m.vs_gt) ComparisonRows(md, m.method, *m.vs_gt);
  }
  md << "\n";
  for (const MethodResult& m : r.methods) {
    if (!m.vs_gt) continue;
    if (!m.vs_gt->unregistered.empty()) {
      md << "* " << m.method << " did not register " << m.vs_gt->unregistered.size() << ": ";
      for (size_t i = 0; i < m.vs_gt->unregistered.size(); ++i) {
        md << (i ? ", " : "") << m.vs_gt->unregistered[i];
      }
      md << " (metrics are over the registered images; the all-pairs AUC counts their pairs as "
            "failures).\n";
    }
    if (!m.vs_gt->focal_rel_errors.empty()) {
      md << "* " << m.method
         << " focal length vs GT: " << Fmt(100 * Mean(m.vs_gt->focal_rel_errors), "%+.2f")
         << " % (mean relative error).\n";
    }
    if (m.points_vs_gt) {
      md << "* " << m.method << " points vs GT points: accuracy "
         << Fmt(m.points_vs_gt->accuracy_mean) << ", completeness "
         << Fmt(m.points_vs_gt->completeness_mean) << ".\n";
    }
  }
  md << "\n";
}

}  // namespace

std::string FormatMarkdown(const CompareReport& r) {
  std::ostringstream md;
  md << "# gth-compare: " << r.title << "\n\n";
  md << "Images: " << r.num_images << " in `" << r.image_dir << "`";
  if (r.gt) md << "; ground truth: `" << r.gt_model << "` (" << r.num_gt_images << " images)";
  md << ".\n\n";
  for (const MethodResult& m : r.methods) {
    md << "* **" << m.method << "**: ";
    if (m.succeeded) {
      md << m.model->images.size() << " images registered, " << m.model->points3D.size()
         << " points, " << Fmt(m.total_seconds, "%.1f") << " s";
    } else {
      md << "no result";
    }
    if (!m.note.empty()) md << " (" << m.note << ")";
    md << "\n";
  }
  md << "\n";

  GroundTruthMarkdown(md, r);
  if (r.gth_vs_colmap) {
    md << "## gth-sfm against COLMAP\n\nCOLMAP's model as the reference (COLMAP units).\n\n"
       << kComparisonHeader;
    ComparisonRows(md, "gth-sfm", *r.gth_vs_colmap);
    if (r.points_gth_vs_colmap) {
      md << "\nPoints (after the camera alignment): accuracy "
         << Fmt(r.points_gth_vs_colmap->accuracy_mean) << ", completeness "
         << Fmt(r.points_gth_vs_colmap->completeness_mean) << ", normal consistency "
         << Fmt(r.points_gth_vs_colmap->nc_mean, "%.3f") << ".\n";
    }
    md << "\n";
  }
  md << "## Timings\n\n| method | stage | seconds | max RSS (MiB) |\n|---|---|---|---|\n";
  for (const MethodResult& m : r.methods) {
    for (const StageTiming& s : m.stages) {
      md << "| " << m.method << " | " << s.stage << (s.ok ? "" : " (failed)") << " | "
         << Fmt(s.seconds, "%.2f") << " | "
         << (s.max_rss_bytes > 0 ? Fmt(s.max_rss_bytes / 1048576.0, "%.0f") : "") << " |\n";
    }
    if (!m.stages.empty() && m.method == "COLMAP") {
      md << "| COLMAP | **total** | **" << Fmt(m.total_seconds, "%.2f") << "** | |\n";
    }
  }
  md << "\nRPE-rot: the paper protocol (evo, docs/evaluation.md §2) reports the RMSE of the "
        "angle; the mean is given after it. RPE is over consecutive registered images in name "
        "order. AUC@30: pair error max(RRE, RTE) in 1-degree bins; \"all pairs\" counts a pair "
        "with an unregistered image as a failure.\n";
  for (const std::string& n : r.notes) md << "\n" << n << "\n";
  return md.str();
}

}  // namespace gth::eval
