#include "image/preprocess.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "image/resize.h"

namespace gth::image {
namespace {

constexpr int kPatch = 14;

// ToTensor: uint8 -> float32 k / 255 (a float32 division, as torch's .div(255)).
struct ByteToUnit {
  float v[256];
  ByteToUnit() {
    for (int k = 0; k < 256; ++k) v[k] = static_cast<float>(k) / 255.0f;
  }
};
const ByteToUnit& UnitTable() {
  static const ByteToUnit table;
  return table;
}

std::string LabelOf(const std::vector<std::string>& labels, size_t i) {
  return i < labels.size() ? labels[i] : "image " + std::to_string(i);
}

// Where an image of `width` x `height` lands, before the batch's common padding.
ImageGeometry PlaceGeometry(int width, int height, const VggtPreprocessOptions& options, const std::string& label) {
  ImageGeometry g;
  g.original_width = width;
  g.original_height = height;
  VggtResizedSize(width, height, options, label, &g.resized_width, &g.resized_height);
  const int target = options.target_size;
  // crop mode: centre crop of the rows beyond the target.
  const bool crop = options.mode == VggtMode::kCrop && g.resized_height > target;
  g.crop_top = crop ? (g.resized_height - target) / 2 : 0;
  g.visible_height = crop ? target : g.resized_height;
  g.tensor_width = g.resized_width;
  g.tensor_height = g.visible_height;
  // pad mode: white border to target x target, the image centred (extra pixel right/bottom).
  if (options.mode == VggtMode::kPad) {
    g.pad_left = (target - g.resized_width) / 2;
    g.pad_top = (target - g.visible_height) / 2;
    g.tensor_width = g.tensor_height = target;
  }
  return g;
}

}  // namespace

PlacedImage PlaceVggt(const RgbImage& image, const VggtPreprocessOptions& options, const std::string& label) {
  GTH_USER_CHECK(!image.empty()) << label << ": zero-size image";
  PlacedImage p;
  p.geometry = PlaceGeometry(image.width, image.height, options, label);
  const ImageGeometry& g = p.geometry;
  // Only the kept rows of the resize are computed.
  p.pixels = g.visible_height < g.resized_height
                 ? ResizeBicubicPilRows(image, g.resized_width, g.resized_height, g.crop_top,
                                        g.crop_top + g.visible_height)
                 : ResizeBicubicPil(image, g.resized_width, g.resized_height);
  return p;
}

void VggtPreprocessOptions::Check() const {
  GTH_USER_CHECK(target_size > 0 && target_size % kPatch == 0)
      << "target_size: " << target_size << " must be a positive multiple of " << kPatch;
}

void MegalocPreprocessOptions::Check() const {
  GTH_USER_CHECK(size >= 9 * kPatch && size % kPatch == 0)
      << "size: " << size << " must be a multiple of 14 and at least 126 (MegaLoc needs more than"
      << " 64 patches)";
}

double RoundHalfEven(double x) {
  const double r = std::round(x);  // halves away from zero
  if (std::fabs(x - std::trunc(x)) == 0.5) return 2.0 * std::round(x / 2.0);
  return r;
}

void Pi3LoaderSize(int w0, int h0, int* width, int* height) {
  constexpr double kPixelLimit = 255000;
  const double scale = std::sqrt(kPixelLimit / (static_cast<double>(w0) * h0));
  int k = static_cast<int>(RoundHalfEven(w0 * scale / kPatch));
  int m = static_cast<int>(RoundHalfEven(h0 * scale / kPatch));
  const double aspect = static_cast<double>(w0) / h0;
  while (static_cast<double>(kPatch * k) * (kPatch * m) > kPixelLimit) {
    if (static_cast<double>(k) / m > aspect)
      --k;
    else
      --m;
  }
  *width = kPatch * std::max(1, k);
  *height = kPatch * std::max(1, m);
}

void VggtResizedSize(int width,
                     int height,
                     const VggtPreprocessOptions& options,
                     const std::string& label,
                     int* new_width,
                     int* new_height) {
  GTH_USER_CHECK(width > 0 && height > 0) << label << ": zero-size image";
  const int target = options.target_size;
  // Same double operations, in the same order, as the Python:
  //   round(height * (new_width / width) / 14) * 14
  auto other_side = [&](int along, int across) {
    return static_cast<int>(RoundHalfEven(across * (static_cast<double>(target) / along) / kPatch) *
                            kPatch);
  };
  if (options.mode == VggtMode::kCrop || width >= height) {
    *new_width = target;
    *new_height = other_side(width, height);
  } else {
    *new_height = target;
    *new_width = other_side(height, width);
  }
  GTH_USER_CHECK(*new_width > 0 && *new_height > 0)
      << label << ": " << width << "x" << height << " image is too elongated for a " << target
      << "-pixel input (its short side would round to 0 pixels)";
}

bool ImageGeometry::Contains(double u, double v) const {
  return u >= pad_left && u < pad_left + resized_width && v >= pad_top &&
         v < pad_top + visible_height;
}

Point2 NetworkToOriginal(const ImageGeometry& g, Point2 p) {
  return {(p.x - g.pad_left) * g.ScaleX(), (p.y - g.pad_top + g.crop_top) * g.ScaleY()};
}

Point2 OriginalToNetwork(const ImageGeometry& g, Point2 p) {
  return {p.x / g.ScaleX() + g.pad_left, p.y / g.ScaleY() - g.crop_top + g.pad_top};
}

namespace {

// Pads every geometry, centred, to one tensor size: the largest height and width, or the
// options' pad_to size. Returns whether the shapes were mixed.
bool PadToCommon(std::vector<ImageGeometry*> geometry, const VggtPreprocessOptions& options) {
  int max_w = options.pad_to_width, max_h = options.pad_to_height;
  bool mixed = false;
  for (const ImageGeometry* g : geometry) {
    mixed = mixed || g->tensor_width != geometry[0]->tensor_width || g->tensor_height != geometry[0]->tensor_height;
    max_w = std::max(max_w, g->tensor_width);
    max_h = std::max(max_h, g->tensor_height);
  }
  GTH_CHECK((options.pad_to_width == 0 || options.pad_to_width == max_w) &&
            (options.pad_to_height == 0 || options.pad_to_height == max_h))
      << "VGGT preprocessing: an image is larger than the pad_to size " << options.pad_to_width << "x"
      << options.pad_to_height;
  for (ImageGeometry* g : geometry) {
    g->pad_left += (max_w - g->tensor_width) / 2;
    g->pad_top += (max_h - g->tensor_height) / 2;
    g->tensor_width = max_w;
    g->tensor_height = max_h;
  }
  return mixed;
}

// Pads the placed images to a common shape and writes the [S, 3, H, W] tensor.
}  // namespace

VggtBatch AssembleVggt(std::vector<PlacedImage> placed, const VggtPreprocessOptions& options) {
  GTH_CHECK(!placed.empty());
  std::vector<ImageGeometry*> geometry;
  for (PlacedImage& p : placed) geometry.push_back(&p.geometry);
  // The padding of a batch of a larger set (pad_to) was announced for the set.
  const int unpadded_w = placed[0].geometry.tensor_width, unpadded_h = placed[0].geometry.tensor_height;
  if (PadToCommon(geometry, options) && options.pad_to_width == 0) {
    GTH_LOG(kWarning) << "VGGT preprocessing: images have different shapes; padding all of them"
                      << " with white to " << placed[0].geometry.tensor_width << "x"
                      << placed[0].geometry.tensor_height << " (the first is " << unpadded_w << "x" << unpadded_h
                      << ")";
  }
  const int max_w = placed[0].geometry.tensor_width, max_h = placed[0].geometry.tensor_height;
  VggtBatch batch;
  const int64_t plane = int64_t{max_w} * max_h;
  batch.images = Tensor::Full({static_cast<int64_t>(placed.size()), 3, max_h, max_w}, 1.0f);
  const float* unit = UnitTable().v;
  for (size_t i = 0; i < placed.size(); ++i) {
    const ImageGeometry& g = placed[i].geometry;
    const RgbImage& px = placed[i].pixels;
    float* base = batch.images.data() + static_cast<int64_t>(i) * 3 * plane;
    for (int y = 0; y < px.height; ++y) {
      const uint8_t* src = px.Row(y);
      const int64_t row = int64_t{y + g.pad_top} * max_w + g.pad_left;
      for (int c = 0; c < 3; ++c) {
        float* dst = base + c * plane + row;
        for (int x = 0; x < px.width; ++x) dst[x] = unit[src[3 * x + c]];
      }
    }
    batch.geometry.push_back(g);
  }
  return batch;
}

std::vector<ImageGeometry> VggtGeometry(const std::vector<std::array<int, 2>>& sizes,
                                       const VggtPreprocessOptions& options, const std::vector<std::string>& labels) {
  options.Check();
  GTH_USER_CHECK(!sizes.empty()) << "VGGT preprocessing: no images";
  std::vector<ImageGeometry> out;
  for (size_t i = 0; i < sizes.size(); ++i) out.push_back(PlaceGeometry(sizes[i][0], sizes[i][1], options, LabelOf(labels, i)));
  std::vector<ImageGeometry*> pointers;
  for (ImageGeometry& g : out) pointers.push_back(&g);
  PadToCommon(pointers, options);
  return out;
}

VggtBatch PreprocessVggt(const std::vector<RgbImage>& images,
                         const VggtPreprocessOptions& options,
                         const std::vector<std::string>& labels) {
  options.Check();
  GTH_USER_CHECK(!images.empty()) << "VGGT preprocessing: no images";
  std::vector<PlacedImage> placed(images.size());
  ParallelFor(static_cast<int64_t>(images.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      placed[i] = PlaceVggt(images[i], options, LabelOf(labels, i));
    }
  });
  return AssembleVggt(std::move(placed), options);
}

VggtBatch PreprocessVggt(const std::vector<std::string>& paths,
                         const VggtPreprocessOptions& options) {
  options.Check();
  GTH_USER_CHECK(!paths.empty()) << "VGGT preprocessing: no images";
  // Decode and shrink one image at a time per worker: only the small results are kept.
  std::vector<PlacedImage> placed(paths.size());
  ParallelFor(static_cast<int64_t>(paths.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      placed[i] = PlaceVggt(LoadImage(paths[i], options.load).rgb, options, paths[i]);
    }
  });
  return AssembleVggt(std::move(placed), options);
}

namespace {

// torchvision Normalize on float32: (x - mean) / std per channel, in float32.
struct NormaliseTable {
  float v[3][256];
  NormaliseTable() {
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 256; ++k)
        v[c][k] = (UnitTable().v[k] - kImagenetMean[c]) / kImagenetStd[c];
    }
  }
};

// One resized image [size, size] into its normalised planes [3, size, size] at `out`.
void NormalizeOne(const RgbImage& r, float* out) {
  static const NormaliseTable table;
  const int64_t plane = int64_t{r.width} * r.height;
  for (int64_t p = 0; p < plane; ++p) {
    for (int c = 0; c < 3; ++c) out[c * plane + p] = table.v[c][r.data[3 * p + c]];
  }
}

}  // namespace

void NormalizeImagenet(Tensor& images) {
  GTH_CHECK(images.ndim() == 4 && images.dim(1) == 3)
      << "NormalizeImagenet expects [S, 3, H, W], got " << ShapeToString(images.shape());
  const int64_t plane = images.dim(2) * images.dim(3);
  for (int64_t s = 0; s < images.dim(0); ++s) {
    for (int c = 0; c < 3; ++c) {
      float* p = images.data() + (s * 3 + c) * plane;
      for (int64_t i = 0; i < plane; ++i) p[i] = (p[i] - kImagenetMean[c]) / kImagenetStd[c];
    }
  }
}

RgbImage ResizeMegaloc(const RgbImage& image, const MegalocPreprocessOptions& options, const std::string& label) {
  GTH_USER_CHECK(!image.empty()) << label << ": zero-size image";
  return ResizeBilinearPil(image, options.size, options.size);
}

Tensor NormalizeMegaloc(const std::vector<RgbImage>& resized) {
  GTH_USER_CHECK(!resized.empty()) << "MegaLoc preprocessing: no images";
  const int64_t h = resized[0].height, w = resized[0].width;
  Tensor out = Tensor::Empty({static_cast<int64_t>(resized.size()), 3, h, w});
  for (size_t i = 0; i < resized.size(); ++i) {
    GTH_CHECK(resized[i].height == h && resized[i].width == w) << "MegaLoc preprocessing: images of two sizes";
    NormalizeOne(resized[i], out.data() + i * 3 * h * w);
  }
  return out;
}

Tensor PreprocessMegaloc(const std::vector<RgbImage>& images, const MegalocPreprocessOptions& options) {
  options.Check();
  GTH_USER_CHECK(!images.empty()) << "MegaLoc preprocessing: no images";
  std::vector<RgbImage> resized(images.size());
  ParallelFor(static_cast<int64_t>(images.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) resized[i] = ResizeMegaloc(images[i], options, "image " + std::to_string(i));
  });
  return NormalizeMegaloc(resized);
}

Tensor PreprocessMegaloc(const std::vector<std::string>& paths, const MegalocPreprocessOptions& options) {
  options.Check();
  GTH_USER_CHECK(!paths.empty()) << "MegaLoc preprocessing: no images";
  std::vector<RgbImage> resized(paths.size());
  ParallelFor(static_cast<int64_t>(paths.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) resized[i] = ResizeMegaloc(LoadImage(paths[i], options.load).rgb, options, paths[i]);
  });
  return NormalizeMegaloc(resized);
}

}  // namespace gth::image
