// Logging to stderr with a global verbosity (set once by the command-line programs), and a
// progress reporter that prints the stage, a counter and an ETA.
#pragma once

#include <chrono>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace gth {

enum class LogLevel { kQuiet = 0, kWarning = 1, kInfo = 2, kDebug = 3 };
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
void LogMessage(LogLevel level, const std::string& text);

// Runs `fn` with this process's stderr (file descriptor 2) sent to a memory file and returns what
// was written there: C libraries that print on their own (libpng, libtiff, libwebp, OpenCV's
// logger) are heard through our log instead, with the file they were about. Our own log lines
// from other threads wait meanwhile (one lock); concurrent captures run one at a time.
std::string CaptureStderr(const std::function<void()>& fn);

// A message that can come once per frame or file (a field of view clamped, an image sharing no
// point with another): `kind` is what all of them say, as a plural noun phrase ("frames whose
// predicted field of view ..."), `subject` the frame or file ("frame 12", "a.png"; empty for a
// one-off), `text` the whole message. Grouped by kind, a thousand of them read as one line.
struct Notice {
  std::string kind, subject, text;
};

// Notices grouped by kind: the groups in the order of their first notice, each in its order.
std::vector<std::vector<Notice>> GroupByKind(const std::vector<Notice>& notices);

// One line for a group of one kind: a lone notice's text; otherwise the kind, the count and the
// first few subjects, and `where` every one is listed ("report.json").
std::string GroupLine(const std::vector<Notice>& group, const std::string& where);

// Logs `notices` at `level`, one line per kind (GroupLine).
void LogGrouped(LogLevel level, const std::vector<Notice>& notices, const std::string& where);

namespace internal {
class LogLine {
 public:
  explicit LogLine(LogLevel level) : level_(level) {}
  ~LogLine() { LogMessage(level_, stream_.str()); }
  template <typename T>
  LogLine& operator<<(const T& v) {
    stream_ << v;
    return *this;
  }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};
}  // namespace internal

// A one-pass `for` (not `if`/`else`) so the macro nests in an unbraced `if` without a dangling else.
#define GTH_LOG(level)                                                                              \
  for (bool gth_log_once = ::gth::GetLogLevel() >= ::gth::LogLevel::level; gth_log_once; gth_log_once = false) \
  ::gth::internal::LogLine(::gth::LogLevel::level)

// Progress of one stage: "[stage] 12/40 (30%) elapsed 3.1s, ETA 7.2s". On a terminal one line
// rewritten at most four times a second; otherwise (a log file, a pipe) a line at each new tenth
// of the total at least 5 s after the last, so a stage of any length writes at most ten.
class Progress {
 public:
  Progress(std::string stage, int64_t total);
  ~Progress();
  void Update(int64_t done);
  // Same, when the total is only known while running.
  void Update(int64_t done, int64_t total) {
    total_ = total;
    Update(done);
  }
  void Finish();

 private:
  void Print(bool final_line);
  std::string stage_;
  int64_t total_;
  int64_t done_ = 0;
  int64_t tenths_printed_ = 0;  // off a terminal: the last tenth of the total printed
  bool finished_ = false;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_print_;
};

}  // namespace gth
