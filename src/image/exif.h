// EXIF orientation (tag 0x0112), read from the raw bytes of an image file, so that orientation is
// handled the same way for every container whatever the decoder does with it.
//
// Orientation values (EXIF 2.3, TIFF 6.0 "Orientation"): where the stored row 0 / column 0 are
// when the image is viewed correctly.
//   1 top-left (as stored)        2 mirrored left-right        3 rotated 180
//   4 mirrored top-bottom         5 transposed (main diagonal) 6 needs 90 deg clockwise rotation
//   7 transversed (anti-diagonal) 8 needs 90 deg counter-clockwise rotation
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace gth::image {

enum class Container { kJpeg, kPng, kTiff, kWebp, kOther };
// The file format, from the signature.
Container SniffContainer(const uint8_t* data, size_t size);

// The orientation stored in a JPEG (APP1 "Exif"), PNG (eXIf chunk), WebP (EXIF chunk) or TIFF
// (IFD0) file; 1 when there is none, the container is another one, or the value is not 1..8.
// Never reads outside [data, data + size).
int ReadExifOrientation(const uint8_t* data, size_t size);

// The camera's EXIF Make and Model (tags 0x010F, 0x0110 of IFD0) as "make model", trailing spaces
// removed; empty when the file has neither. Never reads outside [data, data + size).
std::string ReadExifCamera(const uint8_t* data, size_t size);

// The orientation in a TIFF-structured block ("II*\0" / "MM\0*" header, as inside EXIF); 1 if
// absent or invalid.
int ParseTiffOrientation(const uint8_t* tiff, size_t size);

// The first value of the ExtraSamples tag (338) in IFD0 of a TIFF file: 0 unspecified,
// 1 associated (premultiplied) alpha, 2 unassociated alpha; -1 when absent or unreadable.
int TiffExtraSamples(const uint8_t* tiff, size_t size);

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
