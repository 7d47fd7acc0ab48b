// Builders for test images with exactly known bytes: EXIF blocks, JPEG APP1 insertion, PNG chunks
// (with their CRC), and a minimal uncompressed TIFF writer (cv::imwrite cannot write an
// orientation tag or 2-channel gray+alpha data).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "image/image.h"

namespace gth::image::testing {

using Bytes = std::vector<uint8_t>;

// A TIFF-structured block holding only IFD0 with an Orientation entry.
Bytes ExifTiffBlock(int orientation, bool big_endian);
// Inserts an APP1 "Exif\0\0" segment right after the SOI marker of a JPEG: with an Orientation
// block (ExifTiffBlock, big-endian), or with the TIFF block `tiff`.
Bytes InsertJpegExif(const Bytes& jpeg, int orientation);
Bytes InsertJpegApp1(const Bytes& jpeg, const Bytes& tiff);
// A camera's EXIF as a TIFF block: IFD0 Make and Model, an Exif IFD with FocalLength and
// FocalLengthIn35mmFilm, a GPS IFD with the position as degrees, minutes and seconds and its
// references; each part only when set.
struct ExifTags {
  std::string make, model;
  uint32_t focal_num = 0, focal_den = 1;  // FocalLength = num / den mm; 0: none
  int focal_35mm = 0;                     // 0: none
  bool gps = false;
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;  // signed (S, W, below sea level)
};
Bytes CameraExifBlock(const ExifTags& tags, bool big_endian);
// Inserts a chunk (type + data, CRC computed) after the IHDR chunk of a PNG.
Bytes InsertPngChunk(const Bytes& png, const std::string& type, const Bytes& data);
// Minimal PNG with uncompressed (stored) deflate blocks: 8-bit `channels` 1 (gray),
// 2 (gray + alpha), 3 (RGB) or 4 (RGBA), interleaved samples, `width` x `height`.
Bytes EncodePng(const Bytes& samples, int width, int height, int channels);
// Uncompressed little-endian TIFF, 8- or 16-bit samples (16-bit given as native uint16 pairs in
// `samples`), optional Orientation tag (0 = none).
Bytes EncodeTiff(
    const Bytes& samples, int width, int height, int channels, int bits, int orientation);

// Reference orientation transforms (index arithmetic, independent of the library).
RgbImage Orient(const RgbImage& stored, int orientation);

void WriteBytes(const std::string& path, const Bytes& bytes);
Bytes ReadBytes(const std::string& path);

}  // namespace gth::image::testing
