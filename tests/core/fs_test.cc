#include "core/fs.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>

#include "core/check.h"
#include "core/log.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace gth {
namespace {

TEST(StagedDirectory, AppearsOnlyOnCommit) {
  TempDirectory tmp;
  fs::path out = tmp.path() / "out";
  {
    StagedDirectory staged(out, false);
    std::ofstream(staged.path() / "a.txt") << "x";
    EXPECT_FALSE(fs::exists(out));
    staged.Commit();
  }
  EXPECT_TRUE(fs::exists(out / "a.txt"));
  // Only the committed folder remains, no staging leftovers.
  int entries = 0;
  for (auto& e : fs::directory_iterator(tmp.path())) entries += e.is_directory() ? 1 : 0;
  EXPECT_EQ(entries, 1);
}

TEST(StagedDirectory, LeavesNothingWithoutCommit) {
  TempDirectory tmp;
  fs::path out = tmp.path() / "out";
  try {
    StagedDirectory staged(out, false);
    std::ofstream(staged.path() / "a.txt") << "x";
    throw Error("stage failed");
  } catch (const Error&) {
  }
  EXPECT_TRUE(fs::is_empty(tmp.path()));
}

TEST(StagedDirectory, RefusesExistingUnlessOverwrite) {
  TempDirectory tmp;
  fs::path out = tmp.path() / "out";
  fs::create_directories(out);
  std::ofstream(out / "old.txt") << "old";
  EXPECT_THROW(StagedDirectory(out, false), Error);
  {
    StagedDirectory staged(out, true);
    std::ofstream(staged.path() / "new.txt") << "new";
    staged.Commit();
  }
  EXPECT_FALSE(fs::exists(out / "old.txt"));
  EXPECT_TRUE(fs::exists(out / "new.txt"));
}

TEST(StagedDirectory, TrailingSlashNamesTheFolderItself) {
  TempDirectory tmp;
  const fs::path out = tmp.path() / "out";
  {
    StagedDirectory staged(out.string() + "/", false);
    EXPECT_EQ(staged.final_path(), out);
    EXPECT_EQ(staged.path().parent_path(), tmp.path());
    EXPECT_FALSE(fs::exists(out));  // nothing created inside the final path
    staged.Commit();
  }
  EXPECT_TRUE(fs::is_directory(out));
  EXPECT_THROW(StagedDirectory("/", true), Error);
  EXPECT_THROW(StagedDirectory("", true), Error);
}

TEST(RefuseOutputOverInputs, TheInputItselfAndEveryAncestorAreRefused) {
  TempDirectory tmp;
  const fs::path images = tmp.path() / "scene" / "images";
  fs::create_directories(images);
  std::ofstream(images / "a.png") << "x";
  for (const fs::path& out : {images, images.parent_path(), tmp.path(), images / ".", images / "../..",
                              fs::path(images.string() + "/")}) {
    EXPECT_THROW(RefuseOutputOverInputs(out, {images}), Error) << out;
    EXPECT_THROW(StagedDirectory(out, true, {images}), Error) << out;
  }
  EXPECT_THROW(RefuseOutputOverInputs(images / "a.png", {images / "a.png"}), Error);
  // Beside or below the input is fine (below: the listing skips folders).
  EXPECT_NO_THROW(RefuseOutputOverInputs(tmp.path() / "scene" / "out", {images}));
  EXPECT_NO_THROW(RefuseOutputOverInputs(images / "out", {images}));
  EXPECT_NO_THROW(RefuseOutputOverInputs(tmp.path() / "scene" / "images2", {images}));
  // A symbolic link to the input is the input.
  fs::create_directory_symlink(images, tmp.path() / "link");
  EXPECT_THROW(RefuseOutputOverInputs(tmp.path() / "link", {images}), Error);
  // The current folder is never replaced.
  EXPECT_THROW(RefuseOutputOverInputs(".", {}), Error);
  EXPECT_TRUE(fs::is_regular_file(images / "a.png"));
}

// The pid of a process that has surely ended: a child that exited and was waited for.
long DeadPid() {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

// What constructing (and dropping) a StagedDirectory for `out` logs at warning level.
std::string StagingWarnings(const fs::path& out, bool overwrite) {
  ::testing::internal::CaptureStderr();
  const LogLevel level = GetLogLevel();
  SetLogLevel(LogLevel::kWarning);
  { StagedDirectory staged(out, overwrite); }
  SetLogLevel(level);
  return ::testing::internal::GetCapturedStderr();
}

int Lines(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

// Killed runs' staging folders for the same output: one line with the command that removes them
// all; --overwrite removes them. A live process's folder, a ".old" previous output and every
// other name stay as they are.
TEST(StagedDirectory, KilledRunsFoldersAreNamedInOneLineAndRemovedByOverwrite) {
  TempDirectory tmp;
  const fs::path out = tmp.path() / "out";
  const long a = DeadPid(), b = DeadPid(), c = DeadPid(), d = DeadPid();
  const auto staging = [&](const std::string& suffix) {
    return tmp.path() / (".out.tmp-" + suffix);
  };
  const fs::path dead_a = staging(std::to_string(std::min(a, b))),
                 dead_b = staging(std::to_string(std::max(a, b)));
  const fs::path alive = staging(std::to_string(::getppid())),
                 old = staging(std::to_string(c) + ".old");
  const std::vector<fs::path> untouched = {alive,
                                           old,
                                           staging(std::to_string(c) + "x"),
                                           staging("0" + std::to_string(c)),
                                           staging(""),
                                           staging(std::to_string(c) + ".old2"),
                                           tmp.path() / (".outx.tmp-" + std::to_string(c)),
                                           tmp.path() / (".ou.tmp-" + std::to_string(c))};
  for (const fs::path& p : {dead_a, dead_b}) fs::create_directories(p / "sparse");
  for (const fs::path& p : untouched) fs::create_directories(p / "sparse");
  // Not folders: a file, and a link to a folder the user keeps elsewhere.
  std::ofstream(staging(std::to_string(d))) << "x";
  fs::create_directories(tmp.path() / "elsewhere" / "kept");
  fs::create_directory_symlink(tmp.path() / "elsewhere", staging(std::to_string(DeadPid())));

  const std::string named = StagingWarnings(out, false);
  EXPECT_EQ(Lines(named), 3) << named;
  EXPECT_NE(named.find(out.string() +
                       ": 2 folders of unfinished output left by earlier runs that were killed " +
                       "(their processes are gone), not used: remove them with rm -r '" +
                       dead_a.string() + "' '" + dead_b.string() + "'\n"),
            std::string::npos)
      << named;
  EXPECT_NE(
      named.find(alive.string() + ": another process (pid " + std::to_string(::getppid()) + ")"),
      std::string::npos)
      << named;
  EXPECT_NE(named.find(old.string() + ": the previous output folder"), std::string::npos) << named;
  EXPECT_TRUE(fs::exists(dead_a) && fs::exists(dead_b));

  const std::string removed = StagingWarnings(out, true);
  EXPECT_EQ(Lines(removed), 3) << removed;
  EXPECT_NE(removed.find(
                out.string() +
                ": removed 2 folders of unfinished output left by earlier runs that were " +
                "killed: " + dead_a.filename().string() + ", " + dead_b.filename().string() + "\n"),
            std::string::npos)
      << removed;
  EXPECT_EQ(removed.find("rm -r"), std::string::npos) << removed;
  EXPECT_FALSE(fs::exists(dead_a));
  EXPECT_FALSE(fs::exists(dead_b));
  for (const fs::path& p : untouched) EXPECT_TRUE(fs::is_directory(p / "sparse")) << p;
  EXPECT_TRUE(fs::is_regular_file(staging(std::to_string(d))));
  EXPECT_TRUE(fs::is_directory(tmp.path() / "elsewhere" / "kept"));
  EXPECT_FALSE(fs::exists(out));  // nothing committed

  // Once removed, nothing more is said about them.
  const std::string again = StagingWarnings(out, false);
  EXPECT_EQ(again.find("unfinished output"), std::string::npos) << again;
}

// The command is quoted for the shell whatever the name holds, and removes exactly those folders.
TEST(StagedDirectory, TheRemoveCommandIsQuotedForTheShell) {
  TempDirectory tmp;
  const std::string name = "it's a $HOME \"b\"";
  const fs::path out = tmp.path() / name;
  const fs::path dead = tmp.path() / ("." + name + ".tmp-" + std::to_string(DeadPid()));
  fs::create_directories(dead / "sparse");
  fs::create_directories(tmp.path() / "keep");
  const std::string named = StagingWarnings(out, false);
  EXPECT_EQ(Lines(named), 1) << named;
  const size_t at = named.find("rm -r ");
  ASSERT_NE(at, std::string::npos) << named;
  EXPECT_NE(named.find("it'\\''s a $HOME \"b\".tmp-"), std::string::npos) << named;
  // Run inside the temporary folder, so that even a badly quoted word could only name a file there.
  const std::string command =
      "cd " + tmp.path().string() + " && " + named.substr(at, named.size() - at - 1);
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::is_directory(tmp.path() / "keep"));
}

// A run killed between the two renames that replace the output left the previous output as
// ".old" and the finished new one beside it: neither is removed, even by --overwrite.
TEST(StagedDirectory, AKilledReplacementIsNeverRemoved) {
  TempDirectory tmp;
  const fs::path out = tmp.path() / "out";
  const fs::path finished = tmp.path() / (".out.tmp-" + std::to_string(DeadPid()));
  const fs::path old = finished.string() + ".old";
  fs::create_directories(finished / "sparse");
  fs::create_directories(old / "sparse");
  const std::string said = StagingWarnings(out, true);
  EXPECT_EQ(Lines(said), 2) << said;
  EXPECT_NE(said.find(finished.string() +
                      ": the finished output of an earlier run that was killed while it replaced " +
                      out.string()),
            std::string::npos)
      << said;
  EXPECT_NE(said.find(old.string() + ": the previous output folder"), std::string::npos) << said;
  EXPECT_TRUE(fs::is_directory(finished / "sparse"));
  EXPECT_TRUE(fs::is_directory(old / "sparse"));
}

TEST(WriteFileAtomic, WritesAndReplaces) {
  TempDirectory tmp;
  std::string p = (tmp.path() / "f.txt").string();
  WriteTextFileAtomic(p, "one");
  WriteTextFileAtomic(p, "two");
  EXPECT_EQ(ReadTextFile(p), "two");
  EXPECT_THROW(WriteTextFileAtomic((tmp.path() / "missing/dir/f").string(), "x"), Error);
}

std::vector<std::string> Entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Where 1 MB cannot be written over dir/f.bin: one line naming the file, the reason and what to
// do (`why`); the old content kept, no temporary left.
void ExpectAFailedWriteLeavesTheOldFile(const fs::path& dir, const std::string& why) {
  const std::string path = (dir / "f.bin").string();
  WriteTextFileAtomic(path, "old");
  EXPECT_TRUE(testing::ThrowsWith([&] { WriteTextFileAtomic(path, std::string(1 << 20, 'x')); },
                                  {path + ": write failed (" + why + ")"}));
  EXPECT_EQ(ReadTextFile(path), "old");
  EXPECT_EQ(Entries(dir), std::vector<std::string>{"f.bin"});
}

TEST(WriteFileAtomic, OverTheFileSizeLimit) {
  TempDirectory tmp;
  ::signal(SIGXFSZ, SIG_IGN);  // as the programs do (core/interrupt.h)
  testing::FileSizeLimit limit(64 << 10);
  ExpectAFailedWriteLeavesTheOldFile(
      tmp.path(), "File too large: over this process's file-size limit (ulimit -f)");
}

TEST(WriteFileAtomic, OnAFullDisk) {
  TempDirectory tmp;
  testing::SmallDisk disk(tmp.path() / "disk", 256 << 10);
  if (!disk.ok()) GTEST_SKIP() << disk.why();
  ExpectAFailedWriteLeavesTheOldFile(disk.path(), "No space left on device: free some disk space");
}

}  // namespace
}  // namespace gth
