// Fuzzes image decoding: any byte string must either decode into a consistent RGB image or throw
// gth::Error; never crash, hang or read out of bounds. Also drives the EXIF and JPEG-structure
// parsers directly (random bytes rarely reach them through a valid container) and the PIL resizer
// on whatever small image comes out.
//
// Run with OpenCV's own size limit lowered so that a forged header cannot ask for gigabytes:
//   OPENCV_IO_MAX_IMAGE_PIXELS=4194304 build-fuzz-image/fuzz/image_decode_fuzzer -max_len=65536 ...
#include <cstddef>
#include <cstdint>
#include <optional>

#include "core/check.h"
#include "image/exif.h"
#include "image/image.h"
#include "image/resize.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const gth::image::ExifData exif = gth::image::ReadExif(data, size);
  const std::optional<gth::image::ExifFocal> focal = gth::image::FocalFromExif(exif, 640, 480);
  volatile double gps = exif.gps ? exif.gps->latitude_deg + exif.gps->altitude_m : 0;
  (void)gps;
  volatile int sink = gth::image::ParseTiffOrientation(data, size) + exif.orientation +
                      static_cast<int>(exif.Camera().size()) + (focal ? 1 : 0) +
                      gth::image::TiffExtraSamples(data, size) +
                      (gth::image::JpegHasEndOfImage(data, size) ? 1 : 0);
  (void)sink;
  try {
    const gth::image::LoadedImage im = gth::image::DecodeImage(data, size, "fuzz");
    const gth::image::RgbImage& rgb = im.rgb;
    if (rgb.width <= 0 || rgb.height <= 0 ||
        rgb.data.size() != static_cast<size_t>(rgb.width) * rgb.height * 3) {
      __builtin_trap();
    }
    volatile uint8_t last = rgb.data.back();
    (void)last;
    if (static_cast<int64_t>(rgb.width) * rgb.height <= 4096) {
      const gth::image::RgbImage r =
          gth::image::ResizeBicubicPil(rgb, rgb.width / 2 + 1, rgb.height / 3 + 1);
      volatile uint8_t first = r.data.front();
      (void)first;
    }
  } catch (const gth::Error&) {
  }
  return 0;
}
