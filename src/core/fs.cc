#include "core/fs.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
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
  GTH_USER_CHECK(fd >= 0) << path << ": cannot create (" << DescribeWriteError(errno) << ")";
  // The first error of the writes, the fsync and the close: a file system that allocates late
  // (NFS, ext4's delayed allocation) may report a full disk only at the last two.
  int err = 0;
  const char* p = static_cast<const char*>(data);
  for (size_t left = size; left > 0;) {
    ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      err = n < 0 ? errno : ENOSPC;  // a write of nothing: no room
      break;
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (err == 0 && ::fsync(fd) != 0) err = errno;
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) {
    ::unlink(tmp.c_str());
    GTH_FAIL() << path << ": write failed (" << DescribeWriteError(err) << ")";
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    err = errno;
    ::unlink(tmp.c_str());
    GTH_FAIL() << path << ": cannot rename into place (" << DescribeWriteError(err) << ")";
  }
}

void WriteTextFileAtomic(const std::string& path, const std::string& text) {
  WriteFileAtomic(path, text.data(), text.size());
}

std::string DescribeWriteError(int err) {
  const std::string what = std::strerror(err);
  if (err == ENOSPC || err == EDQUOT) return what + ": free some disk space";
  if (err == EFBIG) return what + ": over this process's file-size limit (ulimit -f)";
  return what;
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

// Single quotes for a POSIX shell, whatever the path holds (a ' becomes '\'').
std::string ShellQuoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// The pid in a staging folder's name, ".<name>.tmp-<pid>" (or with ".old" after it when `old`),
// as StagedDirectory writes it; 0 for any other name, which is never touched.
long StagingPid(const std::string& entry, const std::string& prefix, bool old) {
  if (entry.size() <= prefix.size() || entry.compare(0, prefix.size(), prefix) != 0) return 0;
  std::string digits = entry.substr(prefix.size());
  if (old) {
    if (digits.size() <= 4 || digits.compare(digits.size() - 4, 4, ".old") != 0) return 0;
    digits.resize(digits.size() - 4);
  }
  // std::to_string's spelling only: no sign, no leading zero, within a pid_t.
  if (digits.empty() || digits.size() > 9 || digits[0] == '0') return 0;
  for (char c : digits)
    if (c < '0' || c > '9') return 0;
  return std::stol(digits);
}

bool ProcessAlive(long pid) { return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM; }

// "a, b, c, ..." of the first three names.
std::string FirstNames(const std::vector<fs::path>& paths) {
  std::string list;
  for (size_t i = 0; i < paths.size() && i < 3; ++i)
    list += (i ? ", " : "") + paths[i].filename().string();
  return list + (paths.size() > 3 ? ", ..." : "");
}

// The staging folders that earlier runs for the same output left (".<name>.tmp-<pid>[.old]"):
// those of live processes are named; those of killed ones are named in one line with the command
// that removes them, or removed when `overwrite` (the user asked to replace this output). A
// ".old" folder may be the only copy of a previous output: only ever named.
void HandleStaleStaging(const fs::path& parent,
                        const fs::path& final_path,
                        const std::string& name,
                        bool overwrite) {
  const std::string prefix = "." + name + ".tmp-";
  std::vector<std::pair<long, fs::path>> dead;
  std::error_code ec;
  for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    std::error_code type_ec;
    if (it->symlink_status(type_ec).type() != fs::file_type::directory) continue;
    const long pid = StagingPid(entry, prefix, false), old_pid = StagingPid(entry, prefix, true);
    if (pid == ::getpid() || old_pid == ::getpid() || (pid == 0 && old_pid == 0)) continue;
    if (ProcessAlive(pid ? pid : old_pid))
      GTH_LOG(kWarning) << it->path().string() << ": another process (pid " << (pid ? pid : old_pid)
                        << ") is writing the same output folder now";
    else if (old_pid)
      GTH_LOG(kWarning)
          << it->path().string() << ": the previous output folder, which an earlier run (process "
          << old_pid << ", now gone) was replacing when it was killed; move it back or remove it";
    else
      dead.emplace_back(pid, it->path());
  }
  std::sort(dead.begin(), dead.end());  // by pid: the order the runs started, mostly
  std::vector<fs::path> removed, kept;
  for (const auto& [dead_pid, p] : dead) {
    // Killed between Commit()'s two renames: this one is the finished output, beside ".old".
    if (fs::exists(p.string() + ".old", ec)) {
      GTH_LOG(kWarning) << p.string() << ": the finished output of an earlier run that was killed "
                        << "while it replaced " << final_path.string() << " (the previous one is "
                        << p.filename().string() << ".old beside it); move one of them to "
                        << final_path.string();
      continue;
    }
    std::error_code remove_ec;
    if (overwrite) fs::remove_all(p, remove_ec);
    (overwrite && !remove_ec ? removed : kept).push_back(p);
  }
  const auto folders = [](size_t n) {
    return std::to_string(n) + (n == 1 ? " folder" : " folders");
  };
  if (!removed.empty())
    GTH_LOG(kWarning) << final_path.string() << ": removed " << folders(removed.size())
                      << " of unfinished output left by earlier runs that were killed: "
                      << FirstNames(removed);
  if (!kept.empty()) {
    std::string command = "rm -r";
    for (const fs::path& p : kept) command += " " + ShellQuoted(p.string());
    GTH_LOG(kWarning) << final_path.string() << ": " << folders(kept.size())
                      << " of unfinished output left by earlier runs that were killed (their "
                      << "processes are gone), not used: remove them with " << command;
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
  HandleStaleStaging(parent, final_, name, overwrite);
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
