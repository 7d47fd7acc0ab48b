// Decoding: every supported layout decodes to the expected RGB bytes, EXIF orientation is read
// for each container (applied only when asked), and bad input fails with one line naming the file.
#include "image/image.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>

#include "core/check.h"
#include "core/fs.h"
#include "image/exif.h"
#include "image_test_util.h"
#include "test_util.h"

namespace gth::image {
namespace {

using testing::Bytes;

// PIL's alpha_composite(white, im) in closed form (image.cc explains why it is exact).
uint8_t OverWhiteClosedForm(int c, int a) {
  return static_cast<uint8_t>(std::lround(c * a / 255.0) + 255 - a);
}

std::string Write(const TempDirectory& dir, const std::string& name, const Bytes& bytes) {
  const std::string path = (dir.path() / name).string();
  testing::WriteBytes(path, bytes);
  return path;
}

std::string WriteCv(const TempDirectory& dir,
                    const std::string& name,
                    const cv::Mat& m,
                    const std::vector<int>& params = {}) {
  const std::string path = (dir.path() / name).string();
  EXPECT_TRUE(cv::imwrite(path, m, params)) << path;
  return path;
}

Bytes Encode(const std::string& ext, const cv::Mat& m, const std::vector<int>& params = {}) {
  std::vector<uchar> out;
  EXPECT_TRUE(cv::imencode(ext, m, out, params));
  return Bytes(out.begin(), out.end());
}

// BGR(A) cv::Mat -> the RgbImage we expect after dropping alpha.
RgbImage FromBgr(const cv::Mat& m) {
  RgbImage out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) {
      const uint8_t* s = m.ptr<uint8_t>(y) + x * m.channels();
      out.Pixel(x, y)[0] = s[2];
      out.Pixel(x, y)[1] = s[1];
      out.Pixel(x, y)[2] = s[0];
    }
  }
  return out;
}

cv::Mat RandomMat(int rows, int cols, int type, uint32_t seed) {
  cv::Mat m(rows, cols, type);
  cv::theRNG().state = seed;
  cv::randu(m, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  return m;
}

::testing::AssertionResult SameImage(const RgbImage& a, const RgbImage& b) {
  if (a.width != b.width || a.height != b.height) {
    return ::testing::AssertionFailure()
           << a.width << "x" << a.height << " vs " << b.width << "x" << b.height;
  }
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      if (std::memcmp(a.Pixel(x, y), b.Pixel(x, y), 3) != 0) {
        return ::testing::AssertionFailure()
               << "pixel (" << x << ", " << y << "): " << int(a.Pixel(x, y)[0]) << ","
               << int(a.Pixel(x, y)[1]) << "," << int(a.Pixel(x, y)[2]) << " vs "
               << int(b.Pixel(x, y)[0]) << "," << int(b.Pixel(x, y)[1]) << ","
               << int(b.Pixel(x, y)[2]);
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// ------------------------------------------------------------------------------ formats / depths

TEST(LoadImage, EightBitRgbPngAndBmpAreExact) {
  TempDirectory dir;
  const cv::Mat bgr = RandomMat(37, 53, CV_8UC3, 1);
  for (const char* name : {"a.png", "a.bmp", "a.tif"}) {
    const LoadedImage im = LoadImage(WriteCv(dir, name, bgr));
    EXPECT_TRUE(SameImage(im.rgb, FromBgr(bgr))) << name;
    EXPECT_EQ(im.source_channels, 3) << name;
    EXPECT_EQ(im.source_bit_depth, 8) << name;
    EXPECT_EQ(im.exif.orientation, 1) << name;
  }
}

TEST(LoadImage, GrayIsReplicated) {
  TempDirectory dir;
  const cv::Mat gray = RandomMat(20, 31, CV_8UC1, 2);
  for (const char* name : {"g.png", "g.bmp", "g.tiff"}) {
    const LoadedImage im = LoadImage(WriteCv(dir, name, gray));
    ASSERT_EQ(im.rgb.width, 31);
    ASSERT_EQ(im.rgb.height, 20);
    EXPECT_EQ(im.source_channels, 1) << name;
    for (int y = 0; y < 20; ++y) {
      for (int x = 0; x < 31; ++x) {
        const uint8_t g = gray.at<uint8_t>(y, x);
        const uint8_t* p = im.rgb.Pixel(x, y);
        ASSERT_TRUE(p[0] == g && p[1] == g && p[2] == g) << name << " (" << x << ", " << y << ")";
      }
    }
  }
}

// 16-bit -> 8-bit is round(v * 255 / 65535) (image.h), for colour and gray, PNG and TIFF.
TEST(LoadImage, SixteenBitIsRescaledWithRounding) {
  TempDirectory dir;
  cv::Mat bgr16 = RandomMat(9, 40, CV_16UC3, 3);
  // Include the edges of the rounding rule: 128 -> 0, 129 -> 1, 257k -> k, 65535 -> 255.
  const uint16_t edges[] = {
      0, 128, 129, 385, 386, 257, 257 * 77, 257 * 77 + 128, 257 * 77 + 129, 65407, 65408, 65535};
  for (int i = 0; i < 12; ++i) bgr16.at<cv::Vec3w>(0, i) = cv::Vec3w(edges[i], edges[i], edges[i]);
  const cv::Mat gray16 = RandomMat(9, 40, CV_16UC1, 4);
  auto expect8 = [](uint16_t v) { return static_cast<uint8_t>(std::lround(v * 255.0 / 65535.0)); };
  for (const char* name : {"c16.png", "c16.tiff"}) {
    const LoadedImage im = LoadImage(WriteCv(dir, name, bgr16));
    EXPECT_EQ(im.source_bit_depth, 16) << name;
    EXPECT_EQ(im.source_channels, 3) << name;
    for (int y = 0; y < 9; ++y) {
      for (int x = 0; x < 40; ++x) {
        const cv::Vec3w v = bgr16.at<cv::Vec3w>(y, x);
        const uint8_t* p = im.rgb.Pixel(x, y);
        ASSERT_EQ(p[0], expect8(v[2])) << name << " " << v[2];
        ASSERT_EQ(p[1], expect8(v[1])) << name;
        ASSERT_EQ(p[2], expect8(v[0])) << name;
      }
    }
  }
  for (const char* name : {"g16.png", "g16.tiff"}) {
    const LoadedImage im = LoadImage(WriteCv(dir, name, gray16));
    EXPECT_EQ(im.source_bit_depth, 16) << name;
    EXPECT_EQ(im.source_channels, 1) << name;
    for (int y = 0; y < 9; ++y) {
      for (int x = 0; x < 40; ++x) {
        const uint8_t want = expect8(gray16.at<uint16_t>(y, x));
        const uint8_t* p = im.rgb.Pixel(x, y);
        ASSERT_TRUE(p[0] == want && p[1] == want && p[2] == want) << name;
      }
    }
  }
}

TEST(LoadImage, FloatTiffIsClampedToUnitRange) {
  TempDirectory dir;
  cv::Mat f(1, 4, CV_32FC3);
  f.at<cv::Vec3f>(0, 0) = cv::Vec3f(0.f, 0.5f, 1.f);
  f.at<cv::Vec3f>(0, 1) = cv::Vec3f(-1.f, 2.f, 0.25f);
  f.at<cv::Vec3f>(0, 2) = cv::Vec3f(1.f / 255, 254.4f / 255, 0.999f);
  f.at<cv::Vec3f>(0, 3) = cv::Vec3f(std::nanf(""), 0.f, 0.f);
  // Uncompressed: OpenCV's default for 3-channel float TIFF is lossy LogLuv.
  const LoadedImage im = LoadImage(WriteCv(dir, "f.tiff", f, {cv::IMWRITE_TIFF_COMPRESSION, 1}));
  EXPECT_EQ(im.source_bit_depth, 32);
  const uint8_t want[4][3] = {{255, 128, 0}, {64, 255, 0}, {255, 254, 1}, {0, 0, 0}};  // R,G,B
  for (int x = 0; x < 4; ++x) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(im.rgb.Pixel(x, 0)[c], want[x][c]) << x << " " << c;
  }
}

// Every (colour, alpha) pair: PIL's integer composite on white, and dropping alpha.
TEST(LoadImage, RgbaPngIsCompositedOnWhiteLikePil) {
  TempDirectory dir;
  cv::Mat bgra(256, 256, CV_8UC4);
  for (int a = 0; a < 256; ++a) {
    for (int c = 0; c < 256; ++c) bgra.at<cv::Vec4b>(a, c) = cv::Vec4b(c, 255 - c, c / 2, a);
  }
  const std::string path = WriteCv(dir, "rgba.png", bgra);
  const LoadedImage im = LoadImage(path);
  EXPECT_EQ(im.source_channels, 4);
  for (int a = 0; a < 256; ++a) {
    for (int c = 0; c < 256; ++c) {
      const uint8_t* p = im.rgb.Pixel(c, a);
      ASSERT_EQ(p[0], OverWhiteClosedForm(c / 2, a)) << c << " " << a;
      ASSERT_EQ(p[1], OverWhiteClosedForm(255 - c, a)) << c << " " << a;
      ASSERT_EQ(p[2], OverWhiteClosedForm(c, a)) << c << " " << a;
    }
  }
  const LoadedImage dropped = LoadImage(path, LoadOptions{true, AlphaMode::kDiscard});
  EXPECT_TRUE(SameImage(dropped.rgb, FromBgr(bgra)));
  // Also the RGBA fixture image: fully transparent pixels must come out white.
}

// cv::imwrite cannot write 2-channel images, so the gray+alpha PNG is built by hand.
TEST(LoadImage, GrayAlphaPngIsCompositedOnWhite) {
  TempDirectory dir;
  Bytes samples;
  for (int a = 0; a < 256; a += 5) {
    for (int g = 0; g < 256; g += 3) samples.insert(samples.end(), {uint8_t(g), uint8_t(a)});
  }
  const int w = (255 / 3) + 1, h = (255 / 5) + 1;
  const std::string path = Write(dir, "la.png", testing::EncodePng(samples, w, h, 2));
  const LoadedImage im = LoadImage(path);
  const LoadedImage dropped = LoadImage(path, LoadOptions{true, AlphaMode::kDiscard});
  ASSERT_EQ(im.rgb.width, w);
  ASSERT_EQ(im.rgb.height, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const uint8_t want = OverWhiteClosedForm(3 * x, 5 * y);
      const uint8_t* p = im.rgb.Pixel(x, y);
      ASSERT_TRUE(p[0] == want && p[1] == want && p[2] == want) << x << " " << y;
      ASSERT_EQ(dropped.rgb.Pixel(x, y)[1], 3 * x);
    }
  }
}

TEST(LoadImage, RgbaTiffStraightAndUnassociatedAlphaGiveTheSameComposite) {
  TempDirectory dir;
  // OpenCV writes RGBA TIFFs without an ExtraSamples tag; the hand-made one says "unassociated"
  // (ExtraSamples = 2), which OpenCV's TIFF reader returns premultiplied.
  cv::Mat bgra(64, 256, CV_8UC4);
  Bytes rgba;
  for (int y = 0; y < 64; ++y) {
    for (int c = 0; c < 256; ++c) {
      const int a = (y * 4 + c) % 256;
      bgra.at<cv::Vec4b>(y, c) = cv::Vec4b(255 - c, c / 3, c, a);
      rgba.insert(rgba.end(), {uint8_t(c), uint8_t(c / 3), uint8_t(255 - c), uint8_t(a)});
    }
  }
  const LoadedImage written = LoadImage(WriteCv(dir, "cv.tiff", bgra));
  const LoadedImage handmade =
      LoadImage(Write(dir, "ua.tiff", testing::EncodeTiff(rgba, 256, 64, 4, 8, 0)));
  for (int y = 0; y < 64; ++y) {
    for (int c = 0; c < 256; ++c) {
      const int a = (y * 4 + c) % 256;
      const uint8_t want[3] = {OverWhiteClosedForm(c, a), OverWhiteClosedForm(c / 3, a),
                               OverWhiteClosedForm(255 - c, a)};
      ASSERT_EQ(std::memcmp(written.rgb.Pixel(c, y), want, 3), 0) << c << " " << y;
      ASSERT_EQ(std::memcmp(handmade.rgb.Pixel(c, y), want, 3), 0) << c << " " << y;
    }
  }
}

TEST(LoadImage, RgbaFixtureHasTranslucentPixelsAndNoneDarkerThanItsColour) {
  // The fixture alpha_300x200.png: composite >= colour everywhere (white can only lighten).
  const std::string path = gth::testing::DataPath("fixtures/preprocess_images/alpha_300x200.png");
  const LoadedImage composite = LoadImage(path);
  const LoadedImage raw = LoadImage(path, LoadOptions{true, AlphaMode::kDiscard});
  EXPECT_EQ(composite.source_channels, 4);
  int lighter = 0;
  for (size_t i = 0; i < raw.rgb.data.size(); ++i) {
    ASSERT_GE(composite.rgb.data[i], raw.rgb.data[i]);
    lighter += composite.rgb.data[i] > raw.rgb.data[i];
  }
  EXPECT_GT(lighter, 0);
}

// A JPEG whose entropy-coded data is damaged but that still ends with its end marker: libjpeg
// decodes it with grey blocks and a warning; we refuse it, naming the file and libjpeg's words,
// and nothing is printed by libjpeg itself.
TEST(LoadImage, CorruptJpegDataIsABadImage) {
  const Bytes good = Encode(".jpg", RandomMat(96, 128, CV_8UC3, 3), {cv::IMWRITE_JPEG_QUALITY, 90});
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(DecodeImage(good.data(), good.size(), "good.jpg").rgb.width, 128);
  Bytes bad = good;
  for (size_t i = bad.size() / 2; i < bad.size() / 2 + 40; ++i) bad[i] = static_cast<uint8_t>(i * 37);
  ASSERT_EQ(bad[bad.size() - 2], 0xFF);
  ASSERT_EQ(bad[bad.size() - 1], 0xD9);
  EXPECT_TRUE(gth::testing::ThrowsWith([&] { DecodeImage(bad.data(), bad.size(), "bad.jpg"); },
                         {"bad.jpg: corrupt JPEG data (libjpeg: Corrupt JPEG data", "grey blocks"}));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

// What the C libraries print on their own comes back as the file's warnings (and our log),
// never as raw lines on stderr: here libpng's for an ancillary chunk with a bad CRC, which it
// drops with a warning.
TEST(LoadImage, DecoderWarningsAreCapturedNotPrinted) {
  const Bytes plain = Encode(".png", RandomMat(8, 8, CV_8UC3, 5));
  Bytes png = testing::InsertPngChunk(plain, "tEXt", {'a', 0, 'b'});
  png[8 + 25 + 4 + 4 + 3] ^= 0xFF;  // the new chunk's CRC (after IHDR; length, type, 3 data bytes)
  ::testing::internal::CaptureStderr();
  const LoadedImage im = DecodeImage(png.data(), png.size(), "crc.png", LoadOptions{false, AlphaMode::kDiscard, false});
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(printed, "");
  ASSERT_EQ(im.warnings.size(), 1u);
  EXPECT_NE(im.warnings[0].find("libpng warning: tEXt: CRC error"), std::string::npos) << im.warnings[0];
  EXPECT_EQ(im.rgb.width, 8);
  // A failing file carries what the library said in its one-line error.
  const Bytes cut(plain.begin(), plain.begin() + static_cast<std::ptrdiff_t>(plain.size() / 2));
  EXPECT_TRUE(gth::testing::ThrowsWith([&] { DecodeImage(cut.data(), cut.size(), "cut.png"); },
                                       {"cut.png: cannot decode image", "libpng error"}));
}

// The image fuzzer's committed seeds (tests/data/fuzz/images, tests/fuzz/make_seeds.cc): one of
// every format and layout we read, each of which must decode.
TEST(FuzzSeeds, EveryImageSeedDecodes) {
  int seen = 0;
  for (const auto& e : std::filesystem::directory_iterator(gth::testing::DataPath("fuzz/images"))) {
    EXPECT_NO_THROW(LoadImage(e.path().string())) << e.path();
    ++seen;
  }
  EXPECT_GE(seen, 12);
}

// ---------------------------------------------------------------------------------- orientation

// 48x32 image of six flat 16x16 colour blocks (flat so that JPEG keeps them apart).
cv::Mat Blocks() {
  cv::Mat bgr(32, 48, CV_8UC3);
  const cv::Vec3b colours[6] = {{0, 0, 255},   {0, 255, 0},   {255, 0, 0},
                                {0, 255, 255}, {255, 0, 255}, {255, 255, 0}};
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 48; ++x) bgr.at<cv::Vec3b>(y, x) = colours[(y / 16) * 3 + x / 16];
  }
  return bgr;
}

// The default keeps the stored pixels, as COLMAP (PR 1406), VGGT's loader and MegaLoc's do;
// apply_exif_orientation rotates.
const LoadOptions kRotate{true};

TEST(LoadImage, ByDefaultTheStoredPixelsAreKeptWhateverTheExifOrientation) {
  const Bytes plain = Encode(".jpg", Blocks(), {cv::IMWRITE_JPEG_QUALITY, 95});
  const RgbImage stored = DecodeImage(plain.data(), plain.size(), "plain.jpg").rgb;
  for (int o = 1; o <= 8; ++o) {
    const Bytes jpeg = testing::InsertJpegExif(plain, o);
    const LoadedImage im = DecodeImage(jpeg.data(), jpeg.size(), "exif.jpg");
    EXPECT_EQ(im.exif.orientation, o);
    EXPECT_TRUE(SameImage(im.rgb, stored)) << "orientation " << o;
  }
}

TEST(LoadImage, JpegExifOrientationIsApplied) {
  const Bytes plain = Encode(".jpg", Blocks(), {cv::IMWRITE_JPEG_QUALITY, 95});
  const RgbImage stored = DecodeImage(plain.data(), plain.size(), "plain.jpg").rgb;
  ASSERT_EQ(stored.width, 48);
  for (int o = 1; o <= 8; ++o) {
    const Bytes jpeg = testing::InsertJpegExif(plain, o);
    const LoadedImage im = DecodeImage(jpeg.data(), jpeg.size(), "exif.jpg", kRotate);
    EXPECT_EQ(im.exif.orientation, o);
    // The APP1 segment does not change the compressed data, so the pixels are exactly the
    // plain decode moved by the reference transform...
    EXPECT_TRUE(SameImage(im.rgb, testing::Orient(stored, o))) << "orientation " << o;
    // ... and agree with OpenCV's own EXIF handling (IMREAD_COLOR applies it for JPEG).
    const cv::Mat cv_oriented = cv::imdecode(
        cv::Mat(1, static_cast<int>(jpeg.size()), CV_8U, const_cast<uint8_t*>(jpeg.data())),
        cv::IMREAD_COLOR);
    EXPECT_TRUE(SameImage(im.rgb, FromBgr(cv_oriented))) << "orientation " << o;
    const LoadedImage as_stored =
        DecodeImage(jpeg.data(), jpeg.size(), "exif.jpg", LoadOptions{false});
    EXPECT_TRUE(SameImage(as_stored.rgb, stored)) << "orientation " << o;
  }
}

TEST(LoadImage, JpegOrientationsThreeSixEightPutTheRedCornerWhereExpected) {
  // Stored: red block at the top-left. 3 (180): bottom-right. 6 (rotate clockwise): top-right.
  // 8 (rotate counter-clockwise): bottom-left.
  const Bytes plain = Encode(".jpg", Blocks(), {cv::IMWRITE_JPEG_QUALITY, 95});
  auto red_at = [](const RgbImage& im, int x, int y) {
    const uint8_t* p = im.Pixel(x, y);
    return p[0] > 200 && p[1] < 60 && p[2] < 60;
  };
  struct Case {
    int orientation, width, height, x, y;
  } cases[] = {{3, 48, 32, 40, 24}, {6, 32, 48, 24, 8}, {8, 32, 48, 8, 40}};
  for (const Case& c : cases) {
    const Bytes jpeg = testing::InsertJpegExif(plain, c.orientation);
    const RgbImage im = DecodeImage(jpeg.data(), jpeg.size(), "o.jpg", kRotate).rgb;
    EXPECT_EQ(im.width, c.width);
    EXPECT_EQ(im.height, c.height);
    EXPECT_TRUE(red_at(im, c.x, c.y)) << "orientation " << c.orientation;
    EXPECT_FALSE(red_at(im, 4, 4) && c.orientation != 1) << "orientation " << c.orientation;
  }
}

TEST(LoadImage, PngExifChunkOrientationIsApplied) {
  const cv::Mat bgr = RandomMat(5, 7, CV_8UC3, 9);
  const Bytes plain = Encode(".png", bgr);
  for (int o : {3, 6, 8}) {
    const Bytes png = testing::InsertPngChunk(plain, "eXIf", testing::ExifTiffBlock(o, false));
    const LoadedImage im = DecodeImage(png.data(), png.size(), "exif.png", kRotate);
    EXPECT_EQ(im.exif.orientation, o);
    EXPECT_TRUE(SameImage(im.rgb, testing::Orient(FromBgr(bgr), o))) << o;
    // OpenCV 4.6 applies PNG eXIf too, but only without IMREAD_UNCHANGED.
    const cv::Mat cv_oriented = cv::imdecode(
        cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<uint8_t*>(png.data())),
        cv::IMREAD_COLOR);
    EXPECT_TRUE(SameImage(im.rgb, FromBgr(cv_oriented))) << o;
  }
}

TEST(LoadImage, TiffOrientationIsAppliedOnceForEveryDepth) {
  TempDirectory dir;
  const int w = 5, h = 3;
  RgbImage stored(w, h);
  for (size_t i = 0; i < stored.data.size(); ++i) stored.data[i] = static_cast<uint8_t>(i * 5);
  Bytes samples16;
  for (uint8_t v : stored.data) {
    const uint16_t s = v * 257;
    samples16.insert(samples16.end(), {uint8_t(s & 0xFF), uint8_t(s >> 8)});
  }
  for (int o = 1; o <= 8; ++o) {
    for (int bits : {8, 16}) {
      const Bytes tiff = testing::EncodeTiff(bits == 8 ? stored.data : samples16, w, h, 3, bits, o);
      const LoadedImage im = DecodeImage(tiff.data(), tiff.size(), "o.tiff", kRotate);
      EXPECT_EQ(im.exif.orientation, o);
      EXPECT_TRUE(SameImage(im.rgb, testing::Orient(stored, o))) << o << " " << bits;
      const LoadedImage raw = DecodeImage(tiff.data(), tiff.size(), "o.tiff", LoadOptions{false});
      EXPECT_TRUE(SameImage(raw.rgb, stored)) << o << " " << bits;
    }
  }
}

TEST(ExifParser, IgnoresMalformedBlocks) {
  Bytes block = testing::ExifTiffBlock(6, true);
  EXPECT_EQ(ParseTiffOrientation(block.data(), block.size()), 6);
  for (size_t n = 0; n < block.size(); ++n) {  // every truncation is safe (and not 6 if cut)
    const int o = ParseTiffOrientation(block.data(), n);
    EXPECT_TRUE(o == 1 || (o == 6 && n >= 30)) << n;
  }
  Bytes bad = testing::ExifTiffBlock(9, false);  // out of range
  EXPECT_EQ(ParseTiffOrientation(bad.data(), bad.size()), 1);
  EXPECT_EQ(ReadExif(nullptr, 0).orientation, 1);
}

TEST(ExifParser, ReadsTheCameraMakeAndModel) {
  // The fixture block's Make is "gth" (inline, 4 bytes); no Model.
  const Bytes plain = Encode(".png", RandomMat(5, 7, CV_8UC3, 9));
  const Bytes png = testing::InsertPngChunk(plain, "eXIf", testing::ExifTiffBlock(1, false));
  EXPECT_EQ(ReadExif(png.data(), png.size()).Camera(), "gth");
  EXPECT_EQ(ReadExif(plain.data(), plain.size()).Camera(), "");
  // A big-endian block whose Make and Model are longer than 4 bytes (stored at an offset).
  const std::string make = "Canon  ", model = "Canon EOS 5D";  // trailing spaces are dropped
  Bytes t = {'M', 'M', 0, 42, 0, 0, 0, 8, 0, 2};
  const uint32_t values = 8 + 2 + 2 * 12 + 4;
  auto entry = [&](uint16_t tag, const std::string& text, uint32_t offset) {
    const uint32_t count = static_cast<uint32_t>(text.size() + 1);
    t.insert(t.end(), {static_cast<uint8_t>(tag >> 8), static_cast<uint8_t>(tag), 0, 2});
    for (uint32_t v : {count, offset}) {
      t.insert(t.end(), {static_cast<uint8_t>(v >> 24), static_cast<uint8_t>(v >> 16),
                         static_cast<uint8_t>(v >> 8), static_cast<uint8_t>(v)});
    }
  };
  entry(0x010F, make, values);
  entry(0x0110, model, values + static_cast<uint32_t>(make.size() + 1));
  t.insert(t.end(), {0, 0, 0, 0});
  for (const std::string& text : {make, model}) {
    t.insert(t.end(), text.begin(), text.end());
    t.push_back(0);
  }
  const Bytes tagged = testing::InsertPngChunk(plain, "eXIf", t);
  EXPECT_EQ(ReadExif(tagged.data(), tagged.size()).Camera(), "Canon Canon EOS 5D");
  // Every truncation of the block is read safely (the model needs all of it).
  for (size_t n = 0; n < t.size(); ++n) {
    const std::string got = ReadExif(t.data(), n).Camera();
    EXPECT_TRUE(got.empty() || got == "Canon") << n << " " << got;
  }
  EXPECT_EQ(ReadExif(t.data(), t.size()).Camera(), "Canon Canon EOS 5D");
}

// JPEG files written with OpenCV, then given an APP1 Exif segment built byte by byte
// (cv::imwrite writes no EXIF): the focal length and GPS tags are read from the file, the pixels
// are those of the file without them.
TEST(ExifParser, FocalLengthAndGpsFromRealJpegsWithAndWithoutTheTags) {
  TempDirectory dir;
  const cv::Mat bgr = RandomMat(30, 40, CV_8UC3, 5);
  const Bytes plain = Encode(".jpg", bgr, {cv::IMWRITE_JPEG_QUALITY, 95});
  const RgbImage stored = LoadImage(Write(dir, "plain.jpg", plain)).rgb;
  const LoadedImage none = LoadImage(Write(dir, "plain.jpg", plain));
  EXPECT_EQ(none.exif.focal_length_mm, 0);
  EXPECT_EQ(none.exif.focal_length_35mm, 0);
  EXPECT_FALSE(none.exif.gps);
  EXPECT_FALSE(FocalFromExif(none.exif, 40, 30));

  for (bool be : {false, true}) {
    // A phone: FocalLengthIn35mmFilm (and its true focal, which needs no table then).
    testing::ExifTags phone;
    phone.make = "Apple";
    phone.model = "iPhone 12";
    phone.focal_num = 42;
    phone.focal_den = 10;
    phone.focal_35mm = 26;
    phone.gps = true;
    phone.latitude_deg = 48.8583701;
    phone.longitude_deg = 2.2944813;
    phone.altitude_m = 35.5;
    const LoadedImage a =
        LoadImage(Write(dir, "phone.jpg", testing::InsertJpegApp1(plain, testing::CameraExifBlock(phone, be))));
    EXPECT_TRUE(SameImage(a.rgb, stored));
    EXPECT_EQ(a.exif.Camera(), "Apple iPhone 12");
    EXPECT_DOUBLE_EQ(a.exif.focal_length_mm, 4.2);
    EXPECT_EQ(a.exif.focal_length_35mm, 26);
    const std::optional<ExifFocal> fa = FocalFromExif(a.exif, 4032, 3024);
    ASSERT_TRUE(fa);  // the same diagonal field of view as 26 mm on 36 x 24 mm
    EXPECT_NEAR(fa->pixels, 26 * 5040 / std::sqrt(36.0 * 36 + 24 * 24), 1e-9);
    ASSERT_TRUE(a.exif.gps);
    EXPECT_NEAR(a.exif.gps->latitude_deg, 48.8583701, 1e-9);
    EXPECT_NEAR(a.exif.gps->longitude_deg, 2.2944813, 1e-9);
    EXPECT_NEAR(a.exif.gps->altitude_m, 35.5, 1e-9);

    // A drone without the 35 mm focal: FocalLength and the table's 13.2 mm sensor; south, west,
    // below sea level.
    testing::ExifTags drone;
    drone.make = "DJI";
    drone.model = "FC6310";
    drone.focal_num = 88;
    drone.focal_den = 10;
    drone.gps = true;
    drone.latitude_deg = -33.8567844;
    drone.longitude_deg = -151.2152967;
    drone.altitude_m = -12.25;
    const LoadedImage b =
        LoadImage(Write(dir, "drone.jpg", testing::InsertJpegApp1(plain, testing::CameraExifBlock(drone, be))));
    EXPECT_TRUE(SameImage(b.rgb, stored));
    const std::optional<ExifFocal> fb = FocalFromExif(b.exif, 5472, 3648);
    ASSERT_TRUE(fb);
    EXPECT_NEAR(fb->pixels, 8.8 * 5472 / 13.2, 1e-9);
    EXPECT_NE(fb->from.find("13.2 mm sensor"), std::string::npos) << fb->from;
    ASSERT_TRUE(b.exif.gps);
    EXPECT_NEAR(b.exif.gps->latitude_deg, -33.8567844, 1e-9);
    EXPECT_NEAR(b.exif.gps->longitude_deg, -151.2152967, 1e-9);
    EXPECT_NEAR(b.exif.gps->altitude_m, -12.25, 1e-9);

    // FocalLength of a camera the table does not know: no focal in pixels.
    testing::ExifTags unknown = drone;
    unknown.model = "FC9999";
    unknown.gps = false;
    const LoadedImage c =
        LoadImage(Write(dir, "unknown.jpg", testing::InsertJpegApp1(plain, testing::CameraExifBlock(unknown, be))));
    EXPECT_DOUBLE_EQ(c.exif.focal_length_mm, 8.8);
    EXPECT_FALSE(FocalFromExif(c.exif, 5472, 3648));
    EXPECT_FALSE(c.exif.gps);

    // Every truncation of the block reads safely: each value whole or absent.
    const Bytes block = testing::CameraExifBlock(phone, be);
    for (size_t n = 0; n < block.size(); ++n) {
      const ExifData e = ReadExif(block.data(), n);  // a TIFF block is read as a TIFF file
      EXPECT_TRUE(e.focal_length_35mm == 0 || e.focal_length_35mm == 26) << n;
      EXPECT_TRUE(!e.gps || std::abs(e.gps->latitude_deg - 48.8583701) < 1e-9) << n;
    }
    EXPECT_TRUE(ReadExif(block.data(), block.size()).gps);
  }
}

TEST(ExifParser, SensorTableMatchesModelAndMake) {
  EXPECT_EQ(SensorWidthMm("NIKON CORPORATION", "NIKON D800"), 35.9);
  EXPECT_EQ(SensorWidthMm("Canon", " canon eos 5d mark ii "), 36.0);
  EXPECT_EQ(SensorWidthMm("Canon", "Canon EOS 5D"), 35.8);
  EXPECT_EQ(SensorWidthMm("Sony", "NIKON D800"), 0);  // the make must agree
  EXPECT_EQ(SensorWidthMm("", ""), 0);
}

// -------------------------------------------------------------------------------- bad input

void ExpectErrorNaming(const std::function<void()>& f,
                       const std::string& name,
                       const std::string& problem) {
  try {
    f();
    ADD_FAILURE() << "no error for " << name;
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(name), std::string::npos) << what;
    EXPECT_NE(what.find(problem), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(LoadImage, BadInputThrowsOneLineNamingTheFile) {
  TempDirectory dir;
  const Bytes png = Encode(".png", RandomMat(64, 64, CV_8UC3, 5));
  const Bytes jpeg = Encode(".jpg", RandomMat(64, 64, CV_8UC3, 6));
  std::mt19937 rng(7);
  Bytes noise(4096);
  for (uint8_t& b : noise) b = static_cast<uint8_t>(rng());

  const std::string missing = (dir.path() / "missing.png").string();
  ExpectErrorNaming([&] { LoadImage(missing); }, missing, "no such file");
  const std::string empty = Write(dir, "empty.jpg", {});
  ExpectErrorNaming([&] { LoadImage(empty); }, empty, "empty file");
  const std::string trunc_png =
      Write(dir, "trunc.png", Bytes(png.begin(), png.begin() + png.size() / 2));
  ExpectErrorNaming([&] { LoadImage(trunc_png); }, trunc_png, "cannot decode");
  const std::string trunc_jpg =
      Write(dir, "trunc.jpg", Bytes(jpeg.begin(), jpeg.begin() + jpeg.size() * 2 / 3));
  ExpectErrorNaming([&] { LoadImage(trunc_jpg); }, trunc_jpg, "truncated");
  const std::string random = Write(dir, "random.jpg", noise);
  ExpectErrorNaming([&] { LoadImage(random); }, random, "not a supported image format");
  Bytes png_noise = noise;  // a PNG signature followed by garbage reaches the decoder
  std::copy(png.begin(), png.begin() + 8, png_noise.begin());
  const std::string random_png = Write(dir, "random.png", png_noise);
  ExpectErrorNaming([&] { LoadImage(random_png); }, random_png, "cannot decode");
  Bytes dicom = png_noise;  // OpenCV would give this to GDCM, which can abort()
  std::memcpy(dicom.data() + 128, "DICM", 4);
  const std::string dicom_path = Write(dir, "scan.png", dicom);
  ExpectErrorNaming([&] { LoadImage(dicom_path); }, dicom_path, "DICOM");
  const std::string folder = (dir.path() / "folder.png").string();
  std::filesystem::create_directory(folder);
  ExpectErrorNaming([&] { LoadImage(folder); }, folder, "directory");
  const std::string text = Write(dir, "notes.png", Bytes{'h', 'e', 'l', 'l', 'o'});
  ExpectErrorNaming([&] { LoadImage(text); }, text, "not a supported image format");
  if (::geteuid() != 0) {  // root reads anything
    const std::string locked = Write(dir, "locked.png", png);
    ::chmod(locked.c_str(), 0);
    ExpectErrorNaming([&] { LoadImage(locked); }, locked, "cannot open");
  }
  ExpectErrorNaming([&] { DecodeImage(nullptr, 0, "buffer"); }, "buffer", "empty");
}

TEST(LoadImage, EveryTruncationOfAPngOrJpegFailsCleanly) {
  const Bytes png = Encode(".png", RandomMat(16, 16, CV_8UC3, 8));
  const Bytes jpeg = Encode(".jpg", RandomMat(16, 16, CV_8UC3, 8));
  for (const Bytes* file : {&png, &jpeg}) {
    for (size_t n = 1; n < file->size(); n += 7) {
      try {
        DecodeImage(file->data(), n, "cut");
        // A cut inside trailing bytes (PNG IEND) may still decode; anything else must not.
        EXPECT_GT(n, file->size() - 13) << n << " of " << file->size();
      } catch (const Error& e) {
        EXPECT_EQ(std::string(e.what()).rfind("cut: ", 0), 0u) << e.what();
      }
    }
  }
}

}  // namespace
}  // namespace gth::image
