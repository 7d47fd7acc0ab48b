#include "sfm/report.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <iomanip>
#include <map>
#include <sstream>

#include "core/svg.h"
#include "image/image.h"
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

// A value as a table cell shows it: a string as it is, anything else as JSON.
std::string Text(const nlohmann::json& v) {
  return v.is_string() ? v.get<std::string>()
                       : v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string Number(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

// A list longer than this (one entry a frame) is summarised in its cell; report.json has it whole.
constexpr size_t kListedInFull = 50;

// How many entries, and what they hold: numbers' range and median; for objects (one a frame), each
// field's values with their counts, or its first and last value where most differ.
std::string ListSummary(const nlohmann::json& list) {
  const std::string n = std::to_string(list.size());
  const auto all = [&](auto is) { return std::all_of(list.begin(), list.end(), is); };
  if (all([](const nlohmann::json& v) { return v.is_number(); })) {
    std::vector<double> x;
    for (const nlohmann::json& v : list) x.push_back(v.get<double>());
    std::sort(x.begin(), x.end());
    return n + " values: min " + Number(x.front()) + ", median " + Number(x[x.size() / 2]) +
           ", max " + Number(x.back());
  }
  if (!all([](const nlohmann::json& v) { return v.is_object(); }))
    return n + " entries: " + Text(list[0]) + ", " + Text(list[1]) + ", ..., " + Text(list.back());
  constexpr size_t kValuesNamed = 5;
  std::map<std::string, std::map<std::string, int>> counts;  // field -> value -> entries
  for (const nlohmann::json& entry : list)
    for (auto it = entry.begin(); it != entry.end(); ++it) ++counts[it.key()][Text(it.value())];
  std::string out = n + " entries";
  for (const auto& [field, values] : counts) {
    out += "; " + field + ": ";
    if (values.size() > kValuesNamed) {
      out += std::to_string(values.size()) + " different (" +
             Text(list.front().value(field, nlohmann::json())) + " ... " +
             Text(list.back().value(field, nlohmann::json())) + ")";
      continue;
    }
    std::string named;
    for (const auto& [value, count] : values)
      named += (named.empty() ? "" : ", ") + value + " (" + std::to_string(count) + ")";
    out += named;
  }
  return out;
}

// Words for a table's keys, in the order they are shown.
using Labels = std::vector<std::pair<std::string, std::string>>;

// `obj`'s keys and values as rows: first those with words in `labels`, showing them (the key as
// their tooltip), then the others by key.
std::string Table(const nlohmann::json& obj, const Labels& labels = {}) {
  std::ostringstream s;
  const auto row = [&](const std::string& th, const nlohmann::json& v) {
    s << "<tr>" << th << "<td>"
      << svg::Escape(v.is_array() && v.size() > kListedInFull
                         ? ListSummary(v) + " (each in report.json)"
                         : Text(v))
      << "</td></tr>";
  };
  s << "<table>";
  for (const auto& [key, words] : labels)
    if (obj.contains(key))
      row("<th title=\"" + svg::Escape(key) + "\">" + svg::Escape(words) + "</th>", obj[key]);
  for (auto it = obj.begin(); it != obj.end(); ++it)
    if (std::none_of(labels.begin(), labels.end(),
                     [&](const auto& l) { return l.first == it.key(); }))
      row("<th>" + svg::Escape(it.key()) + "</th>", it.value());
  s << "</table>";
  return s.str();
}

// report.json "counts" in words (sfm/stages.cc CountsJson).
const Labels& CountLabels() {
  static const Labels labels = {
      {"images", "Images in the model"},
      {"cameras", "Cameras"},
      {"points3D", "Points in sparse/0 (seen in enough views)"},
      {"observations", "Observations in sparse/0 (a point seen in an image)"},
      {"points_ply", "Points in points.ply (every kept point)"},
      {"observations_ply", "Observations of points.ply's points"},
      {"candidate_pixels", "Pixels with a predicted depth (on the images)"},
      {"after_confidence_filter", "Pixels confident enough to be kept"},
      {"confidence_cutoff", "Confidence cut-off"},
      {"skipped_files", "Other entries of the folder (not used)"},
      {"skipped_images", "Unreadable images skipped"},
      {"decoder_warnings", "Warnings of the image decoders"}};
  return labels;
}

// The warnings grouped by kind: a lone one as it is, many of one kind as one line (GroupLine)
// with their whole list behind a disclosure.
std::string WarningsSection(const std::vector<Notice>& warnings) {
  if (warnings.empty()) return "";
  std::ostringstream h;
  h << "<h2>Warnings</h2><ul>";
  for (const std::vector<Notice>& group : GroupByKind(warnings)) {
    if (group.size() == 1) {
      h << "<li>" << svg::Escape(group[0].text) << "</li>";
      continue;
    }
    h << "<li><details><summary>" << svg::Escape(GroupLine(group, "report.json and in this list"))
      << "</summary><ul>";
    for (const Notice& n : group) h << "<li>" << svg::Escape(n.text) << "</li>";
    h << "</ul></details></li>";
  }
  h << "</ul>";
  return h.str();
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
  // About 50 frame numbers at most: more would cover the path.
  const size_t label_step = std::max<size_t>(1, (rec.images.size() + 49) / 50);
  for (const auto& [id, img] : rec.images) {
    centres.push_back(img.ProjectionCenter());
    labels.push_back((id - 1) % label_step == 0 ? std::to_string(id - 1) : "");
    is_anchor.push_back(std::find(anchors.begin(), anchors.end(), static_cast<int>(id) - 1) !=
                        anchors.end());
  }
  const Eigen::MatrixX2d xy = TopViewCoordinates(centres, centres);
  svg::PlotOptions po;
  po.width = 520;
  po.height = 460;
  po.title = std::string("Camera positions from above (") + (label_step > 1 ? "some " : "") +
             "frame numbers; red = anchors)";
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

// The frames' descriptor similarity matrix as a heat map, frames labelled by number: a rectangle
// (and tooltip) a pair up to kMaxCells frames, above that an image (a pixel a pair, or the mean of
// a block of pairs beyond kMaxPixels frames): a rectangle a pair of 1,000 frames would be 100 MB.
std::string SimilarityHeatmapSvg(const Eigen::MatrixXf& similarity) {
  constexpr int kMaxCells = 48, kMaxPixels = 500;
  const int n = static_cast<int>(similarity.rows());
  std::vector<std::string> labels;
  for (int i = 0; i < n; ++i) labels.push_back(std::to_string(i));
  svg::PlotOptions po;
  po.width = 520;
  po.height = 480;
  po.title = "Frame descriptor similarity (cosine)";
  po.x_label = "frame";
  if (n <= kMaxCells) {
    std::vector<std::vector<double>> m(n, std::vector<double>(n));
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < n; ++c) m[i][c] = similarity(i, c);
    return svg::Heatmap(m, po, labels);
  }
  const int pool = (n + kMaxPixels - 1) / kMaxPixels, pixels = (n + pool - 1) / pool;
  po.y_min = similarity.minCoeff();
  po.y_max = similarity.maxCoeff();
  image::RgbImage picture(pixels, pixels);
  for (int y = 0; y < pixels; ++y)
    for (int x = 0; x < pixels; ++x) {
      const int rows = std::min(pool, n - y * pool), cols = std::min(pool, n - x * pool);
      const double mean = similarity.block(y * pool, x * pool, rows, cols).cast<double>().mean();
      const std::array<uint8_t, 3> c = svg::HeatColour(mean, *po.y_min, *po.y_max);
      std::copy(c.begin(), c.end(), picture.Pixel(x, y));
    }
  if (pool > 1)
    po.title += ", a pixel per " + std::to_string(pool) + " x " + std::to_string(pool) + " frames";
  const std::vector<uint8_t> png = image::EncodePng(picture);
  return svg::HeatmapOfImage("data:image/png;base64," + Base64(png.data(), png.size()), n, po,
                             labels);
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
  if (j.contains("counts")) h << "<h2>Result</h2>" << Table(j["counts"], CountLabels());
  h << WarningsSection(d.warnings);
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
