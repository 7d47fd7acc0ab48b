#include "sfm/report.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <sstream>

#include "core/svg.h"
#include "sfm/viewer.h"

namespace gth::sfm {

Eigen::MatrixX2d TopViewCoordinates(const std::vector<Eigen::Vector3d>& points,
                                    const std::vector<Eigen::Vector3d>& basis_points) {
  Eigen::MatrixX2d out(points.size(), 2);
  if (basis_points.empty()) return out.setZero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : basis_points) mean += p / static_cast<double>(basis_points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : basis_points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  // Largest two eigenvectors span the plane of motion; the smallest is "up".
  const Eigen::Vector3d a = es.eigenvectors().col(2), b = es.eigenvectors().col(1);
  for (size_t i = 0; i < points.size(); ++i) {
    out(i, 0) = (points[i] - mean).dot(a);
    out(i, 1) = (points[i] - mean).dot(b);
  }
  return out;
}

namespace {

std::string Table(const nlohmann::json& obj) {
  std::ostringstream s;
  s << "<table>";
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    s << "<tr><th>" << svg::Escape(it.key()) << "</th><td>";
    if (it.value().is_string())
      s << svg::Escape(it.value().get<std::string>());
    else
      s << svg::Escape(it.value().dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
    s << "</td></tr>";
  }
  s << "</table>";
  return s.str();
}

// The page's head: its title and style sheet.
constexpr const char* kReportHead =
    "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>gth-sfm report</title><style>"
    "body{font-family:sans-serif;margin:24px;color:#222;max-width:1400px}"
    "h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}"
    "table{border-collapse:collapse;font-size:13px}th,td{border:1px solid #ddd;padding:3px "
    "8px;text-align:left;vertical-align:top}"
    "th{background:#f4f4f4}.row{display:flex;flex-wrap:wrap;gap:16px}.note{color:#666;font-size:"
    "12px}"
    "#gth-view{width:100%;height:560px;border:1px solid #ccc;display:block;cursor:grab}"
    "body.view-only>:not(#view3d){display:none}body.view-only "
    "#view3d{position:fixed;inset:0;background:#fff;padding:4px}"
    "body.view-only #gth-view{height:calc(100vh - 34px)}"
    "</style></head><body>";

// The camera path from above, frames labelled by number, anchors in red; `xy` are the centres'
// top-view coordinates in image order.
std::string CameraPositionsSvg(const Eigen::MatrixX2d& xy,
                               const std::vector<std::string>& labels,
                               const std::vector<bool>& is_anchor,
                               const svg::PlotOptions& po) {
  svg::Series path = svg::Series::Styled("camera path", "#999999", true, false);
  svg::Series cams = svg::Series::Styled("cameras", "#1f77b4", false, true);
  svg::Series anchors = svg::Series::Styled("anchor frames", "#d62728", false, true, 5);
  for (int i = 0; i < xy.rows(); ++i) {
    path.x.push_back(xy(i, 0));
    path.y.push_back(xy(i, 1));
    svg::Series& target = is_anchor[i] ? anchors : cams;
    target.x.push_back(xy(i, 0));
    target.y.push_back(xy(i, 1));
    target.point_labels.push_back(labels[i]);
  }
  return svg::LinePlot({path, cams, anchors}, po);
}

// Points from above in the cameras' frame (basis from the `centres`), coloured, about 4000 of
// them, with the cameras (`xy`) as red dots.
std::string PointsFromAboveSvg(const colmap::Reconstruction& rec,
                               const std::vector<Eigen::Vector3d>& centres,
                               const Eigen::MatrixX2d& xy,
                               svg::PlotOptions po) {
  std::vector<Eigen::Vector3d> pts;
  std::vector<std::string> colours;
  const size_t step = std::max<size_t>(1, rec.points3D.size() / 4000);
  size_t k = 0;
  for (const auto& [id, p] : rec.points3D) {
    if (k++ % step) continue;
    pts.push_back(p.xyz);
    char buf[8];
    std::snprintf(buf, sizeof(buf), "#%02x%02x%02x", p.color[0], p.color[1], p.color[2]);
    colours.push_back(buf);
  }
  const Eigen::MatrixX2d pxy = TopViewCoordinates(pts, centres);
  std::vector<svg::Series> series;
  // Group points by colour into a few series for a compact SVG.
  std::map<std::string, size_t> by_colour;
  for (int i = 0; i < pxy.rows(); ++i) {
    auto [it, inserted] = by_colour.emplace(colours[i], series.size());
    if (inserted) series.push_back(svg::Series::Styled("", colours[i], false, true, 1.2));
    series[it->second].x.push_back(pxy(i, 0));
    series[it->second].y.push_back(pxy(i, 1));
  }
  svg::Series cam_dots = svg::Series::Styled("cameras", "#d62728", false, true, 3);
  for (int i = 0; i < xy.rows(); ++i)
    cam_dots.x.push_back(xy(i, 0)), cam_dots.y.push_back(xy(i, 1));
  series.push_back(cam_dots);
  po.title =
      "3D points from above (" + std::to_string(rec.points3D.size()) + " points, subsampled)";
  return svg::LinePlot(series, po);
}

// The "Cameras and points" plots: camera positions and points, both from above.
std::string TopViewPlots(const colmap::Reconstruction& rec, const std::vector<int>& anchors) {
  std::vector<Eigen::Vector3d> centres;
  std::vector<std::string> labels;
  std::vector<bool> is_anchor;
  for (const auto& [id, img] : rec.images) {
    centres.push_back(img.ProjectionCenter());
    labels.push_back(std::to_string(id - 1));
    is_anchor.push_back(std::find(anchors.begin(), anchors.end(), static_cast<int>(id) - 1) !=
                        anchors.end());
  }
  const Eigen::MatrixX2d xy = TopViewCoordinates(centres, centres);
  svg::PlotOptions po;
  po.width = 520;
  po.height = 460;
  po.title = "Camera positions from above (frame numbers; red = anchors)";
  po.x_label = "principal direction 1";
  po.y_label = "principal direction 2";
  po.equal_aspect = true;
  std::string svgs = CameraPositionsSvg(xy, labels, is_anchor, po);
  svgs += PointsFromAboveSvg(rec, centres, xy, po);
  return svgs;
}

// The histogram of the sampled per-pixel confidences, the cut-off in its title.
std::string ConfidenceHistogramSvg(const std::vector<double>& sample, double cutoff) {
  svg::PlotOptions po;
  po.width = 520;
  po.height = 360;
  po.title = "Per-pixel confidence (cut-off " + std::to_string(cutoff).substr(0, 6) + ")";
  po.x_label = "confidence";
  po.y_label = "pixels (sample)";
  return svg::Histogram(sample, 40, po);
}

// The frames' descriptor similarity matrix as a heat map, frames labelled by number.
std::string SimilarityHeatmapSvg(const Eigen::MatrixXf& similarity) {
  std::vector<std::vector<double>> m(similarity.rows(), std::vector<double>(similarity.cols()));
  for (int i = 0; i < similarity.rows(); ++i)
    for (int c = 0; c < similarity.cols(); ++c) m[i][c] = similarity(i, c);
  std::vector<std::string> labels;
  for (int i = 0; i < similarity.rows(); ++i) labels.push_back(std::to_string(i));
  svg::PlotOptions po;
  po.width = 520;
  po.height = 480;
  po.title = "Frame descriptor similarity (cosine)";
  po.x_label = "frame";
  return svg::Heatmap(m, po, labels);
}

// The "Timings" section: seconds per stage as bars (the total left out), then the table.
std::string TimingsSection(const nlohmann::json& timings) {
  std::vector<std::string> stages;
  std::vector<double> secs;
  for (auto it = timings.begin(); it != timings.end(); ++it) {
    if (it.key() == "total") continue;
    stages.push_back(it.key());
    secs.push_back(it.value().get<double>());
  }
  svg::PlotOptions po;
  po.width = 720;
  po.height = 300;
  po.title = "Seconds per stage";
  po.y_label = "seconds";
  return "<h2>Timings</h2>" + svg::BarChart(stages, {"seconds"}, {secs}, po) + Table(timings);
}

}  // namespace

std::string RenderReportHtml(const ReportData& d) {
  std::ostringstream h;
  h << kReportHead;
  const nlohmann::json& j = d.json;
  h << "<h1>gth-sfm reconstruction</h1><p>" << svg::Escape(j.value("summary", std::string()))
    << "</p>";
  if (j.contains("counts")) h << "<h2>Result</h2>" << Table(j["counts"]);
  if (j.contains("warnings") && !j["warnings"].empty()) {
    h << "<h2>Warnings</h2><ul>";
    for (const auto& w : j["warnings"]) h << "<li>" << svg::Escape(w.get<std::string>()) << "</li>";
    h << "</ul>";
  }
  if (d.reconstruction)
    h << "<h2>3D view</h2>"
      << PointCloudViewerHtml(*d.reconstruction, d.dense ? *d.dense : *d.reconstruction, d.anchors);
  h << "<h2>Cameras and points</h2><div class=\"row\">";
  if (d.reconstruction) h << TopViewPlots(*d.reconstruction, d.anchors);
  h << "</div><h2>Confidence and frame similarity</h2><div class=\"row\">";
  h << ConfidenceHistogramSvg(d.confidence_sample, d.confidence_cutoff);
  if (d.similarity.size()) h << SimilarityHeatmapSvg(d.similarity);
  h << "</div>";
  if (j.contains("timings")) h << TimingsSection(j["timings"]);
  if (j.contains("anchors")) h << "<h2>Anchors</h2>" << Table(j["anchors"]);
  if (j.contains("settings")) h << "<h2>Settings</h2>" << Table(j["settings"]);
  if (j.contains("inputs")) h << "<h2>Inputs</h2>" << Table(j["inputs"]);
  h << "<p class=\"note\">Written by gth-sfm. All pictures are inline SVG; the 3D view is an "
       "inline canvas script (no network needed).</p></body></html>\n";
  return h.str();
}

}  // namespace gth::sfm
