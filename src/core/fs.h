// File-system helpers that keep the "nothing half-written" promise: outputs are written next to
// their destination under a temporary name and renamed into place only when complete.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace gth {

// Writes `size` bytes to `path` through `path.tmp-<pid>` + fsync + rename. Throws gth::Error
// naming `path` and DescribeWriteError's reason; a failed write leaves no temporary file.
void WriteFileAtomic(const std::string& path, const void* data, size_t size);
void WriteTextFileAtomic(const std::string& path, const std::string& text);
std::string ReadTextFile(const std::string& path);

// A failed write's reason for the user: strerror(err), and for a full disk or quota (ENOSPC,
// EDQUOT) or the file-size limit (EFBIG, "ulimit -f") what to do about it.
std::string DescribeWriteError(int err);

// Throws gth::Error when `output` is, or is an ancestor of, one of `inputs` or of the current
// folder (after resolving symbolic links): replacing it would delete them. Missing inputs and
// empty entries are ignored.
void RefuseOutputOverInputs(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs);

// A directory that appears at `final_path` only when Commit() is called. Until then everything is
// written under a hidden sibling `.<name>.tmp-<pid>`; the destructor removes it if not committed
// (an error or an exception leaves nothing behind), and so does an interrupt (core/interrupt.h).
// The staging folders that killed runs left for the same output are never reused: named in one
// warning line with the command that removes them, or removed when `overwrite` (the user asked to
// replace this output). Those of live processes and a ".old" previous output are only named; no
// other name is touched.
class StagedDirectory {
 public:
  // `overwrite`: an existing final_path is replaced at commit; otherwise it is an error (checked
  // both here, before any work, and again at commit). A trailing '/' is ignored. `inputs`: what
  // the run reads, refused as outputs (RefuseOutputOverInputs).
  StagedDirectory(const std::filesystem::path& final_path, bool overwrite,
                  const std::vector<std::filesystem::path>& inputs = {});
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  // Where to write now.
  const std::filesystem::path& path() const { return staging_; }
  const std::filesystem::path& final_path() const { return final_; }
  void Commit();

 private:
  std::filesystem::path final_;
  std::filesystem::path staging_;
  bool overwrite_;
  bool committed_ = false;
};

// A fresh empty directory under $TMPDIR (tests and scratch work); removed by the destructor.
class TempDirectory {
 public:
  explicit TempDirectory(const std::string& prefix = "gth");
  ~TempDirectory();
  TempDirectory(const TempDirectory&) = delete;
  TempDirectory& operator=(const TempDirectory&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace gth
