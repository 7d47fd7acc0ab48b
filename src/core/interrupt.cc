#include "core/interrupt.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace gth {

namespace {

// Paths to remove (empty note) or to name as kept (the note says why).
struct Registration {
  fs::path path;
  std::string kept_because;
};
std::vector<Registration>& Registered() {
  static std::vector<Registration> paths;
  return paths;
}

sigset_t InterruptSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  return set;
}

// The handler writes here, a copy of stderr taken at installation: fd 2 itself may be pointing at
// a capture file at that moment (core/log.h CaptureStderr).
int g_stderr = 2;

[[noreturn]] void HandleSignals(std::string program, sigset_t set) {
  int sig = 0;
  while (sigwait(&set, &sig) != 0) {
  }
  // Worker threads may still be writing into the staging folders; the lock keeps a commit from
  // running concurrently, and _exit below stops them all.
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  const char* name = sig == SIGINT ? "SIGINT (Ctrl-C)" : sig == SIGTERM ? "SIGTERM" : "SIGHUP";
  std::string message = "\n" + program + ": interrupted by " + name;
  for (const auto& [p, kept_because] : Registered()) {
    if (!kept_because.empty()) {
      message += "; kept " + p.string() + " (" + kept_because + ")";
      continue;
    }
    std::error_code ec;
    fs::remove_all(p, ec);
    if (ec)
      message += "; could not remove the unfinished output " + p.string() + " (" + ec.message() + "): remove it by hand";
    else
      message += "; removed the unfinished output " + p.string() + " (nothing was written)";
  }
  message += "\n";
  for (size_t done = 0; done < message.size();) {
    const ssize_t n = ::write(g_stderr, message.data() + done, message.size() - done);
    if (n <= 0) break;
    done += static_cast<size_t>(n);
  }
  ::_exit(128 + sig);
}

}  // namespace

std::recursive_mutex& InterruptMutex() {
  static std::recursive_mutex mutex;
  return mutex;
}

void InstallInterruptHandler(const std::string& program) {
  static std::once_flag once;
  std::call_once(once, [&] {
    sigset_t set = InterruptSignals();
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    // ulimit -f: a write error that names its file, not a death without a word (see the header).
    ::signal(SIGXFSZ, SIG_IGN);
    const int copy = ::fcntl(2, F_DUPFD_CLOEXEC, 3);
    if (copy >= 0) g_stderr = copy;
    std::thread(HandleSignals, program, set).detach();
  });
}

void RemoveOnInterrupt(const fs::path& path) {
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  Registered().push_back({path, ""});
}

void KeepOnInterrupt(const fs::path& path, const std::string& why) {
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  Registered().push_back({path, why});
}

void ForgetOnInterrupt(const fs::path& path) {
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  auto& r = Registered();
  for (size_t i = 0; i < r.size(); ++i)
    if (r[i].path == path) {
      r.erase(r.begin() + static_cast<std::ptrdiff_t>(i));
      return;
    }
}

void UnblockInterruptSignalsInChild() {
  sigset_t set = InterruptSignals();
  sigprocmask(SIG_UNBLOCK, &set, nullptr);
  ::signal(SIGXFSZ, SIG_DFL);
}

}  // namespace gth
