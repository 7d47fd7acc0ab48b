// The .npy / .npz reader against files NumPy itself wrote (tests/data/npy, made with numpy 1.24:
// np.save, np.savez, np.savez_compressed, format.write_array version 2.0) and against forged
// headers: every value read back exactly, every refusal one line naming the file and the problem.
#include "core/npy.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/fs.h"
#include "test_util.h"

namespace gth {
namespace {

using testing::DataPath;
using testing::ThrowsWith;

void ExpectTheNumpyArrays(const NpyArrays& f) {
  EXPECT_EQ(f.names(), (std::vector<std::string>{"a", "b", "c", "d", "e"}));
  const Tensor a = f.GetFloat("a");
  ASSERT_EQ(a.shape(), (Shape{2, 3, 4}));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(a[i], i * 0.5f - 3) << i;
  EXPECT_EQ(f.Info("a").descr, "<f4");
  const Tensor b = f.GetFloat("b");
  ASSERT_EQ(b.shape(), (Shape{2, 2}));
  EXPECT_EQ(b[0], 1.5f);
  EXPECT_EQ(b[1], -2.25f);
  EXPECT_EQ(b[2], 1e-3f);
  EXPECT_EQ(b[3], 7.0f);
  const Tensor c = f.GetFloat("c");
  EXPECT_EQ(f.Info("c").dtype, DType::kI16);
  EXPECT_EQ(c[0], 1);
  EXPECT_EQ(c[1], -2);
  EXPECT_EQ(c[2], 300);
  const Tensor d = f.GetFloat("d");
  EXPECT_EQ(d[0], 0.5f);
  EXPECT_EQ(d[1], -1.0f);
  EXPECT_EQ(d[2], 65504.0f);
  const Tensor e = f.GetFloat("e");
  EXPECT_EQ(e.shape(), Shape{});
  EXPECT_EQ(e.numel(), 1);
  EXPECT_EQ(e[0], 3.25f);
}

TEST(Npz, StoredArchiveFromNumpy) { ExpectTheNumpyArrays(NpyArrays::Open(DataPath("npy/stored.npz"))); }

TEST(Npz, DeflatedArchiveFromNumpy) { ExpectTheNumpyArrays(NpyArrays::Open(DataPath("npy/deflated.npz"))); }

TEST(Npz, ArchiveFromMemory) {
  std::FILE* fp = std::fopen(DataPath("npy/deflated.npz").c_str(), "rb");
  ASSERT_TRUE(fp);
  std::vector<uint8_t> bytes(4096);
  bytes.resize(std::fread(bytes.data(), 1, bytes.size(), fp));
  std::fclose(fp);
  ExpectTheNumpyArrays(NpyArrays::FromZipBuffer(bytes.data(), bytes.size(), "mem"));
}

TEST(Npz, SingleNpyFilesOfBothVersions) {
  for (const char* name : {"npy/single.npy", "npy/v2.npy"}) {
    const NpyArrays f = NpyArrays::Open(DataPath(name));
    ASSERT_EQ(f.names().size(), 1u) << name;
    const std::string key = f.names()[0];
    const Tensor a = f.GetFloat(key);
    ASSERT_EQ(a.shape(), (Shape{2, 3, 4}));
    EXPECT_EQ(a[23], 23 * 0.5f - 3);
  }
}

TEST(NpyWriter, WritesWhatNumpySaveWrites) {
  // numpy.save's own file, written again from its array: the same bytes.
  const std::string reference = DataPath("npy/single.npy");
  const Tensor a = NpyArrays::Open(reference).GetFloat("single");
  TempDirectory dir("npy_write");
  const std::string path = (dir.path() / "a.npy").string();
  WriteNpyFloat32(path, a.data(), a.shape());
  EXPECT_EQ(ReadTextFile(path), ReadTextFile(reference));
  // One axis ("(5,)") and none ("()"), read back, the data 64-byte aligned as NumPy's.
  const float values[5] = {1, 2, 3, 4, 5};
  for (const Shape& shape : {Shape{5}, Shape{}}) {
    WriteNpyFloat32(path, values, shape);
    const NpyArrays back = NpyArrays::Open(path);
    EXPECT_EQ(back.Info("a").shape, shape);
    EXPECT_EQ(back.Info("a").data_offset % 64, 0u);
    const Tensor t = back.GetFloat("a");
    for (int64_t i = 0; i < t.numel(); ++i) EXPECT_EQ(t[i], values[i]);
  }
}

TEST(Npz, UnreadableMembersAreRefusedOnlyWhenAskedFor) {
  // The VGGT demo's archive holds a pickled pose_enc_list next to the arrays.
  const NpyArrays f = NpyArrays::Open(DataPath("npy/with_object.npz"));
  EXPECT_EQ(f.GetFloat("a").numel(), 24);
  EXPECT_TRUE(ThrowsWith([&] { f.GetFloat("pose_enc_list"); }, {"with_object.npz:pose_enc_list.npy", "'|O'"}));
  EXPECT_TRUE(ThrowsWith([&] { f.GetFloat("missing"); }, {"with_object.npz", "no array 'missing'"}));
}

TEST(Npz, RefusesWhatItDoesNotRead) {
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("npy/fortran.npy")).GetFloat("fortran"); },
                         {"fortran.npy", "Fortran-ordered"}));
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("npy/bigendian.npy")); }, {"bigendian.npy", "big-endian"}));
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("npy/object.npy")); }, {"object.npy", "'|O'"}));
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("npy/structured.npy")); }, {"structured.npy", "structured"}));
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("npy/nothing-here.npz")); }, {"nothing-here.npz", "cannot open"}));
  EXPECT_TRUE(ThrowsWith([] { NpyArrays::Open(DataPath("fixtures/vggt_tiny.json")); }, {"vggt_tiny.json", "neither"}));
}

std::vector<uint8_t> Npy(const std::string& header, size_t data_bytes, int version = 1) {
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', static_cast<uint8_t>(version), 0};
  const size_t n = header.size();
  out.push_back(n & 0xff);
  out.push_back((n >> 8) & 0xff);
  if (version > 1) {
    out.push_back((n >> 16) & 0xff);
    out.push_back((n >> 24) & 0xff);
  }
  out.insert(out.end(), header.begin(), header.end());
  out.resize(out.size() + data_bytes, 0);
  return out;
}

TEST(NpyHeaderParser, ReadsNumpysLiteral) {
  const auto b = Npy("{'descr': '<f8', 'fortran_order': False, 'shape': (3, 0, 2), }          \n", 0);
  const NpyHeader h = ParseNpyHeader(b.data(), b.size(), "x.npy");
  EXPECT_EQ(h.dtype, DType::kF64);
  EXPECT_EQ(h.shape, (Shape{3, 0, 2}));
  EXPECT_EQ(h.data_bytes, 0);
  EXPECT_EQ(h.data_offset, b.size());
  const auto one = Npy("{\"shape\": (5,), \"fortran_order\": False, \"descr\": \"|u1\"}\n", 5, 3);
  const NpyHeader h1 = ParseNpyHeader(one.data(), one.size(), "y.npy");
  EXPECT_EQ(h1.shape, Shape{5});
  EXPECT_EQ(h1.data_bytes, 5);
}

TEST(NpyHeaderParser, ForgedHeadersAreOneLineErrors) {
  struct Case {
    std::string header, needle;
  };
  const std::vector<Case> cases = {
      {"{'descr': '<f4', 'fortran_order': False}", "needs descr, fortran_order and shape"},
      {"{'descr': '<c8', 'fortran_order': False, 'shape': (2,), }", "unsupported .npy dtype '<c8'"},
      {"{'descr': '<f4', 'fortran_order': Maybe, 'shape': (2,), }", "fortran_order"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (-2,), }", "expected a dimension"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999, 99999999999), }", "too large"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x': 1}", "unknown key 'x'"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (2,) } trailing", "text after the dict"},
      {"{'descr': '<f4", "unterminated string"},
      {"", "expected '{'"},
  };
  for (const Case& c : cases) {
    const auto b = Npy(c.header, 0);
    EXPECT_TRUE(ThrowsWith([&] { ParseNpyHeader(b.data(), b.size(), "forged.npy"); }, {"forged.npy", c.needle}))
        << c.header;
  }
  auto b = Npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", 0);
  b[6] = 9;
  EXPECT_TRUE(ThrowsWith([&] { ParseNpyHeader(b.data(), b.size(), "v.npy"); }, {"v.npy", "version 9"}));
  b = Npy("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", 0);
  EXPECT_TRUE(ThrowsWith([&] { ParseNpyHeader(b.data(), b.size() - 5, "cut.npy"); }, {"cut.npy", "truncated"}));
  b[0] = 'X';
  EXPECT_TRUE(ThrowsWith([&] { ParseNpyHeader(b.data(), b.size(), "m.npy"); }, {"m.npy", "bad magic"}));
}

}  // namespace
}  // namespace gth
