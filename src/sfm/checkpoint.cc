#include "sfm/checkpoint.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "core/check.h"
#include "core/fs.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "core/parallel.h"

namespace fs = std::filesystem;

namespace gth::sfm {

uint64_t Fnv1a(const void* data, size_t size, uint64_t h) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

std::string FileDigest(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  GTH_USER_CHECK(in) << path << ": cannot open for reading";
  in.seekg(0, std::ios::end);
  const int64_t size = static_cast<int64_t>(in.tellg());
  uint64_t h = Fnv1a(&size, sizeof(size));
  std::vector<char> buf;
  auto hash_at = [&](int64_t offset, int64_t n) {
    n = std::max<int64_t>(0, std::min(n, size - offset));
    buf.resize(static_cast<size_t>(n));
    in.seekg(offset);
    in.read(buf.data(), n);
    GTH_USER_CHECK(in) << path << ": read failed";
    h = Fnv1a(buf.data(), buf.size(), h);
  };
  hash_at(0, int64_t{1} << 20);
  for (int i = 0; i < 16; ++i) hash_at(size / 16 * i + size / 32, 64 << 10);
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

fs::path CheckpointDirFor(const std::string& output_dir) {
  fs::path out(output_dir);
  if (!out.has_filename()) out = out.parent_path();  // "out/" names out
  const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  return parent / ("." + out.filename().string() + ".checkpoint");
}

namespace {

constexpr char kMagic[8] = {'G', 'T', 'H', 'F', 'R', 'M', '0', '2'};

template <typename T>
void Put(std::string* out, const T& v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

// Reads from a byte range with bounds checks, naming the file on any overrun.
class Reader {
 public:
  Reader(const std::string& bytes, const std::string& label) : b_(bytes), label_(label) {}
  template <typename T>
  T Get() {
    T v;
    Bytes(&v, sizeof(T));
    return v;
  }
  void Bytes(void* dst, size_t n) {
    GTH_USER_CHECK(n <= b_.size() - pos_) << label_ << ": truncated checkpoint file";
    std::memcpy(dst, b_.data() + pos_, n);
    pos_ += n;
  }
  size_t pos() const { return pos_; }

 private:
  const std::string& b_;
  const std::string& label_;
  size_t pos_ = 0;
};

}  // namespace

FrameCheckpoint::FrameCheckpoint(fs::path dir, const nlohmann::json& manifest, bool resume, bool owner)
    : dir_(std::move(dir)), owner_(owner) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  GTH_USER_CHECK(!ec) << dir_.string() << ": cannot create the checkpoint folder (" << ec.message() << ")";
  if (!owner_) return;
  const std::string lock = (dir_ / "lock").string();
  lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  GTH_USER_CHECK(lock_fd_ >= 0) << lock << ": cannot open (" << std::strerror(errno) << ")";
  GTH_USER_CHECK(::flock(lock_fd_, LOCK_EX | LOCK_NB) == 0)
      << dir_.string() << ": another gth-sfm run is writing this output now (wait for it, or pick another -o)";
  RemovePartialWrites();  // a killed run's half-written frames
  const fs::path path = dir_ / "manifest.json";
  std::string why;
  if (fs::exists(path)) {
    nlohmann::json old;
    try {
      old = nlohmann::json::parse(ReadTextFile(path.string()));
    } catch (const std::exception&) {
      why = "its manifest is unreadable";
    }
    if (why.empty() && !resume) why = "--no-resume";
    for (const char* key : {"format", "weights", "options", "images"})
      if (why.empty() && old.value(key, nlohmann::json()) != manifest.value(key, nlohmann::json()))
        why = std::string("the ") + key + " changed";
  }
  int kept = CountFrames();
  if (!why.empty() && kept > 0) {
    GTH_LOG(kWarning) << dir_.string() << ": not resuming " << kept << " finished frame(s): " << why
                      << "; computing every frame again";
    ClearFrames();
  } else if (kept > 0) {
    kept -= RemoveDamagedFrames();
    GTH_LOG(kInfo) << dir_.string() << ": resuming, " << kept << " frame(s) already finished";
  }
  KeepOnInterrupt(dir_, "the finished frames: the same command resumes");
  nlohmann::json m = manifest;
  if (why.empty() && fs::exists(path)) m["anchors"] = nlohmann::json::parse(ReadTextFile(path.string())).value("anchors", nlohmann::json());
  WriteTextFileAtomic(path.string(), m.dump(1) + "\n");
}

FrameCheckpoint::~FrameCheckpoint() {
  if (lock_fd_ >= 0) ::close(lock_fd_);
  if (owner_) ForgetOnInterrupt(dir_);
}

bool FrameCheckpoint::MatchAnchors(const std::vector<int>& anchors) {
  const fs::path path = dir_ / "manifest.json";
  nlohmann::json m = nlohmann::json::parse(ReadTextFile(path.string()));
  const bool same = m.value("anchors", nlohmann::json()) == nlohmann::json(anchors);
  if (!same && !m.value("anchors", nlohmann::json()).is_null() && CountFrames() > 0) {
    GTH_LOG(kWarning) << dir_.string() << ": not resuming " << CountFrames()
                      << " finished frame(s): the anchors changed; computing every frame again";
    ClearFrames();
  }
  m["anchors"] = anchors;
  WriteTextFileAtomic(path.string(), m.dump(1) + "\n");
  return same;
}

fs::path FrameCheckpoint::FramePath(int frame) const {
  char name[32];
  std::snprintf(name, sizeof(name), "frame_%06d.bin", frame);
  return dir_ / name;
}

bool FrameCheckpoint::Has(int frame) const { return fs::exists(FramePath(frame)); }

int FrameCheckpoint::CountFrames() const {
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    n += name.rfind("frame_", 0) == 0 && e.path().extension() == ".bin";
  }
  return n;
}

void FrameCheckpoint::ClearFrames() const {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec))
    if (e.path().filename().string().rfind("frame_", 0) == 0) fs::remove(e.path(), ec);
}

int FrameCheckpoint::RemoveDamagedFrames() const {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("frame_", 0) == 0 && e.path().extension() == ".bin") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  // Each file read and checked as the model builder will read it (a few GB at 1,000 frames:
  // seconds, against the minutes each frame took to compute).
  std::vector<std::string> problems(files.size());
  ParallelFor(static_cast<int64_t>(files.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const std::string name = files[i].filename().string();
      try {
        Load(std::stoi(name.substr(6)));
      } catch (const std::exception& error) {
        // The reason without the path that starts it ("<path>: checksum mismatch ...").
        std::string what = error.what();
        const std::string prefix = files[i].string() + ": ";
        if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
        problems[i] = name + " (" + what + ")";
      }
    }
  });
  std::vector<std::string> damaged;
  for (size_t i = 0; i < files.size(); ++i) {
    if (problems[i].empty()) continue;
    damaged.push_back(problems[i]);
    fs::remove(files[i], ec);
  }
  if (!damaged.empty()) {
    std::string list;
    for (size_t i = 0; i < damaged.size() && i < 3; ++i) list += (i ? ", " : "") + damaged[i];
    if (damaged.size() > 3) list += ", ...";
    GTH_LOG(kWarning) << dir_.string() << ": " << damaged.size() << " finished frame file(s) damaged since they "
                      << "were written, computed again: " << list;
  }
  return static_cast<int>(damaged.size());
}

void FrameCheckpoint::RemovePartialWrites() const {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) fs::remove(e.path(), ec);
}

// File: magic, frame (int32), array count (int32), per array its name (uint16 length, bytes),
// rank (int32) and dimensions (int64 each); then the arrays' floats in that order; then the
// FNV-1a of everything before.
void FrameCheckpoint::Save(const FrameRecord& frame) {
  std::string bytes(kMagic, sizeof(kMagic));
  Put(&bytes, static_cast<int32_t>(frame.frame));
  int32_t count = 0;
  for (const auto& [name, t] : frame.arrays) count += t.numel() > 0;
  Put(&bytes, count);
  for (const auto& [name, t] : frame.arrays) {
    if (t.numel() == 0) continue;
    Put(&bytes, static_cast<uint16_t>(name.size()));
    bytes += name;
    Put(&bytes, static_cast<int32_t>(t.ndim()));
    for (int d = 0; d < t.ndim(); ++d) Put(&bytes, static_cast<int64_t>(t.dim(d)));
  }
  for (const auto& [name, t] : frame.arrays)
    bytes.append(reinterpret_cast<const char*>(t.data()), sizeof(float) * t.numel());
  Put(&bytes, Fnv1a(bytes.data(), bytes.size()));
  // A failed write (a full disk) leaves no partial file for a resume to trip on.
  WriteFileAtomic(FramePath(frame.frame).string(), bytes.data(), bytes.size());
}

FrameRecord FrameCheckpoint::Load(int frame) const {
  const std::string label = FramePath(frame).string();
  const std::string bytes = ReadTextFile(label);
  GTH_USER_CHECK(bytes.size() >= sizeof(kMagic) + 8 + 8 && std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) == 0)
      << label << ": not a gth-sfm frame checkpoint";
  // The header first, so that a file cut short says so (its checksum would fail too).
  Reader r(bytes, label);
  char magic[sizeof(kMagic)];
  r.Bytes(magic, sizeof(magic));
  FrameRecord out;
  out.frame = r.Get<int32_t>();
  GTH_USER_CHECK(out.frame == frame) << label << ": holds frame " << out.frame;
  const int32_t count = r.Get<int32_t>();
  GTH_USER_CHECK(count >= 0 && count <= 64) << label << ": bad array count " << count;
  std::vector<std::pair<std::string, Shape>> shapes;
  int64_t floats = 0;
  for (int32_t i = 0; i < count; ++i) {
    std::string name(r.Get<uint16_t>(), '\0');
    r.Bytes(name.data(), name.size());
    const int32_t ndim = r.Get<int32_t>();
    GTH_USER_CHECK(ndim >= 1 && ndim <= 4) << label << ": bad array rank " << ndim;
    Shape shape;
    int64_t numel = 1;
    for (int d = 0; d < ndim; ++d) {
      const int64_t n = r.Get<int64_t>();
      GTH_USER_CHECK(n > 0 && n <= (int64_t{1} << 31) && numel <= (int64_t{1} << 40) / n) << label << ": bad array size";
      numel *= n;
      shape.push_back(n);
    }
    floats += numel;
    GTH_USER_CHECK(floats <= (int64_t{1} << 40)) << label << ": bad array size";
    shapes.emplace_back(std::move(name), std::move(shape));
  }
  const uint64_t expected = r.pos() + sizeof(float) * static_cast<uint64_t>(floats) + 8;
  GTH_USER_CHECK(bytes.size() >= expected)
      << label << ": cut short (" << bytes.size() << " of " << expected << " bytes)";
  GTH_USER_CHECK(bytes.size() == expected) << label << ": trailing bytes";
  uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
  GTH_USER_CHECK(stored == Fnv1a(bytes.data(), bytes.size() - 8)) << label << ": checksum mismatch (a damaged file)";
  for (auto& [name, shape] : shapes) {
    Tensor t = Tensor::Empty(shape);
    r.Bytes(t.data(), sizeof(float) * t.numel());
    GTH_USER_CHECK(out.arrays.emplace(name, std::move(t)).second) << label << ": array " << name << " twice";
  }
  return out;
}

void FrameCheckpoint::Remove() {
  ForgetOnInterrupt(dir_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
  lock_fd_ = -1;
  std::error_code ec;
  fs::remove_all(dir_, ec);
  if (ec) GTH_LOG(kWarning) << dir_.string() << ": cannot remove the checkpoint folder (" << ec.message() << ")";
}

}  // namespace gth::sfm
