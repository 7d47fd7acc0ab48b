// Per-frame results of a streamed forward pass, kept as they finish in a hidden folder beside the
// output (`.<name>.checkpoint`), so that the same command started again after a kill skips the
// finished frames, and so that the ranks of an MPI job hand their frames to rank 0 (the folder
// must then be on a file system every rank sees).
//
// The folder holds manifest.json (what the results depend on: the weights, the options that
// change the forward pass, the image list with sizes and modification times, and the anchors)
// and one file per finished frame, written atomically and checksummed. A folder whose manifest
// differs is never reused: its frames are removed, with one line saying what changed. A frame
// file that no longer reads back (checksum, size) is removed when the folder is opened, with one
// line for all of them, and the frame computed again.
#pragma once

#include <nlohmann/json.hpp>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "models/frame_pass.h"

namespace gth::sfm {

// 64-bit FNV-1a, continuing from `h`.
uint64_t Fnv1a(const void* data, size_t size, uint64_t h = 1469598103934665603ull);
// A file's digest for the manifest: its size, a safetensors-style header (the first 1 MiB) and 16
// samples of 64 KiB spread over it (hashing every byte of a 5 GB checkpoint would cost seconds
// on each start; a changed file changes its header, size or sampled bytes). Hex string.
std::string FileDigest(const std::string& path);

// The folder beside `output_dir` that holds its checkpoints.
std::filesystem::path CheckpointDirFor(const std::string& output_dir);

// One frame's results: named float arrays (empty ones are not stored).
using models::FrameRecord;

// The sink of a streamed frame pass (models/frame_pass.h) that production runs write to.
class FrameCheckpoint : public models::FrameSink {
 public:
  // Opens `dir` for a run described by `manifest` (creating it). A folder written for another
  // manifest, or any folder when `resume` is false, is emptied first, with a log line naming
  // what differs. `owner`: this process holds the folder's lock (one run per output at a time)
  // and writes the manifest; the other ranks of an MPI job open it after the owner did.
  FrameCheckpoint(std::filesystem::path dir, const nlohmann::json& manifest, bool resume, bool owner);
  ~FrameCheckpoint() override;
  FrameCheckpoint(const FrameCheckpoint&) = delete;
  FrameCheckpoint& operator=(const FrameCheckpoint&) = delete;

  const std::filesystem::path& dir() const { return dir_; }
  // The anchors of the stream plan: a run with other anchors (another descriptor result) clears
  // the frames. Returns whether frames of the same anchors are kept.
  bool MatchAnchors(const std::vector<int>& anchors);
  // Whether frame f's results are on disk (any rank's), as seen now.
  bool Has(int frame) const override;
  int CountFrames() const override;
  // Atomic write; a failure (a full disk) throws naming the file and its reason (core/fs.h
  // WriteFileAtomic); sfm::RunSfm then says how many finished frames it kept.
  void Save(const FrameRecord& frame) override;
  // Reads and checks (size, header, checksum) frame f's results; throws gth::Error naming the file.
  FrameRecord Load(int frame) const;
  // Removes the folder (after the output was committed).
  void Remove();

 private:
  std::filesystem::path FramePath(int frame) const;
  void ClearFrames() const;
  void RemovePartialWrites() const;
  // Removes the frame files that no longer read back (a crash of the storage, a full disk, a bad
  // copy while the run was down), with one warning line; returns how many.
  int RemoveDamagedFrames() const;
  std::filesystem::path dir_;
  int lock_fd_ = -1;
  bool owner_;
};

}  // namespace gth::sfm
