#include "core/interrupt.h"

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

std::vector<fs::path>& Registered() {
  static std::vector<fs::path> paths;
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

[[noreturn]] void HandleSignals(std::string program, sigset_t set) {
  int sig = 0;
  while (sigwait(&set, &sig) != 0) {
  }
  // Worker threads may still be writing into the staging folders; the lock keeps a commit from
  // running concurrently, and _exit below stops them all.
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  const char* name = sig == SIGINT ? "SIGINT (Ctrl-C)" : sig == SIGTERM ? "SIGTERM" : "SIGHUP";
  std::fprintf(stderr, "\n%s: interrupted by %s", program.c_str(), name);
  if (Registered().empty()) std::fprintf(stderr, "\n");
  for (const fs::path& p : Registered()) {
    std::error_code ec;
    fs::remove_all(p, ec);
    if (ec)
      std::fprintf(stderr, "; could not remove the unfinished output %s (%s): remove it by hand\n", p.c_str(),
                   ec.message().c_str());
    else
      std::fprintf(stderr, "; removed the unfinished output %s (nothing was written)\n", p.c_str());
  }
  std::fflush(stderr);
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
    std::thread(HandleSignals, program, set).detach();
  });
}

void RemoveOnInterrupt(const fs::path& path) {
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  Registered().push_back(path);
}

void ForgetOnInterrupt(const fs::path& path) {
  std::lock_guard<std::recursive_mutex> lock(InterruptMutex());
  auto& r = Registered();
  for (size_t i = 0; i < r.size(); ++i)
    if (r[i] == path) {
      r.erase(r.begin() + static_cast<std::ptrdiff_t>(i));
      return;
    }
}

void UnblockInterruptSignalsInChild() {
  sigset_t set = InterruptSignals();
  sigprocmask(SIG_UNBLOCK, &set, nullptr);
}

}  // namespace gth
