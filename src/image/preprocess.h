// Model input preprocessing: VGGT's load_and_preprocess_images (crop / pad) and MegaLoc's
// squash-resize + ImageNet normalisation, with the per-image geometry needed to map network
// pixels back to the original photographs.
//
// Pixel-coordinate convention (used by every function here; the same as COLMAP's): continuous
// coordinates, x to the right and y down, with (0, 0) at the top-left CORNER of the top-left
// pixel, so pixel (column i, row j) covers [i, i+1) x [j, j+1) and its centre is (i + 0.5, j +
// 0.5). In this convention Pillow's resize is an exact per-axis scaling (output pixel centre (i +
// 0.5) samples the input at (i + 0.5) * in / out), so the network <-> original mapping is an exact
// affine map per axis. For integer pixel indices (centre at the integer), add 0.5 before mapping
// and subtract 0.5 after.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "image/image.h"

namespace gth::image {

// ---------------------------------------------------------------------------------------------
// VGGT (ref: vggt/utils/load_fn.py load_and_preprocess_images; docs/vggt.md §1)

enum class VggtMode {
  kCrop,  // width -> target, height by aspect (multiple of 14), centre-crop rows above target
  kPad,   // longer side -> target, shorter by aspect (multiple of 14), pad with white to square
};

struct VggtPreprocessOptions {
  VggtMode mode = VggtMode::kCrop;
  // Output side in pixels (518 for every official VGGT pipeline); a positive multiple of 14.
  int target_size = 518;
  // Decoding (pixels as stored, EXIF orientation not applied, as COLMAP and VGGT read them;
  // alpha is composited on white as VGGT does).
  LoadOptions load;
  // The tensor size every image is padded to (0: the largest of the batch): a run that
  // preprocesses its frames batch by batch pads each batch to the size of the whole set
  // (VggtGeometry), as one call over every frame would.
  int pad_to_width = 0;
  int pad_to_height = 0;
  // Throws gth::Error naming the option.
  void Check() const;
};

// Where one image sits in the network input, and how it got there.
struct ImageGeometry {
  // The decoded image (as stored, or after EXIF orientation when the load options apply it).
  int original_width = 0;
  int original_height = 0;
  // After the PIL bicubic resize.
  int resized_width = 0;
  int resized_height = 0;
  // Rows of the resized image removed at the top (crop mode); the rows kept are
  // [crop_top, crop_top + visible_height).
  int crop_top = 0;
  int visible_height = 0;
  // White columns left of / rows above the image in the final tensor: pad mode and batch
  // padding together.
  int pad_left = 0;
  int pad_top = 0;
  // W and H of the batch tensor.
  int tensor_width = 0;
  int tensor_height = 0;

  // Original pixels per resized pixel along each axis.
  double ScaleX() const { return static_cast<double>(original_width) / resized_width; }
  double ScaleY() const { return static_cast<double>(original_height) / resized_height; }
  // Whether network point (u, v) (continuous, see the convention above) lies on image content
  // rather than on white padding.
  bool Contains(double u, double v) const;
};

struct Point2 {
  double x = 0;
  double y = 0;
};

// Network-input coordinates (u, v) -> original image coordinates (x, y), same convention:
//   x = (u - pad_left) * ScaleX(),  y = (v - pad_top + crop_top) * ScaleY().
Point2 NetworkToOriginal(const ImageGeometry& g, Point2 network);
// The inverse map.
Point2 OriginalToNetwork(const ImageGeometry& g, Point2 original);

struct VggtBatch {
  Tensor images;                        // [S, 3, H, W] float32 in [0, 1], values k / 255, RGB
  std::vector<ImageGeometry> geometry;  // one per image, in input order
};

// Python's round(): to nearest, halves to even (so round(2.5) = 2, round(3.5) = 4).
double RoundHalfEven(double x);

// The resize target of VGGT's size rule for a width x height image. Throws gth::Error (naming
// `label`) when the rule gives a zero side (images more elongated than about 37:1).
void VggtResizedSize(int width,
                     int height,
                     const VggtPreprocessOptions& options,
                     const std::string& label,
                     int* new_width,
                     int* new_height);

// One image resized and cropped as VGGT's loader does, before the batch's common padding.
struct PlacedImage {
  RgbImage pixels;  // resized_width x visible_height
  ImageGeometry geometry;
};
PlacedImage PlaceVggt(const RgbImage& image, const VggtPreprocessOptions& options, const std::string& label);
// Placed images padded to one size (the largest, or options.pad_to) as the [S, 3, H, W] tensor.
VggtBatch AssembleVggt(std::vector<PlacedImage> placed, const VggtPreprocessOptions& options);

// The geometry PreprocessVggt gives images of these original sizes ({width, height}), padding
// included, without decoding them. Throws gth::Error naming labels[i] for a size the rule refuses.
std::vector<ImageGeometry> VggtGeometry(const std::vector<std::array<int, 2>>& sizes,
                                       const VggtPreprocessOptions& options,
                                       const std::vector<std::string>& labels = {});

// Loads and preprocesses image files. Images of different final shapes are padded with white,
// centred, to the largest height and width (a warning is logged, as upstream prints one).
// Throws gth::Error naming the file of a bad image. Files are decoded and resized one per worker
// thread at a time, so memory holds only the small resized images.
VggtBatch PreprocessVggt(const std::vector<std::string>& paths,
                         const VggtPreprocessOptions& options);
// Same from decoded images; `labels` (may be empty) name them in error messages.
VggtBatch PreprocessVggt(const std::vector<RgbImage>& images,
                         const VggtPreprocessOptions& options,
                         const std::vector<std::string>& labels = {});

// Pi3's reference loader (pi3/utils/basic.py load_images_as_tensor; docs/pi3.md §1):
// one target for the whole sequence from the FIRST image's size: scale to about 255,000 pixels,
// both sides multiples of 14 (Python's rounding), shrunk a patch at a time (the side farther from
// the aspect ratio) until at most 255,000 pixels; every image is then resized to it (aspect ratio
// not kept). Only the size rule is here (gth-sfm import maps such predictions back).
void Pi3LoaderSize(int first_width, int first_height, int* width, int* height);

// ---------------------------------------------------------------------------------------------
// MegaLoc (ref: gotohunt's retrieval step, docs/token_selection.md §1; docs/megaloc.md
// section 1): PIL .convert("RGB") -> torchvision Resize((322, 322)) on the PIL image (= PIL
// BILINEAR resize, aspect ratio not kept) -> ToTensor -> Normalize(ImageNet mean, std).

struct MegalocPreprocessOptions {
  // Square side; a multiple of 14 and at least 126 (MegaLoc needs more than 64 patches).
  int size = 322;
  // PIL's plain .convert("RGB") drops alpha; that is what the reference recipe does.
  LoadOptions load{false, AlphaMode::kDiscard};
  void Check() const;
};

// ImageNet statistics (torchvision / DINOv2), RGB order.
constexpr float kImagenetMean[3] = {0.485f, 0.456f, 0.406f};
constexpr float kImagenetStd[3] = {0.229f, 0.224f, 0.225f};

// In place on [S, 3, H, W] float32 images in [0, 1]: x = (x - mean[c]) / std[c] in float32, the
// operation and order of torchvision's Normalize (and of the MegaLoc fixture's inputs/normalized).
void NormalizeImagenet(Tensor& images);

// [S, 3, size, size] float32: ((k / 255) - mean) / std per channel, computed in float32 in that
// order as torchvision does. The same in two steps, for a caller that resizes each image while it
// has it decoded for another reason (gth-sfm's first decode): ResizeMegaloc, then
// NormalizeMegaloc of the resized images.
RgbImage ResizeMegaloc(const RgbImage& image, const MegalocPreprocessOptions& options, const std::string& label);
Tensor NormalizeMegaloc(const std::vector<RgbImage>& resized);
Tensor PreprocessMegaloc(const std::vector<std::string>& paths,
                         const MegalocPreprocessOptions& options);
Tensor PreprocessMegaloc(const std::vector<RgbImage>& images,
                         const MegalocPreprocessOptions& options);

}  // namespace gth::image
