#include "core/fs.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "core/check.h"
#include "core/interrupt.h"
#include "core/log.h"

namespace fs = std::filesystem;

namespace gth {

void WriteFileAtomic(const std::string& path, const void* data, size_t size) {
  std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  GTH_USER_CHECK(fd >= 0) << path << ": cannot create (" << std::strerror(errno) << ")";
  const char* p = static_cast<const char*>(data);
  size_t left = size;
  while (left > 0) {
    ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      GTH_FAIL() << path << ": write failed (" << std::strerror(err) << ")";
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    GTH_FAIL() << path << ": write failed (" << std::strerror(errno) << ")";
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    int err = errno;
    ::unlink(tmp.c_str());
    GTH_FAIL() << path << ": cannot rename into place (" << std::strerror(err) << ")";
  }
}

void WriteTextFileAtomic(const std::string& path, const std::string& text) {
  WriteFileAtomic(path, text.data(), text.size());
}

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  GTH_USER_CHECK(in) << path << ": cannot open for reading";
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

namespace {

// Absolute, symbolic links resolved, without a trailing separator.
fs::path Resolved(const fs::path& p, std::error_code& ec) {
  fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
  while (!r.has_filename() && r.has_relative_path()) r = r.parent_path();
  return r;
}

// Whether `a` is `b` or one of its ancestors.
bool IsSameOrAncestor(const fs::path& a, const fs::path& b) {
  auto bi = b.begin();
  for (auto ai = a.begin(); ai != a.end(); ++ai, ++bi)
    if (bi == b.end() || *ai != *bi) return false;
  return true;
}

// Names the staging folders of earlier runs for the same output (".<name>.tmp-<pid>[.old]").
void WarnAboutStaleStaging(const fs::path& parent, const std::string& name) {
  const std::string prefix = "." + name + ".tmp-";
  std::error_code ec;
  for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    if (entry.compare(0, prefix.size(), prefix) != 0) continue;
    const long pid = std::strtol(entry.c_str() + prefix.size(), nullptr, 10);
    if (pid <= 0 || pid == ::getpid()) continue;
    const bool alive = ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
    if (alive)
      GTH_LOG(kWarning) << it->path().string() << ": another process (pid " << pid
                        << ") is writing the same output folder now";
    else if (entry.size() > 4 && entry.compare(entry.size() - 4, 4, ".old") == 0)
      GTH_LOG(kWarning) << it->path().string() << ": the previous output folder, which an earlier run (process " << pid
                        << ", now gone) was replacing when it was killed; move it back or remove it";
    else
      GTH_LOG(kWarning) << it->path().string() << ": unfinished output of an earlier run that was killed (process "
                        << pid << " is gone); it is not used: remove it with rm -r '" << it->path().string() << "'";
  }
}

}  // namespace

void RefuseOutputOverInputs(const fs::path& output, const std::vector<fs::path>& inputs) {
  std::error_code ec;
  const fs::path out = Resolved(output, ec);
  GTH_USER_CHECK(!ec) << output.string() << ": cannot resolve the output path (" << ec.message() << ")";
  const fs::path cwd = Resolved(fs::current_path(ec), ec);
  GTH_USER_CHECK(ec || !IsSameOrAncestor(out, cwd))
      << output.string() << ": the output folder is the current folder or contains it; replacing it would delete "
      << "it: name a new folder";
  for (const fs::path& in : inputs) {
    if (in.empty() || !fs::exists(in, ec)) continue;
    const fs::path resolved = Resolved(in, ec);
    GTH_USER_CHECK(ec || !IsSameOrAncestor(out, resolved))
        << output.string() << ": the output folder is, or contains, the input " << in.string()
        << "; replacing it would delete the input: name another output folder";
  }
}

StagedDirectory::StagedDirectory(const fs::path& final_path, bool overwrite, const std::vector<fs::path>& inputs)
    : final_(final_path.lexically_normal()), overwrite_(overwrite) {
  while (!final_.has_filename() && final_.has_relative_path()) final_ = final_.parent_path();  // "out/"
  GTH_USER_CHECK(!final_.empty() && final_.has_relative_path() && final_.filename() != "." && final_.filename() != "..")
      << "'" << final_path.string() << "': not a usable output folder name";
  RefuseOutputOverInputs(final_, inputs);
  std::error_code ec;
  GTH_USER_CHECK(overwrite || !fs::exists(final_, ec))
      << final_.string() << ": output folder already exists (pass --overwrite to replace it)";
  const fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
  if (!fs::exists(parent, ec)) {
    fs::create_directories(parent, ec);
    GTH_USER_CHECK(!ec) << parent.string() << ": cannot create (" << ec.message() << ")";
  }
  const std::string name = final_.filename().string();
  WarnAboutStaleStaging(parent, name);
  staging_ = parent / ("." + name + ".tmp-" + std::to_string(::getpid()));
  RemoveOnInterrupt(staging_);
  fs::remove_all(staging_, ec);
  fs::create_directories(staging_, ec);
  GTH_USER_CHECK(!ec) << staging_.string() << ": cannot create (" << ec.message() << ")";
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
  ForgetOnInterrupt(staging_);
}

void StagedDirectory::Commit() {
  GTH_CHECK(!committed_);
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  std::error_code ec;
  if (fs::exists(final_, ec)) {
    GTH_USER_CHECK(overwrite_) << final_.string() << ": output folder appeared while running";
    // Move the old folder aside first so that a failure never leaves neither.
    fs::path old = staging_.string() + ".old";
    fs::rename(final_, old, ec);
    GTH_USER_CHECK(!ec) << final_.string() << ": cannot replace (" << ec.message() << ")";
    fs::rename(staging_, final_, ec);
    if (ec) {
      fs::rename(old, final_);
      GTH_FAIL() << final_.string() << ": cannot move output into place (" << ec.message() << ")";
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(staging_, final_, ec);
    GTH_USER_CHECK(!ec) << final_.string() << ": cannot move output into place (" << ec.message()
                        << ")";
  }
  committed_ = true;
  ForgetOnInterrupt(staging_);
}

TempDirectory::TempDirectory(const std::string& prefix) {
  const char* base = std::getenv("TMPDIR");
  std::string templ = std::string(base && *base ? base : "/tmp") + "/" + prefix + "-XXXXXX";
  std::vector<char> buf(templ.begin(), templ.end());
  buf.push_back('\0');
  GTH_USER_CHECK(::mkdtemp(buf.data()) != nullptr)
      << templ << ": cannot create a temporary folder (" << std::strerror(errno) << ")";
  path_ = buf.data();
}

TempDirectory::~TempDirectory() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

}  // namespace gth
