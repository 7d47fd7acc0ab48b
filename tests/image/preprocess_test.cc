#include "image/preprocess.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <tuple>
#include <vector>

#include "core/check.h"
#include "core/safetensors.h"
#include "image/resize.h"
#include "test_util.h"

namespace gth::image {
namespace {

const char* const kFixtureImages[] = {"alpha_300x200.png", "gray_1024x700.png",
                                      "landscape_640x480.png", "portrait_480x640.png",
                                      "wide_1500x400.png"};

std::string InputPath(const std::string& name) {
  return testing::DataPath("fixtures/preprocess_images/" + name);
}

// Compares our [1 or S, 3, H, W] tensor with a stored U8 fixture (value = k / 255) in units of
// 1/255: returns max |ours * 255 - k| and counts the pixels (values) that differ at all.
struct ByteDiff {
  double max_levels = 0;
  int64_t differing = 0;
  int64_t total = 0;
};

ByteDiff CompareToFixture(const SafetensorsFile& fixture,
                          const std::string& key,
                          const Tensor& ours) {
  const TensorInfo& info = fixture.Info(key);
  EXPECT_EQ(info.dtype, DType::kU8) << key;
  Shape want = info.shape;
  if (want.size() == 3) want.insert(want.begin(), 1);
  EXPECT_EQ(ShapeToString(ours.shape()), ShapeToString(want)) << key;
  ByteDiff d;
  if (ours.shape() != want) {
    d.max_levels = 255;
    return d;
  }
  const uint8_t* ref = fixture.RawData(key);
  for (int64_t i = 0; i < ours.numel(); ++i) {
    const double levels = std::fabs(ours[i] * 255.0 - ref[i]);
    d.max_levels = std::max(d.max_levels, levels);
    if (levels > 1e-3) ++d.differing;
  }
  d.total = ours.numel();
  return d;
}

class VggtFixture : public ::testing::TestWithParam<VggtMode> {};

TEST_P(VggtFixture, EveryImageMatchesPillowExactly) {
  const SafetensorsFile fixture =
      SafetensorsFile::Open(testing::DataPath("fixtures/preprocess_expected.safetensors"));
  VggtPreprocessOptions options;
  options.mode = GetParam();
  const std::string mode = options.mode == VggtMode::kCrop ? "crop" : "pad";
  for (const char* name : kFixtureImages) {
    const VggtBatch batch = PreprocessVggt({InputPath(name)}, options);
    const ByteDiff d = CompareToFixture(fixture, mode + "/" + name, batch.images);
    std::printf("%s/%s: max |diff| %.0f/255, %lld of %lld values differ\n", mode.c_str(), name,
                d.max_levels, static_cast<long long>(d.differing), static_cast<long long>(d.total));
    EXPECT_EQ(d.differing, 0) << mode << "/" << name;
    EXPECT_LE(d.max_levels, 1.0) << mode << "/" << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Modes,
                         VggtFixture,
                         ::testing::Values(VggtMode::kCrop, VggtMode::kPad),
                         [](const auto& info) {
                           return std::string(info.param == VggtMode::kCrop ? "Crop" : "Pad");
                         });

TEST(VggtFixture, MixedShapeBatchIsPaddedWhiteAndCentred) {
  const SafetensorsFile fixture =
      SafetensorsFile::Open(testing::DataPath("fixtures/preprocess_expected.safetensors"));
  // The order the fixture generator loaded them in (found by matching each slice of crop/batch
  // with the single-image results).
  const std::vector<std::string> paths = {
      InputPath("landscape_640x480.png"), InputPath("portrait_480x640.png"),
      InputPath("alpha_300x200.png"), InputPath("gray_1024x700.png"),
      InputPath("wide_1500x400.png")};
  const VggtBatch batch = PreprocessVggt(paths, VggtPreprocessOptions{});
  const ByteDiff d = CompareToFixture(fixture, "crop/batch", batch.images);
  std::printf("crop/batch: max |diff| %.0f/255, %lld of %lld values differ\n", d.max_levels,
              static_cast<long long>(d.differing), static_cast<long long>(d.total));
  EXPECT_EQ(d.differing, 0);
  ASSERT_EQ(batch.geometry.size(), paths.size());
  // wide_1500x400: resized 518x140, centred in 518x518 -> 189 white rows above.
  const ImageGeometry& wide = batch.geometry[4];
  EXPECT_EQ(wide.resized_width, 518);
  EXPECT_EQ(wide.resized_height, 140);
  EXPECT_EQ(wide.pad_top, (518 - 140) / 2);
  EXPECT_EQ(wide.pad_left, 0);
  EXPECT_EQ(wide.tensor_height, 518);
}

// ---------------------------------------------------------------------------- size rule

TEST(RoundHalfEven, MatchesPythonRound) {
  EXPECT_EQ(RoundHalfEven(0.5), 0.0);
  EXPECT_EQ(RoundHalfEven(1.5), 2.0);
  EXPECT_EQ(RoundHalfEven(2.5), 2.0);
  EXPECT_EQ(RoundHalfEven(3.5), 4.0);
  EXPECT_EQ(RoundHalfEven(-2.5), -2.0);
  EXPECT_EQ(RoundHalfEven(27.75), 28.0);
  EXPECT_EQ(RoundHalfEven(2.4999999999999996), 2.0);
  EXPECT_EQ(RoundHalfEven(26.500000000000004), 27.0);
}

TEST(VggtResizedSize, HandComputedCases) {
  VggtPreprocessOptions crop, pad;
  pad.mode = VggtMode::kPad;
  int w = 0, h = 0;
  // 480 * (518/640) / 14 = 27.75 -> 28 -> 392.
  VggtResizedSize(640, 480, crop, "x", &w, &h);
  EXPECT_EQ(w, 518);
  EXPECT_EQ(h, 392);
  // 640 * (518/480) / 14 = 49.33 -> 49 -> 686 (cropped to 518 later).
  VggtResizedSize(480, 640, crop, "x", &w, &h);
  EXPECT_EQ(w, 518);
  EXPECT_EQ(h, 686);
  VggtResizedSize(480, 640, pad, "x", &w, &h);
  EXPECT_EQ(w, 392);
  EXPECT_EQ(h, 518);
  // Exact halves round to even: 35/14 = 2.5 -> 2 (not 3), 21/14 = 1.5 -> 2.
  VggtResizedSize(518, 35, crop, "x", &w, &h);
  EXPECT_EQ(h, 28);
  VggtResizedSize(518, 21, crop, "x", &w, &h);
  EXPECT_EQ(h, 28);
  VggtResizedSize(35, 518, pad, "x", &w, &h);
  EXPECT_EQ(w, 28);
  // The fixture's sizes.
  VggtResizedSize(1500, 400, crop, "x", &w, &h);
  EXPECT_EQ(h, 140);
  VggtResizedSize(1024, 700, crop, "x", &w, &h);
  EXPECT_EQ(h, 350);
}

TEST(VggtResizedSize, TooElongatedImagesAreAnErrorNamingThem) {
  int w = 0, h = 0;
  try {
    VggtResizedSize(1000, 10, VggtPreprocessOptions{}, "thin.png", &w, &h);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("thin.png"), std::string::npos) << e.what();
  }
}

TEST(VggtPreprocessOptions, CheckNamesTheOption) {
  VggtPreprocessOptions o;
  o.target_size = 500;
  try {
    o.Check();
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("target_size"), std::string::npos);
  }
  MegalocPreprocessOptions m;
  m.size = 112;  // 8 x 8 patches is not enough
  EXPECT_THROW(m.Check(), Error);
  m.size = 126;
  EXPECT_NO_THROW(m.Check());
}

// ---------------------------------------------------------------------------- geometry

RgbImage Constant(int w, int h, uint8_t r, uint8_t g, uint8_t b) {
  RgbImage im(w, h);
  for (size_t i = 0; i < im.data.size(); i += 3) {
    im.data[i] = r;
    im.data[i + 1] = g;
    im.data[i + 2] = b;
  }
  return im;
}

void ExpectPoint(Point2 p, double x, double y) {
  EXPECT_NEAR(p.x, x, 1e-9);
  EXPECT_NEAR(p.y, y, 1e-9);
}

TEST(ImageGeometry, HandComputedMappingsInBothModes) {
  VggtPreprocessOptions crop, pad;
  pad.mode = VggtMode::kPad;
  const RgbImage landscape = Constant(640, 480, 10, 20, 30);
  const RgbImage portrait = Constant(480, 640, 10, 20, 30);

  // crop, 640x480: 518x392, nothing cropped or padded.
  ImageGeometry g = PreprocessVggt({landscape}, crop).geometry[0];
  EXPECT_EQ(g.resized_height, 392);
  EXPECT_EQ(g.crop_top, 0);
  EXPECT_EQ(g.pad_top, 0);
  EXPECT_EQ(g.tensor_height, 392);
  ExpectPoint(NetworkToOriginal(g, {0, 0}), 0, 0);
  ExpectPoint(NetworkToOriginal(g, {518, 392}), 640, 480);
  ExpectPoint(NetworkToOriginal(g, {0.5, 0.5}), 0.5 * 640 / 518, 0.5 * 480 / 392);

  // crop, 480x640: 518x686, rows 84..601 kept; the network centre (259, 259) is the original
  // centre, since (259 + 84) * 640 / 686 = 320.
  g = PreprocessVggt({portrait}, crop).geometry[0];
  EXPECT_EQ(g.resized_height, 686);
  EXPECT_EQ(g.crop_top, 84);
  EXPECT_EQ(g.visible_height, 518);
  EXPECT_EQ(g.tensor_height, 518);
  ExpectPoint(NetworkToOriginal(g, {259, 259}), 240, 320);
  ExpectPoint(NetworkToOriginal(g, {0, 0}), 0, 84.0 * 640 / 686);
  ExpectPoint(NetworkToOriginal(g, {518, 518}), 480, 602.0 * 640 / 686);

  // pad, 640x480: 518x392 with 63 white rows above.
  g = PreprocessVggt({landscape}, pad).geometry[0];
  EXPECT_EQ(g.pad_top, 63);
  EXPECT_EQ(g.pad_left, 0);
  ExpectPoint(NetworkToOriginal(g, {259, 259}), 320, 240);
  ExpectPoint(NetworkToOriginal(g, {0, 63}), 0, 0);
  ExpectPoint(NetworkToOriginal(g, {518, 455}), 640, 480);
  EXPECT_FALSE(g.Contains(10, 62.9));
  EXPECT_TRUE(g.Contains(10, 63));
  EXPECT_TRUE(g.Contains(517.9, 454.9));
  EXPECT_FALSE(g.Contains(10, 455));

  // pad, 480x640: 392x518 with 63 white columns on the left.
  g = PreprocessVggt({portrait}, pad).geometry[0];
  EXPECT_EQ(g.pad_left, 63);
  EXPECT_EQ(g.pad_top, 0);
  EXPECT_EQ(g.resized_width, 392);
  ExpectPoint(NetworkToOriginal(g, {259, 259}), 240, 320);
  ExpectPoint(NetworkToOriginal(g, {63, 0}), 0, 0);
  ExpectPoint(NetworkToOriginal(g, {455, 518}), 480, 640);

  // crop, both together: the landscape is padded to 518x518 (63 rows above it).
  const VggtBatch mixed = PreprocessVggt({landscape, portrait}, crop);
  EXPECT_EQ(mixed.images.dim(2), 518);
  EXPECT_EQ(mixed.geometry[0].pad_top, 63);
  EXPECT_EQ(mixed.geometry[0].tensor_height, 518);
  ExpectPoint(NetworkToOriginal(mixed.geometry[0], {259, 259}), 320, 240);
  ExpectPoint(NetworkToOriginal(mixed.geometry[1], {259, 259}), 240, 320);
}

TEST(ImageGeometry, RoundTripsOnNonSquareImages) {
  const int sizes[][2] = {{640, 480}, {480, 640}, {1500, 400}, {333, 1001}, {1024, 700}};
  for (VggtMode mode : {VggtMode::kCrop, VggtMode::kPad}) {
    VggtPreprocessOptions o;
    o.mode = mode;
    std::vector<RgbImage> images;
    for (const auto& s : sizes) images.push_back(Constant(s[0], s[1], 1, 2, 3));
    const VggtBatch batch = PreprocessVggt(images, o);
    for (const ImageGeometry& g : batch.geometry) {
      for (double u : {0.0, 0.5, 17.25, 258.5, 517.5}) {
        for (double v : {0.0, 0.5, 100.0, 300.75, 517.5}) {
          const Point2 back = OriginalToNetwork(g, NetworkToOriginal(g, {u, v}));
          EXPECT_NEAR(back.x, u, 1e-9);
          EXPECT_NEAR(back.y, v, 1e-9);
        }
      }
      // The corners of the original land on the corners of the resized image.
      const Point2 tl = OriginalToNetwork(g, {0, 0});
      EXPECT_NEAR(tl.x, g.pad_left, 1e-9);
      EXPECT_NEAR(tl.y, g.pad_top - g.crop_top, 1e-9);
      const Point2 br = OriginalToNetwork(g, {double(g.original_width), double(g.original_height)});
      EXPECT_NEAR(br.x, g.pad_left + g.resized_width, 1e-9);
      EXPECT_NEAR(br.y, g.pad_top - g.crop_top + g.resized_height, 1e-9);
    }
  }
}

// The geometry describes the tensor: content exactly where Contains() says, white elsewhere.
TEST(ImageGeometry, AgreesWithTheTensorContent) {
  VggtPreprocessOptions pad;
  pad.mode = VggtMode::kPad;
  const std::vector<RgbImage> images = {Constant(640, 480, 0, 51, 102),
                                        Constant(300, 900, 0, 51, 102)};
  for (VggtMode mode : {VggtMode::kCrop, VggtMode::kPad}) {
    VggtPreprocessOptions o;
    o.mode = mode;
    const VggtBatch batch = PreprocessVggt(images, o);
    const int64_t H = batch.images.dim(2), W = batch.images.dim(3);
    for (size_t i = 0; i < images.size(); ++i) {
      const ImageGeometry& g = batch.geometry[i];
      EXPECT_EQ(g.tensor_height, H);
      EXPECT_EQ(g.tensor_width, W);
      for (int64_t y = 0; y < H; ++y) {
        for (int64_t x = 0; x < W; ++x) {
          const bool inside = g.Contains(x + 0.5, y + 0.5);
          for (int c = 0; c < 3; ++c) {
            const float v = batch.images[((int64_t(i) * 3 + c) * H + y) * W + x];
            const float want = inside ? (c * 51) / 255.0f : 1.0f;
            ASSERT_EQ(v, want) << i << " (" << x << ", " << y << ") c" << c;
          }
        }
      }
    }
  }
}

TEST(PreprocessVggt, NamesTheBadFile) {
  try {
    PreprocessVggt({InputPath("landscape_640x480.png"), "/nonexistent/x.png"},
                   VggtPreprocessOptions{});
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.png"), std::string::npos);
  }
}

// ---------------------------------------------------------------------------- MegaLoc

TEST(PreprocessMegaloc, SquashesNormalisesAndMatchesTheBilinearResize) {
  const RgbImage im = LoadImage(InputPath("wide_1500x400.png")).rgb;
  const Tensor t = PreprocessMegaloc({im, Constant(50, 70, 0, 128, 255)}, {});
  ASSERT_EQ(ShapeToString(t.shape()), ShapeToString({2, 3, 322, 322}));
  const RgbImage r = ResizeBilinearPil(im, 322, 322);
  const int64_t plane = 322 * 322;
  for (int64_t p = 0; p < plane; ++p) {
    for (int c = 0; c < 3; ++c) {
      const float want =
          (static_cast<float>(r.data[3 * p + c]) / 255.0f - kImagenetMean[c]) / kImagenetStd[c];
      ASSERT_EQ(t[c * plane + p], want);
    }
  }
  // A constant image: exactly ((k / 255) - mean) / std in float32 everywhere.
  const uint8_t k[3] = {0, 128, 255};
  for (int c = 0; c < 3; ++c) {
    const float want = (k[c] / 255.0f - kImagenetMean[c]) / kImagenetStd[c];
    for (int64_t p = 0; p < plane; ++p) ASSERT_EQ(t[(3 + c) * plane + p], want);
  }
  EXPECT_NEAR(t[3 * plane], -2.1179039, 1e-6);  // (0 - 0.485) / 0.229
  // From files: same numbers (the fixture PNG has no alpha).
  const Tensor f = PreprocessMegaloc({InputPath("wide_1500x400.png")}, {});
  for (int64_t i = 0; i < 3 * plane; ++i) ASSERT_EQ(f[i], t[i]);
}

TEST(NormalizeImagenet, MatchesTheMegalocFixtureBitForBit) {
  const SafetensorsFile fixture =
      SafetensorsFile::Open(testing::DataPath("fixtures/megaloc_tiny_expected.safetensors"));
  Tensor x = fixture.GetFloat("inputs/images").Clone();
  const Tensor want = fixture.GetFloat("inputs/normalized");
  NormalizeImagenet(x);
  ASSERT_EQ(x.shape(), want.shape());
  for (int64_t i = 0; i < x.numel(); ++i) ASSERT_EQ(x[i], want[i]) << i;
}

TEST(PreprocessVggt, VeryTallImageKeepsOnlyTheCentreRows) {
  // 20x4000 -> 518x103600 (4000 * 25.9 / 14 = 7400 patches); only rows 51541..52058 are made.
  const VggtBatch b = PreprocessVggt({Constant(20, 4000, 9, 99, 199)}, VggtPreprocessOptions{});
  const ImageGeometry& g = b.geometry[0];
  EXPECT_EQ(g.resized_height, 103600);
  EXPECT_EQ(g.crop_top, (103600 - 518) / 2);
  ASSERT_EQ(ShapeToString(b.images.shape()), ShapeToString({1, 3, 518, 518}));
  EXPECT_EQ(b.images[0], 9 / 255.0f);
  EXPECT_EQ(b.images[b.images.numel() - 1], 199 / 255.0f);
  ExpectPoint(NetworkToOriginal(g, {259, 259}), 10, 2000);
}

// A run that preprocesses its frames batch by batch (pad_to the set's size, from VggtGeometry)
// gets, for every frame, the tensor rows and the geometry of one call over the whole set.
TEST(VggtGeometry, BatchByBatchEqualsTheWholeSet) {
  std::vector<RgbImage> images;
  for (int i = 0; i < 4; ++i) images.push_back(Constant(640, 480, 10 * i, 51, 102));
  images.push_back(Constant(300, 900, 7, 8, 9));    // taller: crop mode crops, pad mode pads
  images.push_back(Constant(700, 330, 70, 80, 90));  // wider
  std::vector<std::array<int, 2>> sizes;
  for (const RgbImage& im : images) sizes.push_back({im.width, im.height});
  for (VggtMode mode : {VggtMode::kCrop, VggtMode::kPad}) {
    VggtPreprocessOptions o;
    o.mode = mode;
    const VggtBatch whole = PreprocessVggt(images, o);
    const std::vector<ImageGeometry> geometry = VggtGeometry(sizes, o);
    VggtPreprocessOptions batched = o;
    batched.pad_to_width = geometry[0].tensor_width;
    batched.pad_to_height = geometry[0].tensor_height;
    const int64_t per = whole.images.numel() / whole.images.dim(0);
    for (size_t i = 0; i < images.size(); ++i) {
      const ImageGeometry& a = geometry[i];
      const ImageGeometry& b = whole.geometry[i];
      EXPECT_EQ(std::tie(a.original_width, a.original_height, a.resized_width, a.resized_height, a.crop_top,
                         a.visible_height, a.pad_left, a.pad_top, a.tensor_width, a.tensor_height),
                std::tie(b.original_width, b.original_height, b.resized_width, b.resized_height, b.crop_top,
                         b.visible_height, b.pad_left, b.pad_top, b.tensor_width, b.tensor_height))
          << "image " << i;
      // Each image alone, padded to the set's size: the same tensor rows.
      const VggtBatch one = PreprocessVggt(std::vector<RgbImage>{images[i]}, batched);
      ASSERT_EQ(one.images.numel(), per);
      EXPECT_EQ(std::memcmp(one.images.data(), whole.images.data() + i * per, sizeof(float) * per), 0) << "image " << i;
    }
  }
  VggtPreprocessOptions small;
  small.pad_to_width = small.pad_to_height = 14;  // smaller than the images: a programming error
  EXPECT_THROW(PreprocessVggt(std::vector<RgbImage>{images[0]}, small), Error);
}

}  // namespace
}  // namespace gth::image
