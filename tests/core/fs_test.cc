#include "core/fs.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/check.h"
#include "core/log.h"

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

TEST(StagedDirectory, NamesTheStagingFolderOfAKilledRun) {
  TempDirectory tmp;
  const fs::path stale = tmp.path() / ".out.tmp-999999999";  // no such process
  fs::create_directories(stale);
  ::testing::internal::CaptureStderr();
  const LogLevel level = GetLogLevel();
  SetLogLevel(LogLevel::kWarning);
  { StagedDirectory staged(tmp.path() / "out", false); }
  SetLogLevel(level);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find(stale.string() + ": unfinished output of an earlier run that was killed"), std::string::npos) << err;
  EXPECT_TRUE(fs::exists(stale));
}

TEST(WriteFileAtomic, WritesAndReplaces) {
  TempDirectory tmp;
  std::string p = (tmp.path() / "f.txt").string();
  WriteTextFileAtomic(p, "one");
  WriteTextFileAtomic(p, "two");
  EXPECT_EQ(ReadTextFile(p), "two");
  EXPECT_THROW(WriteTextFileAtomic((tmp.path() / "missing/dir/f").string(), "x"), Error);
}

}  // namespace
}  // namespace gth
