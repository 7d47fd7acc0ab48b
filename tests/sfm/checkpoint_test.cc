// Frame checkpoints: bit-exact round trips, damaged files refused with their name, and a folder
// from another run (weights, options, images, anchors) or --no-resume never reused.
#include "sfm/checkpoint.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <functional>

#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace gth::sfm {
namespace {

FrameRecord Frame(int f, bool points) {
  FrameRecord r;
  r.frame = f;
  r.arrays["camera_token"] = Tensor::Empty({6});
  r.arrays["depth"] = Tensor::Empty({3, 4});
  r.arrays["depth_conf"] = Tensor::Empty({3, 4});
  if (points) r.arrays["world_points"] = Tensor::Empty({3, 4, 3});
  float v = 0.1f * f;
  for (auto& [name, t] : r.arrays)
    for (int64_t i = 0; i < t.numel(); ++i) t[i] = (v = v * 1.7f + 0.3f) - 1e-7f;
  r.arrays["empty"] = Tensor();  // not stored
  return r;
}

void ExpectBitwise(const Tensor& a, const Tensor& b) {
  ASSERT_EQ(a.shape(), b.shape());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(float) * a.numel()), 0);
}

// What `fn` logs (gtest's capture of file descriptor 2).
std::string LogOf(const std::function<void()>& fn) {
  ::testing::internal::CaptureStderr();
  fn();
  return ::testing::internal::GetCapturedStderr();
}

nlohmann::json Manifest(const std::string& weights = "w1") {
  return {{"format", 1}, {"weights", weights}, {"options", {{"k", 2}}}, {"images", "i1"}};
}

TEST(FrameCheckpoint, RoundTripsBitForBit) {
  TempDirectory tmp;
  FrameCheckpoint c(tmp.path() / ".out.checkpoint", Manifest(), true, true);
  for (bool points : {false, true}) {
    const FrameRecord f = Frame(points ? 7 : 3, points);
    EXPECT_FALSE(c.Has(f.frame));
    c.Save(f);
    EXPECT_TRUE(c.Has(f.frame));
    const FrameRecord g = c.Load(f.frame);
    EXPECT_EQ(g.frame, f.frame);
    EXPECT_EQ(g.arrays.size(), f.arrays.size() - 1);
    EXPECT_EQ(g.arrays.count("empty"), 0u);
    for (const auto& [name, t] : g.arrays) ExpectBitwise(t, f.arrays.at(name));
  }
  EXPECT_EQ(c.CountFrames(), 2);
}

TEST(FrameCheckpoint, DamagedFilesAreRefusedByName) {
  TempDirectory tmp;
  FrameCheckpoint c(tmp.path() / ".out.checkpoint", Manifest(), true, true);
  c.Save(Frame(1, true));
  const fs::path file = c.dir() / "frame_000001.bin";
  const std::string good = ReadTextFile(file.string());
  auto expect_refused = [&](const std::string& bytes, const std::string& what) {
    WriteTextFileAtomic(file.string(), bytes);
    try {
      c.Load(1);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x10;
  expect_refused(flipped, "checksum mismatch");
  expect_refused(good.substr(0, good.size() - 9), "cut short");
  expect_refused(good + "x", "trailing bytes");
  expect_refused("short", "not a gth-sfm frame checkpoint");
  expect_refused(std::string(good.size(), 'x'), "not a gth-sfm frame checkpoint");
  // A valid file of another frame under this frame's name.
  c.Save(Frame(2, false));
  expect_refused(ReadTextFile((c.dir() / "frame_000002.bin").string()), "holds frame 2");
}

TEST(FrameCheckpoint, AnotherRunsFramesAreNeverReused) {
  TempDirectory tmp;
  const fs::path dir = tmp.path() / ".out.checkpoint";
  {
    FrameCheckpoint c(dir, Manifest(), true, true);
    EXPECT_FALSE(c.MatchAnchors({0, 4}));  // a new folder has none
    c.Save(Frame(1, false));
  }
  {  // the same run: kept
    FrameCheckpoint c(dir, Manifest(), true, true);
    EXPECT_EQ(c.CountFrames(), 1);
    EXPECT_TRUE(c.MatchAnchors({0, 4}));
    EXPECT_EQ(c.CountFrames(), 1);
  }
  {  // other anchors: cleared, with a line saying why
    FrameCheckpoint c(dir, Manifest(), true, true);
    const std::string log = LogOf([&] { EXPECT_FALSE(c.MatchAnchors({0, 5})); });
    EXPECT_NE(log.find("the anchors changed"), std::string::npos) << log;
    EXPECT_EQ(c.CountFrames(), 0);
    c.Save(Frame(1, false));
  }
  {  // other weights
    std::string log = LogOf([&] { FrameCheckpoint c(dir, Manifest("w2"), true, true); });
    EXPECT_NE(log.find("not resuming 1 finished frame(s): the weights changed"), std::string::npos) << log;
  }
  {  // --no-resume
    FrameCheckpoint c(dir, Manifest("w2"), true, true);
    c.Save(Frame(3, false));
  }
  std::string log = LogOf([&] {
    FrameCheckpoint c(dir, Manifest("w2"), false, true);
    EXPECT_EQ(c.CountFrames(), 0);
  });
  EXPECT_NE(log.find("--no-resume"), std::string::npos) << log;
}

// A frame file damaged while the run was down (bytes flipped, cut short) is found when the folder
// is opened again, said in one line for all of them, and removed so that the frame is computed
// again; the sound frames are kept. An unreadable manifest keeps nothing.
TEST(FrameCheckpoint, DamagedFramesAreFoundAtResumeAndComputedAgain) {
  TempDirectory tmp;
  const fs::path dir = tmp.path() / ".out.checkpoint";
  {
    FrameCheckpoint c(dir, Manifest(), true, true);
    for (int f : {1, 2, 3, 4}) c.Save(Frame(f, true));
  }
  const fs::path flipped = dir / "frame_000002.bin", cut = dir / "frame_000003.bin";
  std::string bytes = ReadTextFile(flipped.string());
  for (size_t i = bytes.size() - 72; i < bytes.size() - 8; ++i) bytes[i] = static_cast<char>(~bytes[i]);  // 64 data bytes
  WriteTextFileAtomic(flipped.string(), bytes);
  bytes = ReadTextFile(cut.string());
  WriteTextFileAtomic(cut.string(), bytes.substr(0, bytes.size() / 2));
  std::string log;
  {
    log = LogOf([&] {
      FrameCheckpoint c(dir, Manifest(), true, true);
      EXPECT_TRUE(c.Has(1));
      EXPECT_FALSE(c.Has(2));
      EXPECT_FALSE(c.Has(3));
      EXPECT_TRUE(c.Has(4));
      EXPECT_EQ(c.CountFrames(), 2);
      ExpectBitwise(c.Load(4).arrays.at("depth"), Frame(4, true).arrays.at("depth"));
    });
  }
  EXPECT_NE(log.find("2 finished frame file(s) damaged since they were written, computed again: "
                     "frame_000002.bin (checksum mismatch"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("frame_000003.bin (cut short ("), std::string::npos) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  WriteTextFileAtomic((dir / "manifest.json").string(), "{\"format\": 1, \"wei");
  log = LogOf([&] {
    FrameCheckpoint c(dir, Manifest(), true, true);
    EXPECT_EQ(c.CountFrames(), 0);
  });
  EXPECT_NE(log.find("not resuming 2 finished frame(s): its manifest is unreadable"), std::string::npos) << log;
}

TEST(FrameCheckpoint, OneRunPerOutputAtATime) {
  TempDirectory tmp;
  const fs::path dir = tmp.path() / ".out.checkpoint";
  FrameCheckpoint first(dir, Manifest(), true, true);
  try {
    FrameCheckpoint second(dir, Manifest(), true, true);
    ADD_FAILURE() << "a second owner was let in";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another gth-sfm run is writing this output now"), std::string::npos) << e.what();
  }
  first.Remove();
  EXPECT_FALSE(fs::exists(dir));
}

TEST(FrameCheckpoint, FolderBesideTheOutput) {
  EXPECT_EQ(CheckpointDirFor("runs/out"), fs::path("runs/.out.checkpoint"));
  EXPECT_EQ(CheckpointDirFor("runs/out/"), fs::path("runs/.out.checkpoint"));
  EXPECT_EQ(CheckpointDirFor("out"), fs::path("./.out.checkpoint"));
}

TEST(FileDigest, ChangesWithTheBytes) {
  TempDirectory tmp;
  const std::string path = (tmp.path() / "w.bin").string();
  std::string bytes(5 << 20, 'a');
  WriteTextFileAtomic(path, bytes);
  const std::string a = FileDigest(path);
  EXPECT_EQ(FileDigest(path), a);
  bytes[0] = 'b';  // the header
  WriteTextFileAtomic(path, bytes);
  EXPECT_NE(FileDigest(path), a);
  bytes.push_back('c');  // the size
  WriteTextFileAtomic(path, bytes);
  const std::string c = FileDigest(path);
  EXPECT_NE(c, a);
  bytes[(bytes.size() / 16) * 3 + bytes.size() / 32] = 'z';  // a sampled block
  WriteTextFileAtomic(path, bytes);
  EXPECT_NE(FileDigest(path), c);
}

}  // namespace
}  // namespace gth::sfm
