// The memory this process may use: cgroup limits (a container's, a Slurm job's) cap the system's
// MemAvailable. Checked on fake cgroup trees with known numbers. And the peak of a stretch of a
// run (PeakRssWindow), on memory touched and given back.
#include "core/memory.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/fs.h"

namespace fs = std::filesystem;

namespace gth {
namespace {

void Write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

TEST(CgroupMemory, V2LimitMinusUsageWithoutReclaimableCache) {
  TempDirectory root;
  const fs::path job = root.path() / "slurm" / "job1";
  Write(job / "memory.max", "8000000000\n");
  Write(job / "memory.current", "3000000000\n");
  Write(job / "memory.stat", "anon 2000000000\nfile 1000000000\ninactive_file 600000000\n");
  // The parent's limit is looser; the root has none ("max").
  Write(root.path() / "slurm" / "memory.max", "16000000000\n");
  Write(root.path() / "slurm" / "memory.current", "3000000000\n");
  Write(root.path() / "memory.max", "max\n");
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), "0::/slurm/job1\n"), 8000000000 - 2400000000);
  // A tighter ancestor wins.
  Write(root.path() / "slurm" / "memory.max", "4000000000\n");
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), "0::/slurm/job1\n"), 1000000000);
  // No limit anywhere.
  Write(job / "memory.max", "max\n");
  Write(root.path() / "slurm" / "memory.max", "max\n");
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), "0::/slurm/job1\n"), -1);
}

TEST(CgroupMemory, V1MemoryController) {
  TempDirectory root;
  const fs::path c = root.path() / "memory" / "docker" / "abc";
  Write(c / "memory.limit_in_bytes", "2147483648\n");
  Write(c / "memory.usage_in_bytes", "1073741824\n");
  Write(c / "memory.stat", "cache 500\ntotal_inactive_file 73741824\n");
  Write(root.path() / "memory" / "memory.limit_in_bytes", "9223372036854771712\n");  // no limit
  const std::string proc = "12:pids:/docker/abc\n4:memory:/docker/abc\n0::/\n";
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), proc), 2147483648 - 1000000000);
  // Usage above the limit (reclaim pending) is no room, not a negative one.
  Write(c / "memory.usage_in_bytes", "3000000000\n");
  Write(c / "memory.stat", "total_inactive_file 0\n");
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), proc), 0);
  // Missing files (the path is outside this namespace's view) mean no limit.
  EXPECT_EQ(CgroupMemoryHeadroomBytes(root.path().string(), "4:memory:/elsewhere\n"), -1);
}

TEST(AvailableMemory, NeverAboveTheSystemFigure) {
  const int64_t a = AvailableMemoryBytes();
  EXPECT_GT(a, 0);
  std::ifstream in("/proc/meminfo");
  std::string key;
  int64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") break;
  EXPECT_LE(a, kb * 1024 + (int64_t{64} << 20));  // the figure moves between the two reads
}

// Touches `bytes` of fresh memory, then gives it back: the peak rises by about that much and the
// current resident set does not stay there. Every page written through a volatile pointer into
// memory from the library's allocator, so that no compiler elides it (clang removed a vector's).
void TouchAndFree(size_t bytes) {
  volatile char* block = static_cast<char*>(AllocateBuffer(bytes));
  for (size_t i = 0; i < bytes; i += 4096) block[i] = 1;
  std::free(const_cast<char*>(block));
}

TEST(PeakRssWindow, NestedWindowsEachSeeTheirOwnStretch) {
  if (!ResetPeakRss()) GTEST_SKIP() << "the kernel refuses to reset the peak (/proc/self/clear_refs)";
  constexpr int64_t kBlock = 256 << 20;
  PeakRssWindow run;
  const int64_t base = CurrentRssBytes();
  {
    PeakRssWindow stage;
    TouchAndFree(kBlock);
    EXPECT_GE(stage.Peak(), base + kBlock * 9 / 10);
    // A reset elsewhere (a sub-stage's window, ResetPeakRss) keeps the open windows' peaks.
    PeakRssWindow sub_stage;
    EXPECT_LT(sub_stage.Peak(), base + kBlock / 2);
    ResetPeakRss();
    EXPECT_GE(stage.Peak(), base + kBlock * 9 / 10);
    stage.Restart();
    EXPECT_LT(stage.Peak(), base + kBlock / 2);
  }
  EXPECT_GE(run.Peak(), base + kBlock * 9 / 10);
  run.Restart();
  EXPECT_LT(run.Peak(), base + kBlock / 2);
}

}  // namespace
}  // namespace gth
