#include "eval/datasets.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "core/check.h"
#include "core/geometry.h"
#include "core/text_io.h"

namespace fs = std::filesystem;

namespace gth::eval {

namespace {

bool IsDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}
bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

void RequireDir(const fs::path& p, const std::string& what) {
  GTH_USER_CHECK(IsDir(p)) << p.string() << ": " << what << " folder not found";
}

// Files of `dir` (not recursive) for which `match` returns an index >= 0, sorted by it.
template <typename F>
std::vector<std::pair<long, fs::path>> IndexedFiles(const fs::path& dir, F match) {
  std::vector<std::pair<long, fs::path>> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    long idx = match(entry.path().filename().string());
    if (idx >= 0) out.emplace_back(idx, entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Image files of a folder sorted by name.
std::vector<fs::path> SortedImages(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// "<prefix><digits><suffix>" -> the number, else -1.
long MatchNumbered(const std::string& name, const std::string& prefix, const std::string& suffix) {
  if (name.size() <= prefix.size() + suffix.size()) return -1;
  if (name.compare(0, prefix.size(), prefix) != 0) return -1;
  if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return -1;
  const std::string digits =
      name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (digits.empty() || digits.size() > 9 ||
      !std::all_of(digits.begin(), digits.end(), [](unsigned char c) { return std::isdigit(c); })) {
    return -1;
  }
  return std::stol(digits);
}

// Rounds a 3x3 block to the nearest rotation (the files store float rotations).
Eigen::Isometry3d PoseFromMatrix(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = NearestRotation(m.topLeftCorner<3, 3>());
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = r;
  p.translation() = m.topRightCorner<3, 1>();
  return p;
}

// A 4x4 camera-to-world matrix as 16 numbers over 4 lines (7-Scenes pose.txt).
Eigen::Isometry3d ReadMatrixFile(const fs::path& path) {
  std::vector<std::string> lines = ReadLines(path);
  std::vector<double> all, row;
  for (size_t i = 0; i < lines.size(); ++i) {
    GTH_USER_CHECK(ParseDoubles(lines[i], &row))
        << path.string() << ":" << i + 1 << ": not a row of numbers";
    all.insert(all.end(), row.begin(), row.end());
  }
  GTH_USER_CHECK(all.size() == 16)
      << path.string() << ": expected a 4x4 matrix (16 numbers), got " << all.size();
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = all[4 * r + c];
  }
  GTH_USER_CHECK(m.allFinite()) << path.string() << ": non-finite pose";
  return PoseFromMatrix(m);
}

// "timestamp path" list files (TUM rgb.txt / depth.txt).
std::vector<std::pair<double, std::string>> ReadTumList(const fs::path& path) {
  std::vector<std::pair<double, std::string>> out;
  std::vector<std::string> lines = ReadLines(path);
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    ss.imbue(std::locale::classic());
    double t;
    std::string file;
    GTH_USER_CHECK((ss >> t >> file) && std::isfinite(t))
        << path.string() << ":" << i + 1 << ": expected 'timestamp filename'";
    out.emplace_back(t, file);
  }
  return out;
}

// Index of the entry nearest to t within max_dt, or -1 (entries sorted by time).
template <typename T, typename GetTime>
int Nearest(const std::vector<T>& items, double t, double max_dt, GetTime time_of) {
  auto it = std::lower_bound(items.begin(), items.end(), t,
                             [&](const T& a, double x) { return time_of(a) < x; });
  int best = -1;
  double best_dt = max_dt;
  for (auto c : {it, it == items.begin() ? it : it - 1}) {
    if (c == items.end()) continue;
    double dt = std::abs(time_of(*c) - t);
    if (dt <= best_dt) {
      best_dt = dt;
      best = static_cast<int>(c - items.begin());
    }
  }
  return best;
}

void Sample(DatasetSequence* seq, int default_kf, const DatasetOptions& options) {
  const int kf = options.kf_every > 0 ? options.kf_every : default_kf;
  std::vector<DatasetFrame> kept;
  for (size_t i = 0; i < seq->frames.size(); i += kf) {
    if (options.max_frames > 0 && static_cast<int>(kept.size()) >= options.max_frames) break;
    kept.push_back(seq->frames[i]);
  }
  seq->frames = std::move(kept);
}

DatasetSequence ReadSevenScenes(const fs::path& dir, const DatasetOptions& options) {
  RequireDir(dir, "7-Scenes sequence");
  DatasetSequence seq;
  seq.kind = DatasetKind::kSevenScenes;
  seq.name = dir.filename().string();
  seq.fx = seq.fy = 525;
  seq.cx = 320;
  seq.cy = 240;
  seq.depth_divisor = 1000;
  seq.zero_65535 = true;
  seq.valid_min = 1e-3;
  seq.valid_max = 10;
  seq.eval_max_depth = DefaultMaxDepth("7scenes");
  auto files = IndexedFiles(
      dir, [](const std::string& n) { return MatchNumbered(n, "frame-", ".color.png"); });
  GTH_USER_CHECK(!files.empty()) << dir.string() << ": no frame-XXXXXX.color.png files";
  for (const auto& [idx, path] : files) {
    const std::string stem =
        path.filename().string().substr(0, path.filename().string().size() - 10);
    DatasetFrame f;
    f.name = path.filename().string();
    f.image_path = path.string();
    f.timestamp = static_cast<double>(idx);
    fs::path proj = dir / (stem + ".depth.proj.png"), raw = dir / (stem + ".depth.png");
    if (IsFile(proj))
      f.depth_path = proj.string();
    else if (IsFile(raw))
      f.depth_path = raw.string();
    fs::path pose = dir / (stem + ".pose.txt");
    GTH_USER_CHECK(IsFile(pose)) << pose.string() << ": pose file missing";
    f.world_from_cam = ReadMatrixFile(pose);
    seq.frames.push_back(f);
  }
  Sample(&seq, 2, options);
  return seq;
}

DatasetSequence ReadNrgbd(const fs::path& dir, const DatasetOptions& options) {
  RequireDir(dir, "NRGBD scene");
  RequireDir(dir / "images", "NRGBD images");
  DatasetSequence seq;
  seq.kind = DatasetKind::kNrgbd;
  seq.name = dir.filename().string();
  seq.fx = seq.fy = 554.256;
  seq.cx = 320;
  seq.cy = 240;
  seq.depth_divisor = 1000;
  seq.valid_min = 1e-3;
  seq.valid_max = 10;
  seq.eval_max_depth = DefaultMaxDepth("nrgbd");
  auto files = IndexedFiles(dir / "images",
                            [](const std::string& n) { return MatchNumbered(n, "img", ".png"); });
  GTH_USER_CHECK(!files.empty()) << (dir / "images").string() << ": no img<N>.png files";
  const fs::path poses_path = dir / "poses.txt";
  std::vector<std::string> lines = ReadLines(poses_path);
  std::vector<std::string> rows;
  for (const auto& l : lines) {
    if (l.find_first_not_of(" \t") != std::string::npos) rows.push_back(l);
  }
  GTH_USER_CHECK(rows.size() % 4 == 0)
      << poses_path.string() << ": " << rows.size() << " rows, not a multiple of 4";
  const Eigen::Vector4d gl_to_cv(1, -1, -1, 1);
  for (const auto& [idx, path] : files) {
    GTH_USER_CHECK(static_cast<size_t>(idx) * 4 + 4 <= rows.size())
        << poses_path.string() << ": no pose for image " << path.filename().string() << " ("
        << rows.size() / 4 << " poses)";
    Eigen::Matrix4d m;
    bool has_nan = false;
    for (int r = 0; r < 4; ++r) {
      const std::string& row = rows[idx * 4 + r];
      std::string lower = row;
      std::transform(lower.begin(), lower.end(), lower.begin(),
                     [](unsigned char c) { return std::tolower(c); });
      if (lower.find("nan") != std::string::npos) {
        has_nan = true;
        continue;
      }
      std::vector<double> v;
      GTH_USER_CHECK(ParseDoubles(row, &v) && v.size() == 4)
          << poses_path.string() << ": pose " << idx << " row " << r << ": expected 4 numbers";
      for (int c = 0; c < 4; ++c) m(r, c) = v[c];
    }
    DatasetFrame f;
    f.name = path.filename().string();
    f.image_path = path.string();
    f.timestamp = static_cast<double>(idx);
    fs::path depth = dir / "depth" / ("depth" + std::to_string(idx) + ".png");
    if (IsFile(depth)) f.depth_path = depth.string();
    // A "nan" pose becomes the identity (the protocol's loader does so).
    f.world_from_cam =
        has_nan ? Eigen::Isometry3d::Identity() : PoseFromMatrix(m * gl_to_cv.asDiagonal());
    seq.frames.push_back(f);
  }
  Sample(&seq, 5, options);
  return seq;
}

void AttachTumPoses(DatasetSequence* seq, const fs::path& gt_path) {
  std::vector<StampedPose> poses = ReadTumTrajectory(gt_path.string());
  std::sort(poses.begin(), poses.end(),
            [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  for (DatasetFrame& f : seq->frames) {
    int k = Nearest(poses, f.timestamp, 0.02, [](const StampedPose& p) { return p.timestamp; });
    if (k >= 0) f.world_from_cam = poses[k].world_from_cam;
  }
}

// A TUM sequence's constants: TUM fr3 (the dynamic sequences); the other Freiburg sensors differ
// slightly.
DatasetSequence TumSequence(const fs::path& dir, DatasetKind kind) {
  DatasetSequence seq;
  seq.kind = kind;
  seq.name = dir.filename().string();
  seq.fx = 535.4;
  seq.fy = 539.2;
  seq.cx = 320.1;
  seq.cy = 247.6;
  seq.depth_divisor = 5000;
  seq.eval_max_depth = DefaultMaxDepth("tum");
  return seq;
}

DatasetSequence ReadTumRaw(const fs::path& dir, DatasetKind kind) {
  DatasetSequence seq = TumSequence(dir, kind);
  const fs::path rgb_list = dir / "rgb.txt";
  GTH_USER_CHECK(IsFile(rgb_list)) << rgb_list.string() << ": not found (TUM layout)";
  auto rgb = ReadTumList(rgb_list);
  std::vector<std::pair<double, std::string>> depth;
  if (IsFile(dir / "depth.txt")) depth = ReadTumList(dir / "depth.txt");
  std::sort(depth.begin(), depth.end());
  for (const auto& [t, file] : rgb) {
    DatasetFrame f;
    f.name = fs::path(file).filename().string();
    f.image_path = (dir / file).string();
    f.timestamp = t;
    int k =
        Nearest(depth, t, 0.02, [](const std::pair<double, std::string>& d) { return d.first; });
    if (k >= 0) f.depth_path = (dir / depth[k].second).string();
    seq.frames.push_back(f);
  }
  if (IsFile(dir / "groundtruth.txt")) AttachTumPoses(&seq, dir / "groundtruth.txt");
  return seq;
}

DatasetSequence ReadTumDynamics(const fs::path& dir, const DatasetOptions& options) {
  RequireDir(dir, "TUM-Dynamics sequence");
  if (!IsDir(dir / "rgb_90")) {
    DatasetSequence seq = ReadTumRaw(dir, DatasetKind::kTumDynamics);
    DatasetOptions prep;
    prep.kf_every = 3;
    prep.max_frames = 90;
    Sample(&seq, 3, prep);  // MonST3R's [::3][:90]
    Sample(&seq, 1, options);
    return seq;
  }
  DatasetSequence seq = TumSequence(dir, DatasetKind::kTumDynamics);
  std::vector<fs::path> images = SortedImages(dir / "rgb_90");
  const fs::path gt = dir / "groundtruth_90.txt";
  std::vector<StampedPose> poses = ReadTumTrajectory(gt.string());
  GTH_USER_CHECK(poses.size() == images.size())
      << gt.string() << ": " << poses.size() << " poses for " << images.size()
      << " images in rgb_90/";
  for (size_t i = 0; i < images.size(); ++i) {
    DatasetFrame f;
    f.name = images[i].filename().string();
    f.image_path = images[i].string();
    f.timestamp = poses[i].timestamp;
    f.world_from_cam = poses[i].world_from_cam;
    seq.frames.push_back(f);
  }
  Sample(&seq, 1, options);
  return seq;
}

DatasetSequence ReadBonn(const fs::path& dir, const DatasetOptions& options) {
  RequireDir(dir, "Bonn sequence");
  DatasetSequence seq;
  seq.kind = DatasetKind::kBonn;
  seq.name = dir.filename().string();
  seq.depth_divisor = 5000;
  seq.eval_max_depth = DefaultMaxDepth("bonn");
  std::vector<fs::path> rgb, depth;
  const bool prepared = IsDir(dir / "rgb_110");
  if (prepared) {
    RequireDir(dir / "depth_110", "Bonn depth_110");
    rgb = SortedImages(dir / "rgb_110");
    depth = SortedImages(dir / "depth_110");
  } else {
    RequireDir(dir / "rgb", "Bonn rgb (or rgb_110)");
    RequireDir(dir / "depth", "Bonn depth");
    rgb = SortedImages(dir / "rgb");
    depth = SortedImages(dir / "depth");
    GTH_USER_CHECK(rgb.size() > 30 && depth.size() > 30)
        << dir.string() << ": fewer than 31 frames in rgb/ or depth/ (the protocol uses 30-139)";
    // MonST3R's preparation: frames 30..139 of each sorted list.
    rgb = std::vector<fs::path>(rgb.begin() + 30, rgb.begin() + std::min<size_t>(140, rgb.size()));
    depth = std::vector<fs::path>(depth.begin() + 30,
                                  depth.begin() + std::min<size_t>(140, depth.size()));
  }
  GTH_USER_CHECK(rgb.size() == depth.size())
      << dir.string() << ": " << rgb.size() << " colour images but " << depth.size()
      << " depth maps";
  GTH_USER_CHECK(!rgb.empty()) << dir.string() << ": no images";
  for (size_t i = 0; i < rgb.size(); ++i) {
    DatasetFrame f;
    f.name = rgb[i].filename().string();
    f.image_path = rgb[i].string();
    f.depth_path = depth[i].string();
    f.timestamp = static_cast<double>(i);
    seq.frames.push_back(f);
  }
  Sample(&seq, 1, options);
  return seq;
}

}  // namespace

const char* DatasetKindName(DatasetKind kind) {
  switch (kind) {
    case DatasetKind::kSevenScenes:
      return "7scenes";
    case DatasetKind::kNrgbd:
      return "nrgbd";
    case DatasetKind::kTumRgbd:
      return "tum";
    case DatasetKind::kTumDynamics:
      return "tum-dynamics";
    case DatasetKind::kBonn:
      return "bonn";
  }
  return "?";
}

DatasetKind ParseDatasetKind(const std::string& name) {
  for (DatasetKind k : {DatasetKind::kSevenScenes, DatasetKind::kNrgbd, DatasetKind::kTumRgbd,
                        DatasetKind::kTumDynamics, DatasetKind::kBonn}) {
    if (name == DatasetKindName(k)) return k;
  }
  GTH_FAIL() << "dataset '" << name << "': expected 7scenes, nrgbd, tum, tum-dynamics or bonn";
}

void DatasetOptions::Check() const {
  GTH_USER_CHECK(kf_every >= 0) << "kf_every: must be >= 0 (got " << kf_every << ")";
  GTH_USER_CHECK(max_frames >= 0) << "max_frames: must be >= 0 (got " << max_frames << ")";
}

DatasetSequence ReadDatasetSequence(DatasetKind kind,
                                    const std::string& dir,
                                    const DatasetOptions& options) {
  options.Check();
  const fs::path path(dir);
  switch (kind) {
    case DatasetKind::kSevenScenes:
      return ReadSevenScenes(path, options);
    case DatasetKind::kNrgbd:
      return ReadNrgbd(path, options);
    case DatasetKind::kTumRgbd: {
      RequireDir(path, "TUM sequence");
      DatasetSequence seq = ReadTumRaw(path, DatasetKind::kTumRgbd);
      Sample(&seq, 1, options);
      return seq;
    }
    case DatasetKind::kTumDynamics:
      return ReadTumDynamics(path, options);
    case DatasetKind::kBonn:
      return ReadBonn(path, options);
  }
  GTH_FAIL() << "unknown dataset kind";
}

std::vector<DatasetSequence> ReadSevenScenesTestSplit(const std::string& scene_dir,
                                                      const DatasetOptions& options) {
  const fs::path split = fs::path(scene_dir) / "TestSplit.txt";
  std::vector<std::string> lines = ReadLines(split);
  std::vector<DatasetSequence> out;
  for (size_t i = 0; i < lines.size(); ++i) {
    std::string l = lines[i];
    l.erase(std::remove_if(l.begin(), l.end(), [](unsigned char c) { return std::isspace(c); }),
            l.end());
    if (l.empty()) continue;
    const long n = MatchNumbered(l, "sequence", "");
    GTH_USER_CHECK(n >= 0) << split.string() << ":" << i + 1 << ": expected 'sequence<N>', got '"
                           << lines[i] << "'";
    char seq_name[32];
    std::snprintf(seq_name, sizeof(seq_name), "seq-%02ld", n);
    out.push_back(ReadSevenScenes(fs::path(scene_dir) / seq_name, options));
  }
  GTH_USER_CHECK(!out.empty()) << split.string() << ": lists no sequence";
  return out;
}

DepthMap ReadDatasetDepth(const DatasetSequence& seq, const DatasetFrame& frame) {
  GTH_USER_CHECK(!frame.depth_path.empty()) << frame.name << ": the frame has no depth map";
  cv::Mat m = cv::imread(frame.depth_path, cv::IMREAD_UNCHANGED);
  GTH_USER_CHECK(!m.empty()) << frame.depth_path << ": cannot read the depth image";
  GTH_USER_CHECK(m.channels() == 1 && (m.depth() == CV_16U || m.depth() == CV_8U))
      << frame.depth_path << ": expected a single-channel 16-bit (or 8-bit) depth PNG";
  DepthMap d;
  d.width = m.cols;
  d.height = m.rows;
  d.values.resize(static_cast<size_t>(m.cols) * m.rows);
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) {
      const double raw = m.depth() == CV_16U ? m.at<uint16_t>(r, c) : m.at<uint8_t>(r, c);
      double z = (seq.zero_65535 && raw == 65535) ? 0.0 : raw / seq.depth_divisor;
      if ((seq.valid_max && z > *seq.valid_max) || (seq.valid_min && z < *seq.valid_min)) z = 0;
      d.values[static_cast<size_t>(r) * m.cols + c] = static_cast<float>(z);
    }
  }
  return d;
}

std::vector<NamedPose> SequencePoses(const DatasetSequence& seq) {
  std::vector<NamedPose> out;
  for (const DatasetFrame& f : seq.frames) {
    if (!f.world_from_cam) continue;
    NamedPose p;
    p.name = f.name;
    p.world_from_cam = *f.world_from_cam;
    out.push_back(p);
  }
  return out;
}

}  // namespace gth::eval
