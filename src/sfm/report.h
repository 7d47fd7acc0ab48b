// report.json and report.html of a gth-sfm run: what went in, what was chosen, how long each
// stage took, and pictures a person would look at (camera positions from above with the anchor
// frames marked, the points from above, an interactive 3D view (sfm/viewer.h), the confidence
// histogram, the similarity matrix).
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "colmap_plugin/reconstruction.h"
#include "core/log.h"

namespace gth::sfm {

struct ReportData {
  nlohmann::json json;  // the report.json content (the HTML shows its tables)
  Eigen::MatrixXf similarity;
  std::vector<int> anchors;
  std::vector<std::string> frame_names;
  std::vector<double> confidence_sample;
  double confidence_cutoff = 0;
  const colmap::Reconstruction* reconstruction = nullptr;  // sparse/0
  const colmap::Reconstruction* dense = nullptr;           // points.ply's points (the 3D view; may be null)
  std::vector<Notice> warnings;  // the run's (the HTML groups them by kind)
};

std::string RenderReportHtml(const ReportData& data);

// Camera centres projected on their two principal directions (a view "from above" for the
// usual capture where cameras move around or along the scene): [S, 2].
Eigen::MatrixX2d TopViewCoordinates(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& basis_points);

}  // namespace gth::sfm
