#include "core/log.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <map>
#include <mutex>

namespace gth {

namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_mutex;
}  // namespace

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }

void LogMessage(LogLevel level, const std::string& text) {
  if (static_cast<int>(level) > g_level.load()) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  const char* prefix = level == LogLevel::kWarning ? "warning: " : "";
  std::fprintf(stderr, "%s%s\n", prefix, text.c_str());
}

std::vector<std::vector<Notice>> GroupByKind(const std::vector<Notice>& notices) {
  std::vector<std::vector<Notice>> groups;
  std::map<std::string, size_t> group_of;
  for (const Notice& n : notices) {
    const auto [it, added] = group_of.emplace(n.kind, groups.size());
    if (added) groups.emplace_back();
    groups[it->second].push_back(n);
  }
  return groups;
}

std::string GroupLine(const std::vector<Notice>& group, const std::string& where) {
  if (group.size() == 1) return group[0].text;
  constexpr size_t kNamed = 5;
  std::string named;
  size_t shown = 0;
  for (const Notice& n : group) {
    if (n.subject.empty()) continue;
    if (shown == kNamed) {
      named += ", ...";
      break;
    }
    named += (shown++ ? ", " : "") + n.subject;
  }
  return group[0].kind + ": " + std::to_string(group.size()) + (named.empty() ? " times" : " (" + named + ")") +
         ", each in " + where;
}

void LogGrouped(LogLevel level, const std::vector<Notice>& notices, const std::string& where) {
  for (const std::vector<Notice>& group : GroupByKind(notices)) LogMessage(level, GroupLine(group, where));
}

std::string CaptureStderr(const std::function<void()>& fn) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fflush(stderr);
  struct Fd {  // closed on every way out, exceptions included
    int fd;
    ~Fd() {
      if (fd >= 0) ::close(fd);
    }
  };
  const Fd saved{::dup(2)}, file{::memfd_create("gth-stderr", MFD_CLOEXEC)};
  if (saved.fd < 0 || file.fd < 0 || ::dup2(file.fd, 2) < 0) {  // no capture: run as is
    fn();
    return "";
  }
  struct Restore {
    int saved;
    ~Restore() {
      std::fflush(stderr);
      ::dup2(saved, 2);
    }
  };
  {
    const Restore restore{saved.fd};
    fn();
  }
  std::string text(static_cast<size_t>(std::clamp<off_t>(::lseek(file.fd, 0, SEEK_CUR), 0, 1 << 20)), '\0');
  const ssize_t n = text.empty() ? 0 : ::pread(file.fd, text.data(), text.size(), 0);
  text.resize(n > 0 ? static_cast<size_t>(n) : 0);
  return text;
}

Progress::Progress(std::string stage, int64_t total)
    : stage_(std::move(stage)), total_(total), tty_(::isatty(2) != 0) {
  start_ = last_print_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (!finished_ && done_ > 0 && tty_ && GetLogLevel() >= LogLevel::kInfo) std::fprintf(stderr, "\n");
}

void Progress::Update(int64_t done) {
  done_ = done;
  auto now = std::chrono::steady_clock::now();
  double since = std::chrono::duration<double>(now - last_print_).count();
  if (since < (tty_ ? 0.25 : 5.0)) return;
  // Off a terminal the last tenth is Finish's line.
  const int64_t tenths = total_ > 0 ? 10 * done_ / total_ : 0;
  if (!tty_ && (tenths <= tenths_printed_ || tenths >= 10)) return;
  tenths_printed_ = tenths;
  last_print_ = now;
  Print(false);
}

void Progress::Finish() {
  if (finished_) return;
  done_ = total_;
  Print(true);
  finished_ = true;
}

void Progress::Print(bool final_line) {
  if (GetLogLevel() < LogLevel::kInfo) return;
  double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char buf[256];
  if (final_line) {
    std::snprintf(buf, sizeof(buf), "[%s] done in %.1fs", stage_.c_str(), elapsed);
  } else {
    double frac = total_ > 0 ? static_cast<double>(done_) / total_ : 0;
    double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0;
    std::snprintf(buf, sizeof(buf), "[%s] %lld/%lld (%.0f%%) elapsed %.1fs, ETA %.1fs",
                  stage_.c_str(), static_cast<long long>(done_), static_cast<long long>(total_),
                  100 * frac, elapsed, eta);
  }
  std::lock_guard<std::mutex> lock(g_mutex);
  if (tty_) std::fprintf(stderr, "\r\033[K%s%s", buf, final_line ? "\n" : "");
  else std::fprintf(stderr, "%s\n", buf);
}

}  // namespace gth
