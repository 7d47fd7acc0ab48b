#include "eval/process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <thread>

#include "core/interrupt.h"
#include "core/log.h"
#include "core/timer.h"

namespace gth::eval {

std::string ProcessResult::Describe() const {
  if (!started) return "could not start: " + error;
  if (signal != 0)
    return "killed by signal " + std::to_string(signal) + (error.empty() ? "" : " (" + error + ")");
  return "exit code " + std::to_string(exit_code);
}

std::string FindExecutable(const std::string& name) {
  if (name.empty()) return "";
  auto executable = [](const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
  };
  if (name.find('/') != std::string::npos) {
    if (!executable(name)) return "";
    std::error_code ec;
    std::filesystem::path abs = std::filesystem::absolute(name, ec);
    return ec ? name : abs.string();
  }
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "/usr/local/bin:/usr/bin:/bin");
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    if (dir.empty()) dir = ".";
    std::string candidate = dir + "/" + name;
    if (executable(candidate)) return candidate;
  }
  return "";
}

std::string SelfDirectory() {
  std::error_code ec;
  std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : exe.parent_path().string();
}

namespace {
void PrintStage(const std::string& text, bool in_place, bool final_line) {
  if (GetLogLevel() < LogLevel::kInfo) return;
  if (in_place) {
    std::fprintf(stderr, "\r\033[K%s%s", text.c_str(), final_line ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s\n", text.c_str());
  }
  std::fflush(stderr);
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f s", s);
  return buf;
}
// The child's side of the fork: its own process group, stdout and stderr to `log`, stdin from
// /dev/null, then exec. Only async-signal-safe calls; an errno that stops it goes back through
// `err_fd` (closed on a successful exec).
[[noreturn]] void ExecInChild(const std::string& exe,
                              const std::vector<char*>& cargv,
                              const std::string& log,
                              const std::string& working_dir,
                              int err_fd) {
  UnblockInterruptSignalsInChild();
  ::setpgid(0, 0);
  int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  int in = ::open("/dev/null", O_RDONLY);
  int code = 0;
  if (fd < 0 || in < 0) code = errno;
  if (!code && (::dup2(fd, 1) < 0 || ::dup2(fd, 2) < 0 || ::dup2(in, 0) < 0)) code = errno;
  if (!code && !working_dir.empty() && ::chdir(working_dir.c_str()) != 0) code = errno;
  if (!code) {
    ::execv(exe.c_str(), cargv.data());
    code = errno;
  }
  ssize_t ignored = ::write(err_fd, &code, sizeof(code));
  (void)ignored;
  ::_exit(127);
}

// Waits for the child: SIGTERM to its group past the timeout, SIGKILL 5 s after that, and
// "running" lines where `show_progress`. Returns wait4's status; sets result->error on a timeout
// or a failed wait.
int WaitForChild(pid_t pid,
                 const ProcessOptions& options,
                 const Timer& timer,
                 bool show_progress,
                 bool tty,
                 struct rusage* usage,
                 ProcessResult* result) {
  const std::string& label = options.stage_label;
  double next_print = tty ? 0.5 : options.progress_interval_s;
  bool term_sent = false;
  double term_time = 0;
  int status = 0;
  while (true) {
    pid_t r = ::wait4(pid, &status, WNOHANG, usage);
    if (r == pid) break;
    if (r < 0 && errno != EINTR) {
      result->error = std::string("wait: ") + std::strerror(errno);
      break;
    }
    const double t = timer.Seconds();
    if (options.timeout_s > 0 && t > options.timeout_s) {
      if (!term_sent) {
        ::kill(-pid, SIGTERM);
        term_sent = true;
        term_time = t;
        result->error = "timed out after " + Seconds(options.timeout_s);
      } else if (t - term_time > 5) {
        ::kill(-pid, SIGKILL);
      }
    }
    if (show_progress && t >= next_print) {
      PrintStage("[" + label + "] running, " + Seconds(t), tty, false);
      next_print = t + (tty ? 0.5 : options.progress_interval_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return status;
}
}  // namespace

ProcessResult RunProcess(const std::vector<std::string>& argv, const ProcessOptions& options) {
  ProcessResult result;
  if (argv.empty()) {
    result.error = "empty command";
    return result;
  }
  const std::string exe = FindExecutable(argv[0]);
  if (exe.empty()) {
    result.error = argv[0] + ": not found or not executable";
    return result;
  }
  // Everything the child needs is prepared before fork (only async-signal-safe calls after it).
  std::vector<char*> cargv;
  for (const std::string& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  const std::string log = options.log_path.empty() ? "/dev/null" : options.log_path;
  int err_pipe[2];
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    result.error = std::string("pipe: ") + std::strerror(errno);
    return result;
  }
  Timer timer;
  const pid_t pid = ::fork();
  if (pid < 0) {
    result.error = std::string("fork: ") + std::strerror(errno);
    ::close(err_pipe[0]);
    ::close(err_pipe[1]);
    return result;
  }
  if (pid == 0) ExecInChild(exe, cargv, log, options.working_dir, err_pipe[1]);
  // An errno from the child (n > 0) means it never started; the pipe closes empty on exec.
  ::close(err_pipe[1]);
  int child_errno = 0;
  ssize_t n;
  do {
    n = ::read(err_pipe[0], &child_errno, sizeof(child_errno));
  } while (n < 0 && errno == EINTR);
  ::close(err_pipe[0]);

  const bool tty = ::isatty(2) != 0;
  const std::string& label = options.stage_label;
  const bool show_progress = !label.empty() && n <= 0;
  if (show_progress) PrintStage("[" + label + "] running", tty, false);
  struct rusage usage;
  std::memset(&usage, 0, sizeof(usage));
  const int status = WaitForChild(pid, options, timer, show_progress, tty, &usage, &result);
  result.seconds = timer.Seconds();
  result.max_rss_bytes = static_cast<int64_t>(usage.ru_maxrss) * 1024;
  if (n > 0) {
    result.error = argv[0] + ": " + std::strerror(child_errno);
    return result;  // never started
  }
  result.started = true;
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result.signal = WTERMSIG(status);
  if (!label.empty()) {
    PrintStage(
        "[" + label + "] " +
            (result.ok() ? "done in " + Seconds(result.seconds)
                         : "failed (" + result.Describe() + ") after " + Seconds(result.seconds)),
        tty, true);
  }
  return result;
}

}  // namespace gth::eval
