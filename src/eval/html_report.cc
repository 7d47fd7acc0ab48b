// report.html of gth-compare: the summary tables and inline SVG plots (no external assets):
// camera trajectories from above after the alignment, per-frame rotation and position errors,
// and the stage timings as bars.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "eval/compare.h"

namespace gth::eval {

namespace {

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string F(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

const char* ColorOf(const std::string& method) {
  if (method == "COLMAP") return "#1f77b4";
  if (method == "gth-sfm") return "#d62728";
  return "#2ca02c";
}

// "Nice" tick step for a range (1, 2 or 5 times a power of ten).
double TickStep(double range, int target) {
  if (!(range > 0)) return 1;
  const double raw = range / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10 * p;
}

// A plotting area mapping data (x, y) into an SVG of width x height with margins.
struct Frame {
  double w = 520, h = 300, left = 60, right = 15, top = 15, bottom = 45;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  double X(double x) const { return left + (x - x0) / (x1 - x0) * (w - left - right); }
  double Y(double y) const { return h - bottom - (y - y0) / (y1 - y0) * (h - top - bottom); }
};

void AxesSvg(std::ostringstream& s,
             const Frame& f,
             const std::string& xlabel,
             const std::string& ylabel,
             bool x_ticks = true) {
  s << "<rect x='" << f.left << "' y='" << f.top << "' width='" << f.w - f.left - f.right
    << "' height='" << f.h - f.top - f.bottom << "' fill='none' stroke='#888'/>\n";
  const double ys = TickStep(f.y1 - f.y0, 5);
  for (double y = std::ceil(f.y0 / ys) * ys; y <= f.y1 + 1e-12 * ys; y += ys) {
    s << "<line x1='" << f.left << "' x2='" << f.w - f.right << "' y1='" << f.Y(y) << "' y2='"
      << f.Y(y) << "' stroke='#eee'/><text x='" << f.left - 4 << "' y='" << f.Y(y) + 4
      << "' text-anchor='end' font-size='11'>" << F(y, "%.3g") << "</text>\n";
  }
  if (x_ticks) {
    const double xs = TickStep(f.x1 - f.x0, 6);
    for (double x = std::ceil(f.x0 / xs) * xs; x <= f.x1 + 1e-12 * xs; x += xs) {
      s << "<line y1='" << f.top << "' y2='" << f.h - f.bottom << "' x1='" << f.X(x) << "' x2='"
        << f.X(x) << "' stroke='#eee'/><text x='" << f.X(x) << "' y='" << f.h - f.bottom + 14
        << "' text-anchor='middle' font-size='11'>" << F(x, "%.3g") << "</text>\n";
    }
  }
  s << "<text x='" << (f.left + f.w - f.right) / 2 << "' y='" << f.h - 6
    << "' text-anchor='middle' font-size='12'>" << Esc(xlabel) << "</text>\n";
  s << "<text transform='translate(14," << (f.top + f.h - f.bottom) / 2
    << ") rotate(-90)' text-anchor='middle' font-size='12'>" << Esc(ylabel) << "</text>\n";
}

struct Series {
  std::string method;
  const ModelComparison* comparison;
  const colmap::Reconstruction* model;
};

// The projection of points onto the reference centres' plane of largest spread (PCA), centred
// on their mean.
struct TopView {
  Eigen::Vector3d mean, u, v;
  Eigen::Vector2d operator()(const Eigen::Vector3d& c) const {
    return Eigen::Vector2d((c - mean).dot(u), (c - mean).dot(v));
  }
};

TopView TopViewOf(const std::vector<NamedPose>& reference) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : reference) mean += p.world_from_cam.translation();
  mean /= static_cast<double>(reference.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : reference) {
    Eigen::Vector3d d = p.world_from_cam.translation() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  return {mean, eig.eigenvectors().col(2), eig.eigenvectors().col(1)};
}

// A 520 x 520 frame around all the points with equal aspect: one scale for both axes, the
// smaller range centred, 10% margin.
Frame EqualAspectFrame(const std::vector<Eigen::Vector2d>& all) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& p : all) {
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y());
    y1 = std::max(y1, p.y());
  }
  double span = std::max(x1 - x0, y1 - y0);
  if (!(span > 0)) span = 1;
  span *= 1.1;
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  Frame f;
  f.w = 520;
  f.h = 520;
  f.x0 = cx - span / 2;
  f.x1 = cx + span / 2;
  f.y0 = cy - span / 2;
  f.y1 = cy + span / 2;
  return f;
}

// The trajectory plot's legend: the reference, then each method.
void TrajectoryLegendSvg(std::ostringstream& s,
                         const Frame& f,
                         const std::vector<Series>& series,
                         const std::string& reference_label) {
  double ly = f.top + 16;
  s << "<circle cx='" << f.left + 14 << "' cy='" << ly - 4
    << "' r='5' fill='none' stroke='#222'/><text x='" << f.left + 24 << "' y='" << ly
    << "' font-size='12'>" << Esc(reference_label) << "</text>\n";
  for (const Series& se : series) {
    ly += 16;
    s << "<circle cx='" << f.left + 14 << "' cy='" << ly - 4 << "' r='3' fill='"
      << ColorOf(se.method) << "'/><text x='" << f.left + 24 << "' y='" << ly << "' font-size='12'>"
      << Esc(se.method) << " (aligned)</text>\n";
  }
}

// Reference centres and each method's aligned centres, projected on the reference's plane of
// largest spread (PCA): a view "from above" for rings and most walks.
std::string TrajectorySvg(const std::vector<NamedPose>& reference,
                          const std::vector<Series>& series,
                          const std::string& reference_label) {
  if (reference.size() < 2) return "";
  const TopView project = TopViewOf(reference);
  std::map<std::string, Eigen::Vector2d> ref2d;
  std::vector<Eigen::Vector2d> all;
  for (const auto& p : reference) {
    ref2d[p.name] = project(p.world_from_cam.translation());
    all.push_back(ref2d[p.name]);
  }
  struct Est {
    std::string method, name;
    Eigen::Vector2d xy;
  };
  std::vector<Est> est;
  for (const Series& s : series) {
    if (!s.comparison->trajectory.valid) continue;
    for (const NamedPose& p : PosesFromReconstruction(*s.model)) {
      if (!ref2d.count(p.name)) continue;
      Eigen::Vector2d xy = project(s.comparison->trajectory.gt_from_pred *
                                   Eigen::Vector3d(p.world_from_cam.translation()));
      est.push_back({s.method, p.name, xy});
      all.push_back(xy);
    }
  }
  const Frame f = EqualAspectFrame(all);
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << f.w << "' height='" << f.h
    << "' font-family='sans-serif'>\n";
  AxesSvg(s, f, "principal axis 1 (" + reference_label + " units)", "principal axis 2");
  // Reference path (in order) and cameras.
  s << "<polyline fill='none' stroke='#bbb' stroke-dasharray='4 3' points='";
  for (const auto& p : reference)
    s << f.X(ref2d[p.name].x()) << "," << f.Y(ref2d[p.name].y()) << " ";
  s << "'/>\n";
  for (const Est& e : est) {
    const Eigen::Vector2d& r = ref2d[e.name];
    s << "<line x1='" << f.X(r.x()) << "' y1='" << f.Y(r.y()) << "' x2='" << f.X(e.xy.x())
      << "' y2='" << f.Y(e.xy.y()) << "' stroke='" << ColorOf(e.method) << "' stroke-width='1'/>\n";
  }
  for (const auto& p : reference) {
    const Eigen::Vector2d& r = ref2d[p.name];
    s << "<circle cx='" << f.X(r.x()) << "' cy='" << f.Y(r.y())
      << "' r='5' fill='none' stroke='#222'><title>" << Esc(p.name) << " (" << Esc(reference_label)
      << ")</title></circle>\n";
  }
  for (const Est& e : est) {
    s << "<circle cx='" << f.X(e.xy.x()) << "' cy='" << f.Y(e.xy.y()) << "' r='3' fill='"
      << ColorOf(e.method) << "'><title>" << Esc(e.name) << " (" << Esc(e.method)
      << ")</title></circle>\n";
  }
  TrajectoryLegendSvg(s, f, series, reference_label);
  s << "</svg>\n";
  return s.str();
}

// Grouped bars per reference frame; unregistered frames marked with a cross.
std::string PerFrameSvg(const std::vector<std::string>& names,
                        const std::vector<Series>& series,
                        bool rotation,
                        const std::string& ylabel) {
  if (names.empty() || series.empty()) return "";
  std::vector<std::map<std::string, double>> values(series.size());
  double vmax = 0;
  for (size_t k = 0; k < series.size(); ++k) {
    const ModelComparison& c = *series[k].comparison;
    if (!c.trajectory.valid) continue;
    for (size_t i = 0; i < c.registered_names.size(); ++i) {
      double v = rotation ? c.trajectory.rotation_errors_deg[i] : c.trajectory.position_errors[i];
      values[k][c.registered_names[i]] = v;
      if (std::isfinite(v)) vmax = std::max(vmax, v);
    }
  }
  if (!(vmax > 0)) vmax = 1;
  Frame f;
  f.w = std::max(520.0, 80.0 + 26.0 * names.size());
  f.h = 300;
  f.bottom = 90;
  f.x0 = 0;
  f.x1 = static_cast<double>(names.size());
  f.y0 = 0;
  f.y1 = vmax * 1.1;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << f.w << "' height='" << f.h
    << "' font-family='sans-serif'>\n";
  AxesSvg(s, f, "", ylabel, /*x_ticks=*/false);
  const double slot = (f.X(1) - f.X(0));
  const double bar = slot * 0.8 / series.size();
  for (size_t i = 0; i < names.size(); ++i) {
    for (size_t k = 0; k < series.size(); ++k) {
      const double x = f.X(static_cast<double>(i)) + slot * 0.1 + bar * k;
      auto it = values[k].find(names[i]);
      if (it == values[k].end()) {
        s << "<text x='" << x + bar / 2 << "' y='" << f.Y(0) - 3
          << "' text-anchor='middle' font-size='10' fill='" << ColorOf(series[k].method)
          << "'>&#215;<title>" << Esc(names[i]) << ": not registered by " << Esc(series[k].method)
          << "</title></text>\n";
        continue;
      }
      s << "<rect x='" << x << "' y='" << f.Y(it->second) << "' width='" << bar << "' height='"
        << f.Y(0) - f.Y(it->second) << "' fill='" << ColorOf(series[k].method) << "'><title>"
        << Esc(names[i]) << " " << Esc(series[k].method) << ": " << F(it->second)
        << "</title></rect>\n";
    }
    const double cx = f.X(i + 0.5);
    s << "<text transform='translate(" << cx + 3 << "," << f.Y(0) + 8
      << ") rotate(60)' font-size='10'>" << Esc(names[i]) << "</text>\n";
  }
  double lx = f.w - f.right - 110;
  for (size_t k = 0; k < series.size(); ++k) {
    s << "<rect x='" << lx << "' y='" << f.top + 8 + 16 * k << "' width='10' height='10' fill='"
      << ColorOf(series[k].method) << "'/><text x='" << lx + 14 << "' y='" << f.top + 17 + 16 * k
      << "' font-size='12'>" << Esc(series[k].method) << "</text>\n";
  }
  s << "</svg>\n";
  return s.str();
}

std::string TimingSvg(const std::vector<MethodResult>& methods) {
  struct Row {
    std::string method, label;
    double seconds;
    bool ok;
  };
  std::vector<Row> rows;
  for (const MethodResult& m : methods) {
    for (const StageTiming& st : m.stages) rows.push_back({m.method, st.stage, st.seconds, st.ok});
    if (m.method == "COLMAP" && m.stages.size() > 1)
      rows.push_back({m.method, "total", m.total_seconds, true});
  }
  if (rows.empty()) return "";
  double vmax = 0;
  for (const Row& r : rows) vmax = std::max(vmax, r.seconds);
  if (!(vmax > 0)) vmax = 1;
  const double left = 230, w = 720, row_h = 22;
  const double h = 30 + row_h * rows.size() + 20;
  const double scale = (w - left - 70) / vmax;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
    << "' font-family='sans-serif'>\n";
  for (size_t i = 0; i < rows.size(); ++i) {
    const double y = 20 + row_h * i;
    const Row& r = rows[i];
    s << "<text x='" << left - 6 << "' y='" << y + 14 << "' text-anchor='end' font-size='12'>"
      << Esc(r.method + ": " + r.label) << "</text>\n";
    s << "<rect x='" << left << "' y='" << y + 3 << "' width='" << std::max(1.0, r.seconds * scale)
      << "' height='" << row_h - 6 << "' fill='" << ColorOf(r.method) << "' fill-opacity='"
      << (r.label.rfind("total", 0) == 0 ? "1" : "0.6") << "'"
      << (r.ok ? "" : " stroke='black' stroke-dasharray='3 2'") << "/>\n";
    s << "<text x='" << left + std::max(1.0, r.seconds * scale) + 5 << "' y='" << y + 14
      << "' font-size='12'>" << F(r.seconds, "%.2f") << " s" << (r.ok ? "" : " (failed)")
      << "</text>\n";
  }
  s << "</svg>\n";
  return s.str();
}

void ComparisonTable(std::ostringstream& h,
                     const std::vector<std::pair<std::string, const ModelComparison*>>& rows) {
  h << "<table><tr><th>method</th><th>registered</th><th>ATE RMSE</th><th>position err<br>mean / "
       "median / max</th>"
       "<th>rotation err (deg)<br>mean / median / max</th><th>RPE-trans<br>RMSE</th>"
       "<th>RPE-rot (deg)<br>RMSE / mean</th><th>RRE / RTE mean (deg)<br>registered pairs</th>"
       "<th>AUC@30<br>registered / all pairs</th><th>RRA@5 / RTA@5<br>all pairs</th></tr>\n";
  for (const auto& [name, c] : rows) {
    const TrajectoryMetrics& t = c->trajectory;
    const RelativePoseMetrics& p = c->pairs;
    auto at = [](const auto& m, auto k) { return m.count(k) ? m.at(k) : NAN; };
    h << "<tr><td style='color:" << ColorOf(name) << "'><b>" << Esc(name) << "</b></td><td>"
      << c->num_registered << " / " << c->num_reference << "</td>";
    if (t.valid) {
      h << "<td>" << F(t.ate_rmse) << "</td><td>" << F(t.ate_mean) << " / " << F(t.ate_median)
        << " / " << F(t.ate_max) << "</td><td>" << F(t.rot_mean_deg, "%.3f") << " / "
        << F(t.rot_median_deg, "%.3f") << " / " << F(t.rot_max_deg, "%.3f") << "</td><td>"
        << F(t.rpe_trans_rmse) << "</td><td>" << F(t.rpe_rot_rmse_deg, "%.3f") << " / "
        << F(t.rpe_rot_mean_deg, "%.3f") << "</td>";
    } else {
      h << "<td colspan='5'>n/a: " << Esc(t.invalid_reason) << "</td>";
    }
    h << "<td>" << F(p.rre_mean_deg, "%.3f") << " / " << F(p.rte_mean_deg, "%.3f") << "</td><td>"
      << F(at(p.auc_registered, 30), "%.3f") << " / " << F(at(p.auc, 30), "%.3f") << "</td><td>"
      << F(at(p.rra, 5.0), "%.3f") << " / " << F(at(p.rta, 5.0), "%.3f") << "</td></tr>\n";
  }
  h << "</table>\n";
}

// The page's head and title, then each method's outcome in a list.
void HeadAndMethodsHtml(std::ostringstream& h, const CompareReport& r) {
  h << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>gth-compare: " << Esc(r.title)
    << "</title>\n<style>body{font-family:sans-serif;margin:24px;max-width:1200px}"
       "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:4px 8px;"
       "font-size:13px;text-align:right}th{background:#f4f4f4}td:first-child{text-align:left}"
       ".note{color:#555;font-size:13px}svg{margin:6px 0}</style></head><body>\n";
  h << "<h1>gth-compare: " << Esc(r.title) << "</h1>\n<p>" << r.num_images << " images in <code>"
    << Esc(r.image_dir) << "</code>";
  if (r.gt)
    h << "; ground truth <code>" << Esc(r.gt_model) << "</code> (" << r.num_gt_images << " images)";
  h << ".</p>\n<ul>\n";
  for (const MethodResult& m : r.methods) {
    h << "<li style='color:" << ColorOf(m.method) << "'><b>" << Esc(m.method)
      << "</b>: <span style='color:#000'>";
    if (m.succeeded) {
      h << m.model->images.size() << " images registered, " << m.model->points3D.size()
        << " points, " << F(m.total_seconds, "%.1f") << " s";
    } else {
      h << "no result";
    }
    if (!m.note.empty()) h << " (" << Esc(m.note) << ")";
    h << "</span></li>\n";
  }
  h << "</ul>\n";
}

// The figures of the series against a reference model: the camera centres from above
// (`alignment` says which alignment in the heading), then the rotation and position errors per
// image (positions in `units`).
void PoseFiguresHtml(std::ostringstream& h,
                     const colmap::Reconstruction& reference,
                     const std::vector<Series>& series,
                     const std::string& reference_label,
                     const std::string& alignment,
                     const std::string& units) {
  std::vector<NamedPose> ref = PosesFromReconstruction(reference);
  std::vector<std::string> names;
  for (const auto& p : ref) names.push_back(p.name);
  h << "<h3>Camera centres from above (" << alignment << ")</h3>\n"
    << TrajectorySvg(ref, series, reference_label);
  h << "<h3>Rotation error per image</h3>\n"
    << PerFrameSvg(names, series, true, "rotation error (deg)");
  h << "<h3>Position error per image</h3>\n"
    << PerFrameSvg(names, series, false, "position error (" + units + " units)");
}

// "Against the ground truth": the methods compared with it, where any was.
void GroundTruthHtml(std::ostringstream& h, const CompareReport& r) {
  std::vector<Series> gt_series;
  std::vector<std::pair<std::string, const ModelComparison*>> gt_rows;
  for (const MethodResult& m : r.methods) {
    if (m.vs_gt) {
      gt_series.push_back({m.method, &*m.vs_gt, &*m.model});
      gt_rows.emplace_back(m.method, &*m.vs_gt);
    }
  }
  if (gt_rows.empty()) return;
  h << "<h2>Against the ground truth</h2>\n<p class='note'>Images matched by name; metrics over "
       "the registered images after a Sim(3) Umeyama alignment of their camera centres onto the "
       "GT (GT units, degrees). RPE-rot: the paper protocol (evo) reports the RMSE; the mean "
       "follows it. AUC@30 \"all pairs\" counts a pair with an unregistered image as a failure."
       "</p>\n";
  ComparisonTable(h, gt_rows);
  for (const MethodResult& m : r.methods) {
    if (m.vs_gt && !m.vs_gt->unregistered.empty()) {
      h << "<p class='note'>" << Esc(m.method) << " did not register "
        << m.vs_gt->unregistered.size() << ": ";
      for (size_t i = 0; i < m.vs_gt->unregistered.size(); ++i)
        h << (i ? ", " : "") << Esc(m.vs_gt->unregistered[i]);
      h << ".</p>\n";
    }
  }
  PoseFiguresHtml(h, *r.gt, gt_series, "ground truth", "after alignment", "GT");
}

// "gth-sfm against COLMAP", where both ran; its figures only without a ground truth.
void GthVsColmapHtml(std::ostringstream& h, const CompareReport& r) {
  if (!r.gth_vs_colmap) return;
  const MethodResult* colmap = nullptr;
  const MethodResult* gth = nullptr;
  for (const MethodResult& m : r.methods) {
    if (m.method == "COLMAP") colmap = &m;
    if (m.method == "gth-sfm") gth = &m;
  }
  h << "<h2>gth-sfm against COLMAP</h2>\n<p class='note'>COLMAP's model as the reference "
       "(COLMAP's arbitrary units).</p>\n";
  ComparisonTable(h, {{"gth-sfm", &*r.gth_vs_colmap}});
  if (r.points_gth_vs_colmap) {
    h << "<p>Points after the camera alignment: accuracy "
      << F(r.points_gth_vs_colmap->accuracy_mean) << ", completeness "
      << F(r.points_gth_vs_colmap->completeness_mean) << ", normal consistency "
      << F(r.points_gth_vs_colmap->nc_mean, "%.3f") << ".</p>\n";
  }
  if (!r.gt && colmap && gth) {
    std::vector<Series> s = {{"gth-sfm", &*r.gth_vs_colmap, &*gth->model}};
    PoseFiguresHtml(h, *colmap->model, s, "COLMAP", "gth-sfm aligned to COLMAP", "COLMAP");
  }
}

// "Stage timings": the bars, the table, and each method's commands.
void TimingsHtml(std::ostringstream& h, const CompareReport& r) {
  h << "<h2>Stage timings</h2>\n" << TimingSvg(r.methods);
  h << "<table><tr><th>method</th><th>stage</th><th>seconds</th><th>max RSS (MiB)</th></tr>\n";
  for (const MethodResult& m : r.methods) {
    for (const StageTiming& s : m.stages) {
      h << "<tr><td>" << Esc(m.method) << "</td><td>" << Esc(s.stage) << (s.ok ? "" : " (failed)")
        << "</td><td>" << F(s.seconds, "%.2f") << "</td><td>"
        << (s.max_rss_bytes > 0 ? F(s.max_rss_bytes / 1048576.0, "%.0f") : "") << "</td></tr>\n";
    }
  }
  h << "</table>\n";
  for (const MethodResult& m : r.methods) {
    if (m.commands.empty()) continue;
    h << "<details><summary>" << Esc(m.method) << " commands</summary><pre>";
    for (const std::string& c : m.commands) h << Esc(c) << "\n";
    h << "</pre></details>\n";
  }
}

}  // namespace

std::string FormatHtml(const CompareReport& r) {
  std::ostringstream h;
  HeadAndMethodsHtml(h, r);
  GroundTruthHtml(h, r);
  GthVsColmapHtml(h, r);
  TimingsHtml(h, r);
  for (const std::string& n : r.notes) h << "<p class='note'>" << Esc(n) << "</p>\n";
  h << "</body></html>\n";
  return h.str();
}

}  // namespace gth::eval
