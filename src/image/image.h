// Image decoding: any file OpenCV can read (JPEG, PNG, TIFF, BMP, WebP, PNM, ...) becomes an
// 8-bit RGB image, the form every model preprocessing step starts from.
//
// Contract of LoadImage / DecodeImage:
//  * Output: `RgbImage`, row-major, interleaved R,G,B bytes, top row first (no padding).
//  * EXIF orientation (tag 0x0112 in JPEG APP1, PNG eXIf, WebP EXIF and the TIFF IFD0) is read
//    and reported, and by default NOT applied: the pixels are those stored in the file, as
//    COLMAP deliberately reads them (COLMAP PR 1406), and as VGGT's loader (PIL Image.open
//    without ImageOps.exif_transpose) and MegaLoc's do, so a model's camera sizes match the
//    pixels COLMAP's feature extractor sees. LoadOptions::apply_exif_orientation rotates/flips
//    to the viewing orientation instead. We decode with IMREAD_UNCHANGED (needed to see the
//    alpha channel and the bit depth), under which OpenCV 4.6 ignores EXIF orientation for JPEG
//    and PNG but its TIFF decoder still applies the TIFF Orientation tag; so we parse the tag
//    ourselves (exif.h), apply it when asked to every format except TIFF, and undo it for TIFF
//    when not asked. The result is the same for every format.
//  * Gray is replicated to R = G = B.
//  * Alpha (gray+alpha, RGBA, palette with transparency): AlphaMode::kCompositeOnWhite (default)
//    blends onto opaque white with the integer arithmetic of PIL's
//    Image.alpha_composite(white, im).convert("RGB") (what VGGT's loader does for RGBA; VGGT
//    itself only composites mode "RGBA", so for gray+alpha ("LA") it would drop alpha instead);
//    AlphaMode::kDiscard drops the alpha channel (what PIL's plain .convert("RGB") does).
//    Premultiplied TIFF alpha (see image.cc) is handled so that the composite is the same.
//  * 16-bit samples: v8 = round(v16 * 255 / 65535) = (v16 + 128) / 257 (integer division). This
//    maps the full 16-bit range onto the full 8-bit range with the smallest error, and maps an
//    8-bit image widened by v * 257 back exactly. PIL itself is inconsistent here: 16-bit RGB PNGs
//    keep the high byte (v >> 8, at most 1 level below ours), while 16-bit gray ("I"/"I;16")
//    .convert("RGB") clamps values to 0..255, turning almost every real image white; we do not
//    reproduce that quirk.
//  * Float samples (32/64-bit TIFF, EXR, PFM, HDR): clamp(v, 0, 1) * 255 rounded to nearest.
//  * Formats: data reaches OpenCV only when its signature is one of JPEG, PNG, TIFF/BigTIFF, BMP,
//    WebP, PNM/PAM/PFM, Sun raster, Radiance HDR, JPEG 2000 or OpenEXR; DICOM is refused (its
//    decoder can abort the process on malformed input).
//  * Messages the C libraries print themselves (libpng, libtiff, libwebp, OpenCV's logger) are
//    captured (core/log.h CaptureStderr): in the error message of a file that fails, as warnings
//    of one that decodes (LoadedImage::warnings); nothing reaches stderr on its own.
//  * Errors: gth::Error with one line "<label>: <problem>" for a missing file, a directory, an
//    unreadable or empty file, an unrecognised signature, data OpenCV cannot decode (corrupt,
//    truncated), a JPEG without its end-of-image marker (libjpeg would silently pad it with
//    gray), a JPEG whose compressed data libjpeg reports as corrupt (it would decode with grey
//    blocks; jpeg_stream.h), a zero-size image, or an unsupported sample type. Never crashes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "image/exif.h"

namespace gth::image {

struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> data;  // 3 * width * height bytes: R, G, B of (0,0), (1,0), ...

  RgbImage() = default;
  // Allocates width x height pixels, every byte set to `fill`.
  RgbImage(int width, int height, uint8_t fill = 0);
  bool empty() const { return width == 0 || height == 0; }
  uint8_t* Row(int y) { return data.data() + static_cast<size_t>(y) * width * 3; }
  const uint8_t* Row(int y) const { return data.data() + static_cast<size_t>(y) * width * 3; }
  uint8_t* Pixel(int x, int y) { return Row(y) + x * 3; }
  const uint8_t* Pixel(int x, int y) const { return Row(y) + x * 3; }
};

enum class AlphaMode {
  kCompositeOnWhite,  // PIL Image.alpha_composite(white, im).convert("RGB")
  kDiscard,           // PIL im.convert("RGB")
};

struct LoadOptions {
  // Rotate/flip to the EXIF orientation (1..8). Off (default, as COLMAP): pixels as stored.
  bool apply_exif_orientation = false;
  AlphaMode alpha = AlphaMode::kCompositeOnWhite;
  // Log the decoding libraries' messages (off for a file decoded again, whose messages were
  // already heard, and where the caller logs LoadedImage::warnings itself).
  bool log_warnings = true;
};

struct LoadedImage {
  RgbImage rgb;  // after orientation, alpha handling and depth conversion
  // Channels as OpenCV decodes the file: 1 (gray), 3 (color) or 4 (color + alpha). OpenCV 4.6
  // expands gray+alpha PNGs to 4 channels and palette PNGs to 3 (4 with transparency), and drops
  // the alpha of gray+alpha TIFFs (1); 2 only from decoders that keep gray+alpha as is.
  int source_channels = 0;
  // Bits per sample: 8, 16, 32 or 64 (32/64 are floating point).
  int source_bit_depth = 0;
  // The file's EXIF (exif.h): its orientation (1 when absent or invalid) applied or not.
  ExifData exif;
  // What the decoding libraries said about a file they could decode (libpng, libtiff, libjpeg
  // notes), one line each; also logged as "<file>: <message>" warnings.
  std::vector<std::string> warnings;
};

// Reads and decodes `path`. Throws gth::Error naming the file.
LoadedImage LoadImage(const std::string& path, const LoadOptions& options = {});
// Decodes an in-memory file; `label` names it in error messages.
LoadedImage DecodeImage(const uint8_t* data,
                        size_t size,
                        const std::string& label,
                        const LoadOptions& options = {});

// The PNG file of `image` (8-bit RGB, compressed), for pictures embedded in the reports.
std::vector<uint8_t> EncodePng(const RgbImage& image);

}  // namespace gth::image
