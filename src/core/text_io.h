// Plain-text files that several layers read: lines, rows of numbers, and TUM trajectories
// ("timestamp tx ty tz qx qy qz qw", camera-to-world; the evaluation's reference and predicted
// trajectories, gth-sfm's --pose-priors).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace gth {

// The lines of a text file, a trailing '\r' removed from each. gth::Error naming the file when
// it cannot be opened.
std::vector<std::string> ReadLines(const std::string& path);

// The whitespace-separated numbers of `line` (classic locale) into *out; false when a word is
// not a number.
bool ParseDoubles(const std::string& line, std::vector<double>* out);

// One pose of a TUM trajectory file: its timestamp and world_from_cam (the rotation normalised).
struct StampedPose {
  double timestamp = 0;
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
};
// Reads a TUM trajectory file ('#' comments and blank lines skipped). gth::Error naming the file
// and line on malformed input (a wrong field count, a word that is no number, a non-finite
// value, a zero quaternion).
std::vector<StampedPose> ReadTumTrajectory(const std::string& path);

}  // namespace gth
