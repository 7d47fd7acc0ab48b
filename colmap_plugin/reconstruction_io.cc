#include "colmap_plugin/reconstruction_io.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <locale>
#include <ostream>
#include <sstream>
#include <string_view>
#include <system_error>
#include <vector>

#include "colmap_plugin/little_endian.h"
#include "core/check.h"
#include "core/fs.h"
#include "core/log.h"

namespace fs = std::filesystem;

namespace gth::colmap {

namespace {

using internal::GetU32;
using internal::GetU64;
using internal::PutF32;
using internal::PutF64;
using internal::PutI32;
using internal::PutU32;
using internal::PutU64;
using internal::PutU8;

// Bounds-checked cursor over a whole file's bytes. Callers check Has() once per fixed-size
// chunk, then read the fields of the chunk without further checks.
class ByteReader {
 public:
  ByteReader(const std::string& data, const std::string& label)
      : p_(reinterpret_cast<const uint8_t*>(data.data())), size_(data.size()), label_(label) {}

  size_t remaining() const { return size_ - pos_; }
  size_t offset() const { return pos_; }
  const std::string& label() const { return label_; }

  // Fails with "truncated file" unless `n` more bytes are there; `what` names the record.
  void Need(size_t n, const std::string& what) const {
    if (n > remaining()) {
      GTH_FAIL() << label_ << ": truncated file: " << what << " needs " << n
                 << " bytes at offset " << pos_ << " but only " << remaining() << " remain";
    }
  }
  // A count read from the file is plausible only if `count` records of at least `min_bytes`
  // each fit in what is left; checked before anything is allocated for them.
  void CheckCount(uint64_t count, size_t min_bytes, const std::string& what) const {
    if (count > remaining() / min_bytes) {
      GTH_FAIL() << label_ << ": corrupt count or truncated file: " << count << " " << what
                 << " cannot fit in the remaining " << remaining() << " bytes (offset " << pos_
                 << ")";
    }
  }
  void ExpectEnd(const char* what) const {
    if (remaining() != 0) {
      GTH_FAIL() << label_ << ": " << remaining() << " unexpected trailing bytes after the last "
                 << what << " (offset " << pos_ << ")";
    }
  }

  uint8_t U8() { return p_[pos_++]; }
  uint32_t U32() {
    uint32_t v = GetU32(p_ + pos_);
    pos_ += 4;
    return v;
  }
  uint64_t U64() {
    uint64_t v = GetU64(p_ + pos_);
    pos_ += 8;
    return v;
  }
  int32_t I32() { return static_cast<int32_t>(U32()); }
  double F64() {
    uint64_t bits = U64();
    double v;
    std::memcpy(&v, &bits, sizeof(v));
    return v;
  }
  // Bytes up to the next NUL (consumed, not returned); fails if there is none.
  std::string CString(const std::string& what) {
    const void* end = std::memchr(p_ + pos_, 0, remaining());
    if (end == nullptr) {
      GTH_FAIL() << label_ << ": truncated file: " << what << " has no terminating NUL byte"
                 << " (starts at offset " << pos_ << ")";
    }
    size_t n = static_cast<size_t>(static_cast<const uint8_t*>(end) - (p_ + pos_));
    std::string s(reinterpret_cast<const char*>(p_ + pos_), n);
    pos_ += n + 1;
    return s;
  }

 private:
  const uint8_t* p_;
  size_t size_;
  size_t pos_ = 0;
  const std::string& label_;
};

std::string ReadAll(std::istream& in, const std::string& label) {
  std::string data;
  char buf[1 << 16];
  while (in) {
    in.read(buf, sizeof(buf));
    data.append(buf, static_cast<size_t>(in.gcount()));
  }
  GTH_USER_CHECK(in.eof()) << label << ": read failed";
  return data;
}

void CheckRegularFile(const std::string& path) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  GTH_USER_CHECK(!ec && fs::exists(st)) << path << ": file not found";
  GTH_USER_CHECK(fs::is_regular_file(st)) << path << ": not a regular file";
}

std::string ReadFileBytes(const std::string& path) {
  CheckRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  GTH_USER_CHECK(in) << path << ": cannot open for reading (" << std::strerror(errno) << ")";
  return ReadAll(in, path);
}

void WriteStream(std::ostream& out, const std::string& bytes) {
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  GTH_USER_CHECK(out) << "<stream>: write failed";
}

// ------------------------------------------------------------------------------------------
// Binary format.

// Fixed parts of one record (everything but params / name / points2D / track).
constexpr size_t kCameraFixedBytes = 4 + 4 + 8 + 8;
constexpr size_t kImageFixedBytes = 4 + 4 * 8 + 3 * 8 + 4;           // then name and count
constexpr size_t kImageMinBytes = kImageFixedBytes + 1 + 8;          // empty name, count
constexpr size_t kPoint2DBytes = 8 + 8 + 8;
constexpr size_t kPointFixedBytes = 8 + 3 * 8 + 3 + 8 + 8;           // up to the track length
constexpr size_t kTrackElementBytes = 4 + 4;

std::map<camera_t, Camera> ParseCamerasBinary(const std::string& data, const std::string& label) {
  ByteReader r(data, label);
  r.Need(8, "the number of cameras");
  uint64_t count = r.U64();
  r.CheckCount(count, kCameraFixedBytes, "cameras");
  std::map<camera_t, Camera> cameras;
  for (uint64_t i = 0; i < count; ++i) {
    std::string what = "camera " + std::to_string(i + 1) + " of " + std::to_string(count);
    r.Need(kCameraFixedBytes, what);
    Camera camera;
    camera.camera_id = r.U32();
    int32_t model = r.I32();
    camera.width = r.U64();
    camera.height = r.U64();
    std::optional<CameraModelId> model_id = CameraModelFromId(model);
    if (!model_id) {
      GTH_FAIL() << label << ": camera " << camera.camera_id << ": unknown camera model id "
                 << model << " (offset " << r.offset() - 20 << ")";
    }
    camera.model_id = *model_id;
    size_t num_params = static_cast<size_t>(CameraModelNumParams(camera.model_id));
    r.Need(8 * num_params, what + " (" + CameraModelName(camera.model_id) + " parameters)");
    camera.params.resize(num_params);
    for (double& p : camera.params) p = r.F64();
    camera_t id = camera.camera_id;
    if (!cameras.emplace(id, std::move(camera)).second) {
      GTH_FAIL() << label << ": duplicate camera id " << id;
    }
  }
  r.ExpectEnd("camera");
  return cameras;
}

std::string SerializeCamerasBinary(const std::map<camera_t, Camera>& cameras,
                                   const std::string& label) {
  std::string out;
  out.reserve(8 + cameras.size() * (kCameraFixedBytes + 12 * 8));
  PutU64(out, cameras.size());
  for (const auto& [id, camera] : cameras) {
    int expected = CameraModelNumParams(camera.model_id);
    GTH_USER_CHECK(expected >= 0) << label << ": camera " << id << ": unknown camera model id "
                                  << static_cast<int>(camera.model_id);
    GTH_USER_CHECK(static_cast<int>(camera.params.size()) == expected)
        << label << ": camera " << id << ": model " << CameraModelName(camera.model_id)
        << " takes " << expected << " parameters, got " << camera.params.size();
    PutU32(out, id);
    PutI32(out, static_cast<int32_t>(camera.model_id));
    PutU64(out, camera.width);
    PutU64(out, camera.height);
    for (double p : camera.params) PutF64(out, p);
  }
  return out;
}

std::map<image_t, Image> ParseImagesBinary(const std::string& data, const std::string& label) {
  ByteReader r(data, label);
  r.Need(8, "the number of images");
  uint64_t count = r.U64();
  r.CheckCount(count, kImageMinBytes, "images");
  std::map<image_t, Image> images;
  for (uint64_t i = 0; i < count; ++i) {
    std::string what = "image " + std::to_string(i + 1) + " of " + std::to_string(count);
    r.Need(kImageFixedBytes, what);
    Image image;
    image.image_id = r.U32();
    double qw = r.F64(), qx = r.F64(), qy = r.F64(), qz = r.F64();
    image.cam_from_world.rotation = Eigen::Quaterniond(qw, qx, qy, qz);
    for (int k = 0; k < 3; ++k) image.cam_from_world.translation[k] = r.F64();
    image.camera_id = r.U32();
    what = "image " + std::to_string(image.image_id);
    image.name = r.CString(what + "'s name");
    r.Need(8, what + "'s number of points2D");
    uint64_t num_points = r.U64();
    r.CheckCount(num_points, kPoint2DBytes, "points2D of " + what);
    image.points2D.resize(static_cast<size_t>(num_points));
    for (Point2D& p : image.points2D) {
      p.xy.x() = r.F64();
      p.xy.y() = r.F64();
      p.point3D_id = r.U64();
    }
    image_t id = image.image_id;
    if (!images.emplace(id, std::move(image)).second) {
      GTH_FAIL() << label << ": duplicate image id " << id;
    }
  }
  r.ExpectEnd("image");
  return images;
}

std::string SerializeImagesBinary(const std::map<image_t, Image>& images,
                                  const std::string& label) {
  size_t bytes = 8;
  for (const auto& [id, image] : images) {
    bytes += kImageMinBytes + image.name.size() + image.points2D.size() * kPoint2DBytes;
  }
  std::string out;
  out.reserve(bytes);
  PutU64(out, images.size());
  for (const auto& [id, image] : images) {
    GTH_USER_CHECK(image.name.find('\0') == std::string::npos)
        << label << ": image " << id << ": name contains a NUL byte";
    PutU32(out, id);
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    PutF64(out, q.w());
    PutF64(out, q.x());
    PutF64(out, q.y());
    PutF64(out, q.z());
    for (int k = 0; k < 3; ++k) PutF64(out, image.cam_from_world.translation[k]);
    PutU32(out, image.camera_id);
    out.append(image.name);
    out.push_back('\0');
    PutU64(out, image.points2D.size());
    for (const Point2D& p : image.points2D) {
      PutF64(out, p.xy.x());
      PutF64(out, p.xy.y());
      PutU64(out, p.point3D_id);
    }
  }
  return out;
}

std::map<point3D_t, Point3D> ParsePoints3DBinary(const std::string& data,
                                                 const std::string& label) {
  ByteReader r(data, label);
  r.Need(8, "the number of points3D");
  uint64_t count = r.U64();
  r.CheckCount(count, kPointFixedBytes, "points3D");
  std::map<point3D_t, Point3D> points;
  for (uint64_t i = 0; i < count; ++i) {
    r.Need(kPointFixedBytes,
           "point3D " + std::to_string(i + 1) + " of " + std::to_string(count));
    point3D_t id = r.U64();
    Point3D point;
    for (int k = 0; k < 3; ++k) point.xyz[k] = r.F64();
    for (int k = 0; k < 3; ++k) point.color[k] = r.U8();
    point.error = r.F64();
    uint64_t track_length = r.U64();
    r.CheckCount(track_length, kTrackElementBytes, "track elements of point3D " +
                                                       std::to_string(id));
    point.track.resize(static_cast<size_t>(track_length));
    for (TrackElement& el : point.track) {
      el.image_id = r.U32();
      el.point2D_idx = r.U32();
    }
    if (!points.emplace(id, std::move(point)).second) {
      GTH_FAIL() << label << ": duplicate point3D id " << id;
    }
  }
  r.ExpectEnd("point3D");
  return points;
}

std::string SerializePoints3DBinary(const std::map<point3D_t, Point3D>& points) {
  size_t bytes = 8;
  for (const auto& [id, point] : points) {
    bytes += kPointFixedBytes + point.track.size() * kTrackElementBytes;
  }
  std::string out;
  out.reserve(bytes);
  PutU64(out, points.size());
  for (const auto& [id, point] : points) {
    PutU64(out, id);
    for (int k = 0; k < 3; ++k) PutF64(out, point.xyz[k]);
    for (int k = 0; k < 3; ++k) PutU8(out, point.color[k]);
    PutF64(out, point.error);
    PutU64(out, point.track.size());
    for (const TrackElement& el : point.track) {
      PutU32(out, el.image_id);
      PutU32(out, el.point2D_idx);
    }
  }
  return out;
}

// ------------------------------------------------------------------------------------------
// Text format.

bool IsSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

}  // namespace

bool TextFormatAcceptsName(const std::string& name) {
  if (name.empty()) return false;
  for (char c : name)
    if (IsSpace(c) || c == '\0') return false;
  return true;
}

namespace {

// Reads a text model line by line, keeping the line number for messages.
class LineReader {
 public:
  LineReader(std::istream& in, const std::string& label) : in_(in), label_(label) {}

  // The next line that is neither empty nor a comment; false at the end of the input.
  bool NextDataLine() {
    while (NextLine()) {
      if (!tokens_.empty() && tokens_[0][0] != '#') return true;
    }
    return false;
  }
  // The next line whatever it holds; false at the end of the input.
  bool NextLine() {
    if (!std::getline(in_, line_)) {
      GTH_USER_CHECK(in_.eof()) << label_ << ": read failed after line " << line_no_;
      tokens_.clear();
      return false;
    }
    ++line_no_;
    if (line_.find('\0') != std::string::npos) Fail("line contains a NUL byte");
    Tokenize();
    return true;
  }
  const std::vector<std::string_view>& tokens() const { return tokens_; }
  size_t line_no() const { return line_no_; }

  [[noreturn]] void Fail(const std::string& message) const {
    throw Error(label_ + ":" + std::to_string(line_no_) + ": " + message);
  }

  uint64_t U64(size_t i, const char* field) const {
    std::string_view s = tokens_[i];
    uint64_t v = 0;
    auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec == std::errc::result_out_of_range) {
      Fail(std::string(field) + " '" + std::string(s) + "' is out of range");
    }
    if (ec != std::errc() || ptr != s.data() + s.size()) {
      Fail(std::string(field) + " '" + std::string(s) + "' is not a non-negative integer");
    }
    return v;
  }
  uint32_t U32(size_t i, const char* field) const {
    uint64_t v = U64(i, field);
    if (v > 0xffffffffu) {
      Fail(std::string(field) + " " + std::to_string(v) + " does not fit in 32 bits");
    }
    return static_cast<uint32_t>(v);
  }
  double F64(size_t i, const char* field) const {
    std::string_view s = tokens_[i];
    double v = 0;
    auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec == std::errc::result_out_of_range) {
      Fail(std::string(field) + " '" + std::string(s) + "' is out of range for a double");
    }
    if (ec != std::errc() || ptr != s.data() + s.size()) {
      Fail(std::string(field) + " '" + std::string(s) + "' is not a number");
    }
    return v;
  }
  uint8_t Color(size_t i, const char* field) const {
    uint64_t v = U64(i, field);
    if (v > 255) Fail(std::string(field) + " " + std::to_string(v) + " is not in 0..255");
    return static_cast<uint8_t>(v);
  }

 private:
  void Tokenize() {
    tokens_.clear();
    size_t i = 0, n = line_.size();
    while (i < n) {
      while (i < n && IsSpace(line_[i])) ++i;
      size_t start = i;
      while (i < n && !IsSpace(line_[i])) ++i;
      if (i > start) tokens_.emplace_back(line_.data() + start, i - start);
    }
  }

  std::istream& in_;
  const std::string& label_;
  std::string line_;
  std::vector<std::string_view> tokens_;
  size_t line_no_ = 0;
};

std::map<camera_t, Camera> ParseCamerasText(std::istream& in, const std::string& label) {
  LineReader r(in, label);
  std::map<camera_t, Camera> cameras;
  while (r.NextDataLine()) {
    const auto& t = r.tokens();
    if (t.size() < 4) {
      r.Fail("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got " + std::to_string(t.size()) +
             " fields");
    }
    Camera camera;
    camera.camera_id = r.U32(0, "CAMERA_ID");
    std::optional<CameraModelId> model = CameraModelFromName(t[1]);
    if (!model) r.Fail("unknown camera model '" + std::string(t[1]) + "'");
    camera.model_id = *model;
    camera.width = r.U64(2, "WIDTH");
    camera.height = r.U64(3, "HEIGHT");
    size_t expected = static_cast<size_t>(CameraModelNumParams(camera.model_id));
    if (t.size() - 4 != expected) {
      r.Fail("camera " + std::to_string(camera.camera_id) + ": model " + std::string(t[1]) +
             " takes " + std::to_string(expected) + " parameters, got " +
             std::to_string(t.size() - 4));
    }
    camera.params.resize(expected);
    for (size_t k = 0; k < expected; ++k) camera.params[k] = r.F64(4 + k, "PARAMS");
    camera_t id = camera.camera_id;
    if (!cameras.emplace(id, std::move(camera)).second) {
      r.Fail("duplicate camera id " + std::to_string(id));
    }
  }
  return cameras;
}

std::map<image_t, Image> ParseImagesText(std::istream& in, const std::string& label) {
  LineReader r(in, label);
  std::map<image_t, Image> images;
  while (r.NextDataLine()) {
    const auto& t = r.tokens();
    if (t.size() < 10) {
      r.Fail("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got " +
             std::to_string(t.size()) + " fields");
    }
    if (t.size() > 10) {
      r.Fail("unexpected fields after NAME '" + std::string(t[9]) +
             "' (the text format does not allow whitespace in image names)");
    }
    Image image;
    image.image_id = r.U32(0, "IMAGE_ID");
    double q[4];
    for (int k = 0; k < 4; ++k) q[k] = r.F64(1 + k, "quaternion");
    image.cam_from_world.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    for (int k = 0; k < 3; ++k) image.cam_from_world.translation[k] = r.F64(5 + k, "translation");
    image.camera_id = r.U32(8, "CAMERA_ID");
    image.name = std::string(t[9]);
    image_t id = image.image_id;
    if (images.count(id) != 0) r.Fail("duplicate image id " + std::to_string(id));
    // The POINTS2D line follows directly (it is empty for an image without points2D; a file
    // that ends right after the image line is read as such an image).
    if (r.NextLine()) {
      const auto& p = r.tokens();
      if (p.size() % 3 != 0) {
        r.Fail("image " + std::to_string(id) + ": POINTS2D has " + std::to_string(p.size()) +
               " values, expected (X, Y, POINT3D_ID) triples");
      }
      image.points2D.resize(p.size() / 3);
      for (size_t k = 0; k < image.points2D.size(); ++k) {
        Point2D& pt = image.points2D[k];
        pt.xy.x() = r.F64(3 * k, "X");
        pt.xy.y() = r.F64(3 * k + 1, "Y");
        pt.point3D_id = p[3 * k + 2] == "-1" ? kInvalidPoint3DId : r.U64(3 * k + 2, "POINT3D_ID");
      }
    }
    images.emplace(id, std::move(image));
  }
  return images;
}

std::map<point3D_t, Point3D> ParsePoints3DText(std::istream& in, const std::string& label) {
  LineReader r(in, label);
  std::map<point3D_t, Point3D> points;
  while (r.NextDataLine()) {
    const auto& t = r.tokens();
    if (t.size() < 8) {
      r.Fail("expected POINT3D_ID X Y Z R G B ERROR TRACK[], got " + std::to_string(t.size()) +
             " fields");
    }
    point3D_t id = r.U64(0, "POINT3D_ID");
    Point3D point;
    for (int k = 0; k < 3; ++k) point.xyz[k] = r.F64(1 + k, "coordinate");
    for (int k = 0; k < 3; ++k) point.color[k] = r.Color(4 + k, "color");
    point.error = r.F64(7, "ERROR");
    if ((t.size() - 8) % 2 != 0) {
      r.Fail("point3D " + std::to_string(id) + ": TRACK has " + std::to_string(t.size() - 8) +
             " values, expected (IMAGE_ID, POINT2D_IDX) pairs");
    }
    point.track.resize((t.size() - 8) / 2);
    for (size_t k = 0; k < point.track.size(); ++k) {
      point.track[k].image_id = r.U32(8 + 2 * k, "track IMAGE_ID");
      point.track[k].point2D_idx = r.U32(9 + 2 * k, "track POINT2D_IDX");
    }
    if (!points.emplace(id, std::move(point)).second) {
      r.Fail("duplicate point3D id " + std::to_string(id));
    }
  }
  return points;
}

// Classic locale, 17 significant digits, default float notation: "%.17g", as COLMAP writes.
// Restores the stream's settings when done.
class TextFormatGuard {
 public:
  explicit TextFormatGuard(std::ostream& out)
      : out_(out), locale_(out.imbue(std::locale::classic())), flags_(out.flags()),
        precision_(out.precision(17)) {
    out_.unsetf(std::ios::floatfield);
  }
  ~TextFormatGuard() {
    out_.imbue(locale_);
    out_.flags(flags_);
    out_.precision(precision_);
  }

 private:
  std::ostream& out_;
  std::locale locale_;
  std::ios::fmtflags flags_;
  std::streamsize precision_;
};

void SerializeCamerasText(std::ostream& out, const std::map<camera_t, Camera>& cameras,
                          const std::string& label) {
  TextFormatGuard guard(out);
  out << "# Camera list with one line of data per camera:\n"
      << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      << "# Number of cameras: " << cameras.size() << "\n";
  for (const auto& [id, camera] : cameras) {
    int expected = CameraModelNumParams(camera.model_id);
    GTH_USER_CHECK(expected >= 0) << label << ": camera " << id << ": unknown camera model id "
                                  << static_cast<int>(camera.model_id);
    GTH_USER_CHECK(static_cast<int>(camera.params.size()) == expected)
        << label << ": camera " << id << ": model " << CameraModelName(camera.model_id)
        << " takes " << expected << " parameters, got " << camera.params.size();
    out << id << " " << CameraModelName(camera.model_id) << " " << camera.width << " "
        << camera.height;
    for (double p : camera.params) out << " " << p;
    out << "\n";
  }
}

void SerializeImagesText(std::ostream& out, const std::map<image_t, Image>& images,
                         const std::string& label) {
  TextFormatGuard guard(out);
  uint64_t observations = 0;
  for (const auto& [id, image] : images) {
    for (const Point2D& p : image.points2D) observations += p.point3D_id != kInvalidPoint3DId;
  }
  double mean = images.empty() ? 0.0
                               : static_cast<double>(observations) /
                                     static_cast<double>(images.size());
  out << "# Image list with two lines of data per image:\n"
      << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
      << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
      << "# Number of images: " << images.size() << ", mean observations per image: " << mean
      << "\n";
  for (const auto& [id, image] : images) {
    GTH_USER_CHECK(!image.name.empty()) << label << ": image " << id << ": empty name";
    GTH_USER_CHECK(TextFormatAcceptsName(image.name))
        << label << ": image " << id << ": name '" << image.name
        << "' contains whitespace or a NUL byte, which the text format cannot hold";
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    out << id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
        << " " << t.y() << " " << t.z() << " " << image.camera_id << " " << image.name << "\n";
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      const Point2D& p = image.points2D[k];
      if (k > 0) out << " ";
      out << p.xy.x() << " " << p.xy.y() << " ";
      if (p.point3D_id == kInvalidPoint3DId) {
        out << "-1";
      } else {
        out << p.point3D_id;
      }
    }
    out << "\n";
  }
}

void SerializePoints3DText(std::ostream& out, const std::map<point3D_t, Point3D>& points) {
  TextFormatGuard guard(out);
  uint64_t observations = 0;
  for (const auto& [id, point] : points) observations += point.track.size();
  double mean = points.empty() ? 0.0
                               : static_cast<double>(observations) /
                                     static_cast<double>(points.size());
  out << "# 3D point list with one line of data per point:\n"
      << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      << "# Number of points: " << points.size() << ", mean track length: " << mean << "\n";
  for (const auto& [id, point] : points) {
    out << id << " " << point.xyz.x() << " " << point.xyz.y() << " " << point.xyz.z() << " "
        << static_cast<int>(point.color[0]) << " " << static_cast<int>(point.color[1]) << " "
        << static_cast<int>(point.color[2]) << " " << point.error;
    for (const TrackElement& el : point.track) {
      out << " " << el.image_id << " " << el.point2D_idx;
    }
    out << "\n";
  }
}

template <typename Fn>
void WriteTextAtomic(const std::string& path, Fn serialize) {
  std::ostringstream ss;
  serialize(ss);
  WriteTextFileAtomic(path, ss.str());
}

std::ifstream OpenText(const std::string& path) {
  CheckRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  GTH_USER_CHECK(in) << path << ": cannot open for reading (" << std::strerror(errno) << ")";
  return in;
}

}  // namespace

// ------------------------------------------------------------------------------------------
// Public per-file API.

std::map<camera_t, Camera> ReadCamerasBinary(std::istream& in, const std::string& label) {
  return ParseCamerasBinary(ReadAll(in, label), label);
}
std::map<camera_t, Camera> ReadCamerasBinary(const std::string& path) {
  return ParseCamerasBinary(ReadFileBytes(path), path);
}
std::map<camera_t, Camera> ReadCamerasText(std::istream& in, const std::string& label) {
  return ParseCamerasText(in, label);
}
std::map<camera_t, Camera> ReadCamerasText(const std::string& path) {
  std::ifstream in = OpenText(path);
  return ParseCamerasText(in, path);
}
void WriteCamerasBinary(std::ostream& out, const std::map<camera_t, Camera>& cameras) {
  WriteStream(out, SerializeCamerasBinary(cameras, "<stream>"));
}
void WriteCamerasBinary(const std::string& path, const std::map<camera_t, Camera>& cameras) {
  std::string bytes = SerializeCamerasBinary(cameras, path);
  WriteFileAtomic(path, bytes.data(), bytes.size());
}
void WriteCamerasText(std::ostream& out, const std::map<camera_t, Camera>& cameras) {
  SerializeCamerasText(out, cameras, "<stream>");
  GTH_USER_CHECK(out) << "<stream>: write failed";
}
void WriteCamerasText(const std::string& path, const std::map<camera_t, Camera>& cameras) {
  WriteTextAtomic(path, [&](std::ostream& out) { SerializeCamerasText(out, cameras, path); });
}

std::map<image_t, Image> ReadImagesBinary(std::istream& in, const std::string& label) {
  return ParseImagesBinary(ReadAll(in, label), label);
}
std::map<image_t, Image> ReadImagesBinary(const std::string& path) {
  return ParseImagesBinary(ReadFileBytes(path), path);
}
std::map<image_t, Image> ReadImagesText(std::istream& in, const std::string& label) {
  return ParseImagesText(in, label);
}
std::map<image_t, Image> ReadImagesText(const std::string& path) {
  std::ifstream in = OpenText(path);
  return ParseImagesText(in, path);
}
void WriteImagesBinary(std::ostream& out, const std::map<image_t, Image>& images) {
  WriteStream(out, SerializeImagesBinary(images, "<stream>"));
}
void WriteImagesBinary(const std::string& path, const std::map<image_t, Image>& images) {
  std::string bytes = SerializeImagesBinary(images, path);
  WriteFileAtomic(path, bytes.data(), bytes.size());
}
void WriteImagesText(std::ostream& out, const std::map<image_t, Image>& images) {
  SerializeImagesText(out, images, "<stream>");
  GTH_USER_CHECK(out) << "<stream>: write failed";
}
void WriteImagesText(const std::string& path, const std::map<image_t, Image>& images) {
  WriteTextAtomic(path, [&](std::ostream& out) { SerializeImagesText(out, images, path); });
}

std::map<point3D_t, Point3D> ReadPoints3DBinary(std::istream& in, const std::string& label) {
  return ParsePoints3DBinary(ReadAll(in, label), label);
}
std::map<point3D_t, Point3D> ReadPoints3DBinary(const std::string& path) {
  return ParsePoints3DBinary(ReadFileBytes(path), path);
}
std::map<point3D_t, Point3D> ReadPoints3DText(std::istream& in, const std::string& label) {
  return ParsePoints3DText(in, label);
}
std::map<point3D_t, Point3D> ReadPoints3DText(const std::string& path) {
  std::ifstream in = OpenText(path);
  return ParsePoints3DText(in, path);
}
void WritePoints3DBinary(std::ostream& out, const std::map<point3D_t, Point3D>& points3D) {
  WriteStream(out, SerializePoints3DBinary(points3D));
}
void WritePoints3DBinary(const std::string& path, const std::map<point3D_t, Point3D>& points3D) {
  std::string bytes = SerializePoints3DBinary(points3D);
  WriteFileAtomic(path, bytes.data(), bytes.size());
}
void WritePoints3DText(std::ostream& out, const std::map<point3D_t, Point3D>& points3D) {
  SerializePoints3DText(out, points3D);
  GTH_USER_CHECK(out) << "<stream>: write failed";
}
void WritePoints3DText(const std::string& path, const std::map<point3D_t, Point3D>& points3D) {
  WriteTextAtomic(path, [&](std::ostream& out) { SerializePoints3DText(out, points3D); });
}

// ------------------------------------------------------------------------------------------
// Whole models.

std::string CamerasFileName(Format format) {
  return format == Format::kBinary ? "cameras.bin" : "cameras.txt";
}
std::string ImagesFileName(Format format) {
  return format == Format::kBinary ? "images.bin" : "images.txt";
}
std::string Points3DFileName(Format format) {
  return format == Format::kBinary ? "points3D.bin" : "points3D.txt";
}

namespace {
// The model's files of `format` in `dir`: cameras and images, and points3D unless `points` is
// false.
bool HasModel(const fs::path& dir, Format format, bool points = true) {
  std::error_code ec;
  return fs::is_regular_file(dir / CamerasFileName(format), ec) &&
         fs::is_regular_file(dir / ImagesFileName(format), ec) &&
         (!points || fs::is_regular_file(dir / Points3DFileName(format), ec));
}
}  // namespace

std::optional<Format> DetectModelFormat(const std::string& dir) {
  if (HasModel(dir, Format::kBinary)) return Format::kBinary;
  if (HasModel(dir, Format::kText)) return Format::kText;
  return std::nullopt;
}

Reconstruction ReadReconstruction(const std::string& dir) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(dir, ec)) << dir << ": not a folder";
  std::optional<Format> format = DetectModelFormat(dir);
  if (!format) {
    std::string found;
    for (Format f : {Format::kBinary, Format::kText}) {
      for (const std::string& name : {CamerasFileName(f), ImagesFileName(f), Points3DFileName(f)}) {
        if (fs::exists(fs::path(dir) / name, ec)) found += (found.empty() ? "" : ", ") + name;
      }
    }
    GTH_FAIL() << dir << ": no COLMAP model (needs cameras, images and points3D, all .bin or all "
               << ".txt; found " << (found.empty() ? std::string("none") : found) << ")";
  }
  fs::path d(dir);
  std::string cameras_path = (d / CamerasFileName(*format)).string();
  std::string images_path = (d / ImagesFileName(*format)).string();
  std::string points_path = (d / Points3DFileName(*format)).string();
  Reconstruction rec;
  if (*format == Format::kBinary) {
    rec.cameras = ReadCamerasBinary(cameras_path);
    rec.images = ReadImagesBinary(images_path);
    rec.points3D = ReadPoints3DBinary(points_path);
  } else {
    rec.cameras = ReadCamerasText(cameras_path);
    rec.images = ReadImagesText(images_path);
    rec.points3D = ReadPoints3DText(points_path);
  }
  std::vector<ModelProblem> problems = ValidateReconstruction(rec);
  if (!problems.empty()) {
    const ModelProblem& first = problems.front();
    const std::string& file = first.where == ModelProblem::Where::kCameras  ? cameras_path
                              : first.where == ModelProblem::Where::kImages ? images_path
                                                                            : points_path;
    std::string more = problems.size() > 1
                           ? " (and " + std::to_string(problems.size() - 1) +
                                 (problems.size() >= 100 ? "+" : "") + " more problems)"
                           : "";
    GTH_FAIL() << file << ": inconsistent model: " << first.message << more;
  }
  return rec;
}

Reconstruction ReadCamerasAndImages(const std::string& dir) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(dir, ec)) << dir << ": not a folder";
  const fs::path d(dir);
  const bool binary = HasModel(d, Format::kBinary, false);
  GTH_USER_CHECK(binary || HasModel(d, Format::kText, false))
      << dir << ": no COLMAP model (needs cameras and images, both .bin or both .txt)";
  const Format format = binary ? Format::kBinary : Format::kText;
  const std::string cameras = (d / CamerasFileName(format)).string();
  const std::string images = (d / ImagesFileName(format)).string();
  Reconstruction rec;
  rec.cameras = binary ? ReadCamerasBinary(cameras) : ReadCamerasText(cameras);
  rec.images = binary ? ReadImagesBinary(images) : ReadImagesText(images);
  for (auto& [id, image] : rec.images) {
    image.points2D.clear();  // their points are not read
    GTH_USER_CHECK(rec.cameras.count(image.camera_id))
        << images << ": image " << id << " '" << image.name << "' names camera " << image.camera_id
        << ", which " << cameras << " does not hold";
  }
  return rec;
}

void WriteReconstruction(const std::string& dir, const Reconstruction& rec, Format format) {
  std::vector<ModelProblem> problems = ValidateReconstruction(rec, 1);
  GTH_USER_CHECK(problems.empty()) << dir << ": refusing to write an inconsistent model: "
                                   << problems.front().message;
  std::error_code ec;
  fs::create_directories(dir, ec);
  GTH_USER_CHECK(fs::is_directory(dir, ec)) << dir << ": cannot create the model folder";
  if (format == Format::kText && HasModel(dir, Format::kBinary)) {
    GTH_LOG(kWarning) << dir << ": also holds a binary model, which ReadReconstruction reads "
                      << "instead of the text model written now";
  }
  fs::path d(dir);
  const std::string cameras_path = (d / CamerasFileName(format)).string();
  const std::string images_path = (d / ImagesFileName(format)).string();
  const std::string points_path = (d / Points3DFileName(format)).string();
  // Everything is serialised before the first file is replaced, so that only an I/O failure
  // can leave the folder with some files new and some old.
  std::string cameras, images, points;
  if (format == Format::kBinary) {
    cameras = SerializeCamerasBinary(rec.cameras, cameras_path);
    images = SerializeImagesBinary(rec.images, images_path);
    points = SerializePoints3DBinary(rec.points3D);
  } else {
    std::ostringstream c, i, p;
    SerializeCamerasText(c, rec.cameras, cameras_path);
    SerializeImagesText(i, rec.images, images_path);
    SerializePoints3DText(p, rec.points3D);
    cameras = c.str();
    images = i.str();
    points = p.str();
  }
  WriteFileAtomic(cameras_path, cameras.data(), cameras.size());
  WriteFileAtomic(images_path, images.data(), images.size());
  WriteFileAtomic(points_path, points.data(), points.size());
}

void WritePly(const std::string& path, const Reconstruction& rec, PlyCoordinates coordinates) {
  const bool dbl = coordinates == PlyCoordinates::kDouble;
  const char* type = dbl ? "double" : "float";
  std::string out = std::string("ply\nformat binary_little_endian 1.0\n") + "element vertex " +
                    std::to_string(rec.points3D.size()) + "\nproperty " + type + " x\nproperty " +
                    type + " y\nproperty " + type +
                    " z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                    "end_header\n";
  out.reserve(out.size() + rec.points3D.size() * (dbl ? 27 : 15));
  for (const auto& [id, point] : rec.points3D) {
    for (int k = 0; k < 3; ++k) {
      if (dbl) {
        PutF64(out, point.xyz[k]);
      } else {
        PutF32(out, static_cast<float>(point.xyz[k]));
      }
    }
    for (int k = 0; k < 3; ++k) PutU8(out, point.color[k]);
  }
  WriteFileAtomic(path, out.data(), out.size());
}

}  // namespace gth::colmap
