#include "core/text_io.h"

#include <cmath>
#include <fstream>
#include <locale>
#include <sstream>

#include "core/check.h"

namespace gth {

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  GTH_USER_CHECK(in) << path << ": cannot open";
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

bool ParseDoubles(const std::string& line, std::vector<double>* out) {
  std::istringstream ss(line);
  ss.imbue(std::locale::classic());
  out->clear();
  std::string tok;
  while (ss >> tok) {
    try {
      size_t used = 0;
      double v = std::stod(tok, &used);
      if (used != tok.size()) return false;
      out->push_back(v);
    } catch (const std::exception&) {
      return false;
    }
  }
  return true;
}

std::vector<StampedPose> ReadTumTrajectory(const std::string& path) {
  std::vector<std::string> lines = ReadLines(path);
  std::vector<StampedPose> out;
  std::vector<double> v;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') continue;
    GTH_USER_CHECK(ParseDoubles(line, &v) && v.size() == 8)
        << path << ":" << i + 1 << ": expected 'timestamp tx ty tz qx qy qz qw'";
    for (double x : v)
      GTH_USER_CHECK(std::isfinite(x)) << path << ":" << i + 1 << ": non-finite value";
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    GTH_USER_CHECK(q.norm() > 0) << path << ":" << i + 1 << ": zero quaternion";
    StampedPose p;
    p.timestamp = v[0];
    p.world_from_cam.linear() = q.normalized().toRotationMatrix();
    p.world_from_cam.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    out.push_back(p);
  }
  return out;
}

}  // namespace gth
