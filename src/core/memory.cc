#include "core/memory.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include "core/check.h"

namespace gth {

namespace {
int64_t ReadKbField(const char* file, const char* key) {
  std::FILE* f = std::fopen(file, "r");
  if (!f) return -1;
  char line[256];
  int64_t value = -1;
  size_t klen = std::strlen(key);
  while (std::fgets(line, sizeof(line), f)) {
    if (std::strncmp(line, key, klen) == 0) {
      long long kb = 0;
      if (std::sscanf(line + klen, " %lld", &kb) == 1) value = kb * 1024;
      break;
    }
  }
  std::fclose(f);
  return value;
}
}  // namespace

void* AllocateBuffer(size_t bytes) {
  constexpr size_t kHuge = size_t{2} << 20, kHugeFrom = size_t{8} << 20;
  const size_t align = bytes >= kHugeFrom ? kHuge : 64;
  const size_t size = std::max(align, (bytes + align - 1) / align * align);
  void* p = std::aligned_alloc(align, size);
  if (!p) throw Error("out of memory allocating " + std::to_string(size >> 20) + " MiB");
#ifdef MADV_HUGEPAGE
  if (align == kHuge) madvise(p, size, MADV_HUGEPAGE);  // advice only: ignored where THP is off
#endif
  return p;
}

void AdviseNotNeeded(const void* data, int64_t bytes) {
#ifdef MADV_PAGEOUT
  const uintptr_t page = static_cast<uintptr_t>(sysconf(_SC_PAGESIZE));
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + page - 1) / page * page;
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + static_cast<uintptr_t>(bytes)) / page * page;
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_PAGEOUT);
#else
  (void)data;
  (void)bytes;
#endif
}

int64_t PeakRssBytes() { return ReadKbField("/proc/self/status", "VmHWM:"); }
int64_t CurrentRssBytes() { return ReadKbField("/proc/self/status", "VmRSS:"); }
namespace {

// The first number in a file ("max" and unreadable files give -1).
int64_t ReadNumber(const std::string& path) {
  std::ifstream in(path);
  std::string word;
  if (!(in >> word) || word.empty() || word[0] < '0' || word[0] > '9') return -1;
  return std::strtoll(word.c_str(), nullptr, 10);
}

// `key value` from a memory.stat file, or 0.
int64_t ReadStat(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  std::string k;
  int64_t v = 0;
  while (in >> k >> v)
    if (k == key) return v;
  return 0;
}

// Smallest limit - (usage - inactive_file) over `dir` and its ancestors up to `root`.
int64_t Headroom(const std::string& root, std::string rel, const char* limit_file, const char* usage_file,
                 const char* inactive_key) {
  int64_t best = -1;
  while (true) {
    const std::string dir = root + rel;
    const int64_t limit = ReadNumber(dir + "/" + limit_file);
    // cgroup v1 writes "no limit" as a huge number (PAGE_COUNTER_MAX pages).
    if (limit >= 0 && limit < (int64_t{1} << 60)) {
      const int64_t usage = ReadNumber(dir + "/" + usage_file);
      const int64_t used = std::max<int64_t>(0, usage - ReadStat(dir + "/memory.stat", inactive_key));
      const int64_t room = std::max<int64_t>(0, limit - used);
      best = best < 0 ? room : std::min(best, room);
    }
    if (rel.empty() || rel == "/") break;
    rel = rel.substr(0, rel.find_last_of('/'));
  }
  return best;
}

}  // namespace

int64_t CgroupMemoryHeadroomBytes(const std::string& sys_fs_cgroup, const std::string& proc_self_cgroup) {
  std::istringstream lines(proc_self_cgroup);
  std::string line;
  int64_t best = -1;
  auto take = [&](int64_t room) {
    if (room >= 0) best = best < 0 ? room : std::min(best, room);
  };
  while (std::getline(lines, line)) {
    // "hierarchy-id:controllers:path"; v2 is "0::/path".
    const size_t a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), path = line.substr(b + 1);
    if (line.compare(0, a, "0") == 0 && controllers.empty()) {
      take(Headroom(sys_fs_cgroup, path, "memory.max", "memory.current", "inactive_file"));
    } else {
      std::istringstream names(controllers);
      for (std::string c; std::getline(names, c, ',');)
        if (c == "memory")
          take(Headroom(sys_fs_cgroup + "/memory", path, "memory.limit_in_bytes", "memory.usage_in_bytes",
                        "total_inactive_file"));
    }
  }
  return best;
}

int64_t AvailableMemoryBytes() {
  const int64_t system = ReadKbField("/proc/meminfo", "MemAvailable:");
  std::ifstream in("/proc/self/cgroup");
  std::stringstream text;
  text << in.rdbuf();
  const int64_t cgroup = CgroupMemoryHeadroomBytes("/sys/fs/cgroup", text.str());
  if (cgroup < 0) return system;
  return system < 0 ? cgroup : std::min(system, cgroup);
}

namespace {
std::mutex& WindowsMutex() {
  static std::mutex m;
  return m;
}
std::vector<PeakRssWindow*>& OpenWindows() {
  static std::vector<PeakRssWindow*> windows;
  return windows;
}
}  // namespace

bool ResetPeakRss() {
  std::lock_guard<std::mutex> lock(WindowsMutex());
  const int64_t peak = PeakRssBytes();
  for (PeakRssWindow* w : OpenWindows()) w->folded_ = std::max(w->folded_, peak);
  std::FILE* f = std::fopen("/proc/self/clear_refs", "w");
  if (!f) return false;
  bool ok = std::fputs("5", f) >= 0;
  return std::fclose(f) == 0 && ok;
}

PeakRssWindow::PeakRssWindow() {
  ResetPeakRss();
  std::lock_guard<std::mutex> lock(WindowsMutex());
  OpenWindows().push_back(this);
}

PeakRssWindow::~PeakRssWindow() {
  std::lock_guard<std::mutex> lock(WindowsMutex());
  std::vector<PeakRssWindow*>& windows = OpenWindows();
  windows.erase(std::find(windows.begin(), windows.end(), this));
}

int64_t PeakRssWindow::Peak() const {
  std::lock_guard<std::mutex> lock(WindowsMutex());
  return std::max(folded_, PeakRssBytes());
}

void PeakRssWindow::Restart() {
  ResetPeakRss();
  std::lock_guard<std::mutex> lock(WindowsMutex());
  folded_ = 0;
}

}  // namespace gth
