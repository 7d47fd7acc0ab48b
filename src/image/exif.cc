#include "image/exif.h"

#include <cstring>
#include <string>

namespace gth::image {
namespace {

constexpr uint16_t kOrientationTag = 0x0112;
constexpr uint16_t kTypeShort = 3;

uint16_t Be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }
uint32_t Be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}
uint32_t Le32(const uint8_t* p) {
  return (uint32_t{p[3]} << 24) | (uint32_t{p[2]} << 16) | (uint32_t{p[1]} << 8) | p[0];
}

bool StartsWith(const uint8_t* data, size_t size, const char* prefix, size_t n) {
  return size >= n && std::memcmp(data, prefix, n) == 0;
}

// A TIFF block inside a file (empty when there is none).
struct Block {
  const uint8_t* data = nullptr;
  size_t size = 0;
};

// An EXIF payload is a TIFF block, usually preceded by "Exif\0\0" (always in JPEG APP1,
// sometimes in PNG eXIf and WebP EXIF chunks written by older tools).
Block ExifPayload(const uint8_t* p, size_t n) {
  if (StartsWith(p, n, "Exif\0\0", 6)) {
    p += 6;
    n -= 6;
  }
  return {p, n};
}

Block FromJpeg(const uint8_t* data, size_t size) {
  size_t pos = 2;  // after SOI
  while (pos + 4 <= size) {
    if (data[pos] != 0xFF) return {};  // not a marker where one must be: give up
    uint8_t marker = data[pos + 1];
    if (marker == 0xFF) {  // fill byte
      ++pos;
      continue;
    }
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {
      pos += 2;  // markers without a length field
      continue;
    }
    if (marker == 0xDA || marker == 0xD9) return {};  // image data begins: EXIF comes before it
    size_t length = Be16(data + pos + 2);            // includes the two length bytes
    if (length < 2 || pos + 2 + length > size) return {};
    if (marker == 0xE1 && StartsWith(data + pos + 4, length - 2, "Exif\0\0", 6)) {
      return ExifPayload(data + pos + 4, length - 2);
    }
    pos += 2 + length;
  }
  return {};
}

Block FromPng(const uint8_t* data, size_t size) {
  size_t pos = 8;  // after the signature
  while (pos + 12 <= size) {
    size_t length = Be32(data + pos);
    const uint8_t* type = data + pos + 4;
    if (length > size - pos - 12) return {};
    if (std::memcmp(type, "eXIf", 4) == 0) return ExifPayload(data + pos + 8, length);
    if (std::memcmp(type, "IEND", 4) == 0) return {};
    pos += 12 + length;
  }
  return {};
}

Block FromWebp(const uint8_t* data, size_t size) {
  size_t pos = 12;  // after "RIFF" <size> "WEBP"
  while (pos + 8 <= size) {
    size_t length = Le32(data + pos + 4);
    if (length > size - pos - 8) return {};
    if (std::memcmp(data + pos, "EXIF", 4) == 0) return ExifPayload(data + pos + 8, length);
    pos += 8 + length + (length & 1);  // chunks are padded to an even size
  }
  return {};
}

}  // namespace

namespace {

// Looks up `tag` in IFD0 of a classic TIFF block: its type, value count and the offset of its
// value field (where values of 4 bytes or fewer are inline, else the offset of the values).
struct Entry {
  uint16_t type = 0;
  uint32_t count = 0;
  size_t value_at = 0;
  bool little = true;
};
bool FindIfd0Entry(const uint8_t* tiff, size_t size, uint16_t tag, Entry* found) {
  if (tiff == nullptr || size < 8) return false;
  bool little;
  if (tiff[0] == 'I' && tiff[1] == 'I') {
    little = true;
  } else if (tiff[0] == 'M' && tiff[1] == 'M') {
    little = false;
  } else {
    return false;
  }
  auto u16 = [&](size_t at) -> uint16_t {
    return little ? static_cast<uint16_t>(tiff[at] | (tiff[at + 1] << 8)) : Be16(tiff + at);
  };
  auto u32 = [&](size_t at) -> uint32_t { return little ? Le32(tiff + at) : Be32(tiff + at); };
  if (u16(2) != 42) return false;  // 43 would be BigTIFF, which EXIF never uses
  size_t ifd = u32(4);
  if (ifd > size - 2) return false;
  size_t count = u16(ifd);
  if (count > (size - ifd - 2) / 12) return false;
  for (size_t i = 0; i < count; ++i) {
    size_t entry = ifd + 2 + 12 * i;
    if (u16(entry) != tag) continue;
    *found = {u16(entry + 2), u32(entry + 4), entry + 8, little};
    return true;
  }
  return false;
}

// The first value of `tag` when it is a SHORT entry of `max_count` values or fewer (inline).
bool FindIfd0Short(const uint8_t* tiff, size_t size, uint16_t tag, uint32_t max_count, int* value) {
  Entry e;
  if (!FindIfd0Entry(tiff, size, tag, &e)) return false;
  if (e.type != kTypeShort || e.count < 1 || e.count > max_count) return false;
  *value = e.little ? (tiff[e.value_at] | (tiff[e.value_at + 1] << 8)) : Be16(tiff + e.value_at);
  return true;
}

// An ASCII entry's text (up to its first NUL, trailing spaces removed); empty when absent.
std::string FindIfd0Ascii(const uint8_t* tiff, size_t size, uint16_t tag) {
  constexpr uint16_t kTypeAscii = 2;
  Entry e;
  if (!FindIfd0Entry(tiff, size, tag, &e) || e.type != kTypeAscii || e.count == 0) return {};
  size_t at = e.value_at;
  if (e.count > 4) at = e.little ? Le32(tiff + e.value_at) : Be32(tiff + e.value_at);
  if (at > size || e.count > size - at) return {};
  std::string text(reinterpret_cast<const char*>(tiff + at), e.count);
  text = text.substr(0, text.find('\0'));
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

Block FindExif(const uint8_t* data, size_t size) {
  switch (SniffContainer(data, size)) {
    case Container::kJpeg:
      return FromJpeg(data, size);
    case Container::kPng:
      return FromPng(data, size);
    case Container::kWebp:
      return FromWebp(data, size);
    case Container::kTiff:
      return {data, size};
    case Container::kOther:
      break;
  }
  return {};
}

}  // namespace

int ParseTiffOrientation(const uint8_t* tiff, size_t size) {
  int value = 1;
  if (!FindIfd0Short(tiff, size, kOrientationTag, 1, &value)) return 1;
  return value >= 1 && value <= 8 ? value : 1;
}

int TiffExtraSamples(const uint8_t* tiff, size_t size) {
  constexpr uint16_t kExtraSamplesTag = 338;
  int value = -1;
  return FindIfd0Short(tiff, size, kExtraSamplesTag, 2, &value) ? value : -1;
}

Container SniffContainer(const uint8_t* data, size_t size) {
  if (data == nullptr) return Container::kOther;
  if (StartsWith(data, size, "\xFF\xD8", 2)) return Container::kJpeg;
  if (StartsWith(data, size, "\x89PNG\r\n\x1A\n", 8)) return Container::kPng;
  if (StartsWith(data, size, "RIFF", 4) && size >= 12 && std::memcmp(data + 8, "WEBP", 4) == 0) {
    return Container::kWebp;
  }
  if (StartsWith(data, size, "II*\0", 4) || StartsWith(data, size, "MM\0*", 4) ||
      StartsWith(data, size, "II+\0", 4) || StartsWith(data, size, "MM\0+", 4)) {
    return Container::kTiff;
  }
  return Container::kOther;
}

int ReadExifOrientation(const uint8_t* data, size_t size) {
  const Block exif = FindExif(data, size);
  return ParseTiffOrientation(exif.data, exif.size);
}

std::string ReadExifCamera(const uint8_t* data, size_t size) {
  const Block exif = FindExif(data, size);
  const std::string make = FindIfd0Ascii(exif.data, exif.size, 0x010F);
  const std::string model = FindIfd0Ascii(exif.data, exif.size, 0x0110);
  return make.empty() || model.empty() ? make + model : make + " " + model;
}

bool JpegHasEndOfImage(const uint8_t* data, size_t size) {
  if (!StartsWith(data, size, "\xFF\xD8", 2)) return false;
  size_t pos = 2;
  bool in_scan = false;  // inside entropy-coded data, where 0xFF 0x00 is a stuffed byte
  while (pos + 2 <= size) {
    if (in_scan) {
      const void* ff = std::memchr(data + pos, 0xFF, size - pos);
      if (ff == nullptr) return false;
      pos = static_cast<const uint8_t*>(ff) - data;
      if (pos + 2 > size) return false;
      uint8_t next = data[pos + 1];
      if (next == 0x00 || next == 0xFF || (next >= 0xD0 && next <= 0xD7)) {
        pos += next == 0xFF ? 1 : 2;  // stuffed byte, fill byte or restart marker
        continue;
      }
      in_scan = false;  // a real marker ends the scan; handle it below
    }
    if (data[pos] != 0xFF) {  // extraneous bytes between segments: libjpeg skips them too
      ++pos;
      continue;
    }
    uint8_t marker = data[pos + 1];
    if (marker == 0xFF) {
      ++pos;
      continue;
    }
    if (marker == 0xD9) return true;
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {
      pos += 2;
      continue;
    }
    if (pos + 4 > size) return false;
    size_t length = Be16(data + pos + 2);
    if (length < 2 || pos + 2 + length > size) return false;
    pos += 2 + length;
    if (marker == 0xDA) in_scan = true;
  }
  return false;
}

}  // namespace gth::image
