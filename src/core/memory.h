// Process memory figures from /proc (Linux).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace gth {

// Peak resident set size of this process so far (VmHWM), bytes.
int64_t PeakRssBytes();
// Current resident set size (VmRSS), bytes.
int64_t CurrentRssBytes();
// Memory this process can still get without swapping or being killed, bytes: the system's
// MemAvailable, capped by the headroom of its cgroup (a container's or a job's memory limit).
int64_t AvailableMemoryBytes();

// Uninitialised memory for tensors and scratch, 64-byte aligned; buffers of 8 MiB or more are
// 2 MiB aligned and advised for transparent huge pages (MADV_HUGEPAGE), so that touching them
// the first time costs one page fault per 2 MiB instead of per 4 KiB (on the project VM, fresh
// 4 KiB pages cost about as much as the DPT heads' convolutions). Throws gth::Error when memory
// runs out. Release with std::free.
void* AllocateBuffer(size_t bytes);

// Tells the kernel the whole pages inside [data, data + bytes) are not needed for now
// (MADV_PAGEOUT): clean file-backed pages (a memory-mapped checkpoint's) leave the resident set
// and are read again from the file if touched; the contents never change. A no-op where the
// kernel lacks it.
void AdviseNotNeeded(const void* data, int64_t bytes);
// The headroom under the cgroup memory limits of the process described by `proc_self_cgroup`
// (the text of /proc/self/cgroup) with the cgroup file systems under `sys_fs_cgroup`: for the
// cgroup and each ancestor with a limit, limit - (usage - inactive file cache), the smallest
// of them; v2 (memory.max, memory.current, memory.stat) and v1 (memory.limit_in_bytes,
// memory.usage_in_bytes, memory.stat's total_inactive_file). -1 when no limit is set.
int64_t CgroupMemoryHeadroomBytes(const std::string& sys_fs_cgroup, const std::string& proc_self_cgroup);
// Resets the peak (writes 5 to /proc/self/clear_refs); returns false where not permitted. Each
// open PeakRssWindow keeps the peak so far first.
bool ResetPeakRss();

// The peak resident memory of one stretch of a run (a stage): opening (or restarting) a window
// resets the process's peak, and every reset first folds the peak so far into each open window,
// so that windows nest (a run, its stages and their sub-stages) and each still sees the highest
// point of its own stretch. Where the reset is refused, the process's peak so far (an upper
// bound). Thread-safe.
class PeakRssWindow {
 public:
  PeakRssWindow();
  ~PeakRssWindow();
  PeakRssWindow(const PeakRssWindow&) = delete;
  PeakRssWindow& operator=(const PeakRssWindow&) = delete;
  int64_t Peak() const;  // bytes, since opened or restarted
  void Restart();        // a new stretch from now

 private:
  friend bool ResetPeakRss();
  int64_t folded_ = 0;  // the highest peak of this stretch before the last reset
};

}  // namespace gth
