// EXIF, read from the raw bytes of an image file, so that it is handled the same way for every
// container whatever the decoder does with it: the orientation, the camera's make and model, the
// focal length (FocalLength, FocalLengthIn35mmFilm) and the GPS position. Every reader is
// bounds-checked: EXIF is input we do not control, and a value that is absent, malformed or out of
// range reads as absent.
//
// Orientation values (EXIF 2.3, TIFF 6.0 "Orientation"): where the stored row 0 / column 0 are
// when the image is viewed correctly.
//   1 top-left (as stored)        2 mirrored left-right        3 rotated 180
//   4 mirrored top-bottom         5 transposed (main diagonal) 6 needs 90 deg clockwise rotation
//   7 transversed (anti-diagonal) 8 needs 90 deg counter-clockwise rotation
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace gth::image {

enum class Container { kJpeg, kPng, kTiff, kWebp, kOther };
// The file format, from the signature.
Container SniffContainer(const uint8_t* data, size_t size);

// A GPS fix (WGS84): GPSLatitude / GPSLongitude with their N/S, E/W references, GPSAltitude with
// its above / below sea level reference.
struct GpsFix {
  double latitude_deg = 0;   // north positive, [-90, 90]
  double longitude_deg = 0;  // east positive, [-180, 180]
  double altitude_m = 0;     // above sea level
};

// What gth-sfm reads of a file's EXIF (JPEG APP1 "Exif", PNG eXIf chunk, WebP EXIF chunk, TIFF
// IFD0 and the Exif and GPS IFDs it points to).
struct ExifData {
  int orientation = 1;  // 1 when absent or not 1..8
  std::string make, model;  // IFD0 Make, Model (trailing spaces removed)
  double focal_length_mm = 0;    // Exif FocalLength (0x920A); 0 when absent or not positive
  double focal_length_35mm = 0;  // Exif FocalLengthIn35mmFilm (0xA405); 0 when absent
  // Latitude, longitude and altitude all present and valid; a GPSStatus of "V" (void) and the
  // all-zero position some cameras write without a fix count as none.
  std::optional<GpsFix> gps;
  // "make model" (either alone when the other is empty).
  std::string Camera() const;
};
// Never reads outside [data, data + size).
ExifData ReadExif(const uint8_t* data, size_t size);

// The orientation in a TIFF-structured block ("II*\0" / "MM\0*" header, as inside EXIF); 1 if
// absent or invalid.
int ParseTiffOrientation(const uint8_t* tiff, size_t size);

// The first value of the ExtraSamples tag (338) in IFD0 of a TIFF file: 0 unspecified,
// 1 associated (premultiplied) alpha, 2 unassociated alpha; -1 when absent or unreadable.
int TiffExtraSamples(const uint8_t* tiff, size_t size);

// The focal length in pixels of a `width` x `height` image from its EXIF: from
// FocalLengthIn35mmFilm (the same diagonal field of view as on 36 x 24 mm film:
// f35 * hypot(width, height) / hypot(36, 24)), else from FocalLength in mm and the sensor width
// of the camera's make and model in a table (docs/cameras.md): f_mm * max(width, height) /
// sensor_width_mm. `from` says which. nullopt when neither applies.
struct ExifFocal {
  double pixels = 0;
  std::string from;  // "FocalLengthIn35mmFilm 28 mm" or "FocalLength 8.8 mm, 13.2 mm sensor"
};
std::optional<ExifFocal> FocalFromExif(const ExifData& exif, int width, int height);

// The sensor width (mm, the longer side) of a camera in the table of docs/cameras.md, matched on
// the EXIF model (case and spaces at the ends ignored) and the start of its make; 0 when unknown.
double SensorWidthMm(const std::string& make, const std::string& model);

// The inverse transform of an orientation (6 and 8 swap; the others undo themselves).
inline int InverseOrientation(int orientation) {
  return orientation == 6 ? 8 : orientation == 8 ? 6 : orientation;
}

// True for a JPEG whose marker structure ends with an end-of-image marker (EOI) after the
// entropy-coded data of its last scan. A truncated JPEG is decoded by libjpeg without an error
// (the missing part becomes gray), so the loader checks this first. Embedded thumbnails (inside
// APPn segments) are skipped by their segment length and do not count.
bool JpegHasEndOfImage(const uint8_t* data, size_t size);

}  // namespace gth::image
