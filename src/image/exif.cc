#include "image/exif.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <sstream>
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

constexpr uint16_t kTypeByte = 1, kTypeAscii = 2, kTypeLong = 4, kTypeRational = 5;

// A classic (not Big) TIFF block: its byte order and bounds-checked reads.
struct Tiff {
  const uint8_t* data = nullptr;
  size_t size = 0;
  bool little = true;
  uint16_t U16(size_t at) const {
    return little ? static_cast<uint16_t>(data[at] | (data[at + 1] << 8)) : Be16(data + at);
  }
  uint32_t U32(size_t at) const { return little ? Le32(data + at) : Be32(data + at); }
};

bool OpenTiff(const uint8_t* data, size_t size, Tiff* t) {
  if (data == nullptr || size < 8) return false;
  if (data[0] == 'I' && data[1] == 'I') {
    t->little = true;
  } else if (data[0] == 'M' && data[1] == 'M') {
    t->little = false;
  } else {
    return false;
  }
  t->data = data;
  t->size = size;
  return t->U16(2) == 42;  // 43 would be BigTIFF, which EXIF never uses
}

// One entry of an IFD: its type, value count and where its values are (inline in the entry's
// value field when they fit in 4 bytes, else at the offset that field holds), checked to lie
// inside the block.
struct Entry {
  uint16_t type = 0;
  uint32_t count = 0;
  size_t values_at = 0;
};

size_t TypeSize(uint16_t type) {
  switch (type) {
    case 1: case 2: case 6: case 7: return 1;  // BYTE, ASCII, SBYTE, UNDEFINED
    case 3: case 8: return 2;                  // SHORT, SSHORT
    case 4: case 9: case 11: case 13: return 4;  // LONG, SLONG, FLOAT, IFD
    case 5: case 10: case 12: return 8;          // RATIONAL, SRATIONAL, DOUBLE
    default: return 0;
  }
}

bool FindEntry(const Tiff& t, size_t ifd, uint16_t tag, Entry* found) {
  if (ifd > t.size - 2) return false;  // t.size >= 8 (OpenTiff)
  const size_t count = t.U16(ifd);
  if (count > (t.size - ifd - 2) / 12) return false;
  for (size_t i = 0; i < count; ++i) {
    const size_t entry = ifd + 2 + 12 * i;
    if (t.U16(entry) != tag) continue;
    Entry e{t.U16(entry + 2), t.U32(entry + 4), entry + 8};
    const size_t unit = TypeSize(e.type);
    if (unit == 0 || e.count == 0 || e.count > t.size / unit) return false;
    const size_t bytes = unit * e.count;
    if (bytes > 4) {
      e.values_at = t.U32(entry + 8);
      if (e.values_at > t.size || bytes > t.size - e.values_at) return false;
    }
    *found = e;
    return true;
  }
  return false;
}

size_t Ifd0(const Tiff& t) { return t.U32(4); }

// The first value of `tag` when it is a SHORT entry of `max_count` values or fewer.
bool FindShort(const Tiff& t, size_t ifd, uint16_t tag, uint32_t max_count, int* value) {
  Entry e;
  if (!FindEntry(t, ifd, tag, &e) || e.type != kTypeShort || e.count > max_count) return false;
  *value = t.U16(e.values_at);
  return true;
}

// The offset a LONG (or IFD-typed) entry holds: a sub-IFD pointer.
bool FindPointer(const Tiff& t, size_t ifd, uint16_t tag, size_t* offset) {
  constexpr uint16_t kTypeIfd = 13;
  Entry e;
  if (!FindEntry(t, ifd, tag, &e) || (e.type != kTypeLong && e.type != kTypeIfd) || e.count != 1)
    return false;
  *offset = t.U32(e.values_at);
  return true;
}

// Value `index` of a RATIONAL entry; false when absent or its denominator is zero.
bool FindRational(const Tiff& t, size_t ifd, uint16_t tag, uint32_t index, double* value) {
  Entry e;
  if (!FindEntry(t, ifd, tag, &e) || e.type != kTypeRational || index >= e.count) return false;
  const size_t at = e.values_at + 8 * size_t{index};
  const uint32_t num = t.U32(at), den = t.U32(at + 4);
  if (den == 0) return false;
  *value = static_cast<double>(num) / den;
  return true;
}

// An ASCII entry's text (up to its first NUL, trailing spaces removed); empty when absent.
std::string FindAscii(const Tiff& t, size_t ifd, uint16_t tag) {
  Entry e;
  if (!FindEntry(t, ifd, tag, &e) || e.type != kTypeAscii) return {};
  std::string text(reinterpret_cast<const char*>(t.data + e.values_at), e.count);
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

// Degrees from the three RATIONALs (degrees, minutes, seconds) of a GPS coordinate, signed by its
// reference ("N"/"S", "E"/"W"), within +-limit.
bool FindCoordinate(const Tiff& t, size_t gps, uint16_t ref_tag, uint16_t tag, char negative,
                    double limit, double* deg) {
  const std::string ref = FindAscii(t, gps, ref_tag);
  double d, m, s;
  if (ref.size() != 1 || !FindRational(t, gps, tag, 0, &d) || !FindRational(t, gps, tag, 1, &m) ||
      !FindRational(t, gps, tag, 2, &s))
    return false;
  *deg = (d + m / 60 + s / 3600) * (ref[0] == negative ? -1 : 1);
  return std::abs(*deg) <= limit;
}

std::optional<GpsFix> FindGps(const Tiff& t, size_t gps) {
  if (FindAscii(t, gps, 0x0009) == "V") return std::nullopt;  // GPSStatus: measurement void
  GpsFix fix;
  if (!FindCoordinate(t, gps, 0x0001, 0x0002, 'S', 90, &fix.latitude_deg) ||
      !FindCoordinate(t, gps, 0x0003, 0x0004, 'W', 180, &fix.longitude_deg) ||
      !FindRational(t, gps, 0x0006, 0, &fix.altitude_m))
    return std::nullopt;
  if (fix.latitude_deg == 0 && fix.longitude_deg == 0) return std::nullopt;
  Entry ref;  // GPSAltitudeRef: 0 above sea level (also when absent), 1 below
  if (FindEntry(t, gps, 0x0005, &ref) && ref.type == kTypeByte && t.data[ref.values_at] == 1)
    fix.altitude_m = -fix.altitude_m;
  return fix;
}

// Cameras whose EXIF has FocalLength but no FocalLengthIn35mmFilm: their sensor width (the
// longer side, mm, from the makers' specifications). The table of docs/cameras.md.
struct Sensor {
  const char* make;   // the start of the EXIF Make
  const char* model;  // the EXIF Model
  double width_mm;
};
constexpr Sensor kSensors[] = {
    {"Canon", "Canon EOS 5D", 35.8},         {"Canon", "Canon EOS 5D Mark II", 36.0},
    {"Canon", "Canon EOS 5D Mark III", 36.0}, {"Canon", "Canon EOS 6D", 35.8},
    {"Canon", "Canon EOS 7D", 22.3},          {"Canon", "Canon EOS 80D", 22.5},
    {"NIKON", "NIKON D750", 35.9},            {"NIKON", "NIKON D800", 35.9},
    {"NIKON", "NIKON D810", 35.9},            {"NIKON", "NIKON D7500", 23.5},
    {"SONY", "ILCE-7M3", 35.6},               {"SONY", "ILCE-6000", 23.5},
    {"SONY", "DSC-RX100", 13.2},              {"FUJIFILM", "X-T2", 23.6},
    {"Panasonic", "DMC-GH4", 17.3},           {"DJI", "FC330", 6.17},
    {"DJI", "FC6310", 13.2},
};

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Trimmed(const std::string& s) {
  const size_t b = s.find_first_not_of(' ');
  return b == std::string::npos ? std::string() : s.substr(b, s.find_last_not_of(' ') - b + 1);
}

std::string Number(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

}  // namespace

int ParseTiffOrientation(const uint8_t* tiff, size_t size) {
  Tiff t;
  int value = 1;
  if (!OpenTiff(tiff, size, &t) || !FindShort(t, Ifd0(t), kOrientationTag, 1, &value)) return 1;
  return value >= 1 && value <= 8 ? value : 1;
}

int TiffExtraSamples(const uint8_t* tiff, size_t size) {
  constexpr uint16_t kExtraSamplesTag = 338;
  Tiff t;
  int value = -1;
  return OpenTiff(tiff, size, &t) && FindShort(t, Ifd0(t), kExtraSamplesTag, 2, &value) ? value
                                                                                      : -1;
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

std::string ExifData::Camera() const {
  return make.empty() || model.empty() ? make + model : make + " " + model;
}

ExifData ReadExif(const uint8_t* data, size_t size) {
  ExifData exif;
  const Block block = FindExif(data, size);
  Tiff t;
  if (!OpenTiff(block.data, block.size, &t)) return exif;
  const size_t ifd0 = Ifd0(t);
  exif.orientation = ParseTiffOrientation(block.data, block.size);
  exif.make = FindAscii(t, ifd0, 0x010F);
  exif.model = FindAscii(t, ifd0, 0x0110);
  size_t sub = 0;
  if (FindPointer(t, ifd0, 0x8769, &sub)) {  // the Exif IFD
    double mm = 0;
    if (FindRational(t, sub, 0x920A, 0, &mm) && mm > 0 && std::isfinite(mm))
      exif.focal_length_mm = mm;
    int mm35 = 0;
    if (FindShort(t, sub, 0xA405, 1, &mm35)) exif.focal_length_35mm = mm35;
  }
  if (FindPointer(t, ifd0, 0x8825, &sub)) exif.gps = FindGps(t, sub);
  return exif;
}

double SensorWidthMm(const std::string& make, const std::string& model) {
  const std::string m = Lower(Trimmed(model)), k = Lower(Trimmed(make));
  for (const Sensor& s : kSensors) {
    const std::string table_make = Lower(s.make);
    if (m == Lower(s.model) && k.compare(0, table_make.size(), table_make) == 0)
      return s.width_mm;
  }
  return 0;
}

std::optional<ExifFocal> FocalFromExif(const ExifData& exif, int width, int height) {
  if (width <= 0 || height <= 0) return std::nullopt;
  if (exif.focal_length_35mm > 0) {
    return ExifFocal{exif.focal_length_35mm * std::hypot(width, height) / std::hypot(36.0, 24.0),
                     "FocalLengthIn35mmFilm " + Number(exif.focal_length_35mm) + " mm"};
  }
  const double sensor = SensorWidthMm(exif.make, exif.model);
  if (exif.focal_length_mm > 0 && sensor > 0) {
    return ExifFocal{exif.focal_length_mm * std::max(width, height) / sensor,
                     "FocalLength " + Number(exif.focal_length_mm) + " mm, " + Number(sensor) +
                         " mm sensor"};
  }
  return std::nullopt;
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
