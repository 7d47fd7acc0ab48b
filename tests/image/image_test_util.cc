#include "image_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace gth::image::testing {
namespace {

void Put16(Bytes& b, uint16_t v, bool be) {
  if (be) {
    b.push_back(v >> 8);
    b.push_back(v & 0xFF);
  } else {
    b.push_back(v & 0xFF);
    b.push_back(v >> 8);
  }
}
void Put32(Bytes& b, uint32_t v, bool be) {
  if (be) {
    Put16(b, v >> 16, true);
    Put16(b, v & 0xFFFF, true);
  } else {
    Put16(b, v & 0xFFFF, false);
    Put16(b, v >> 16, false);
  }
}

uint32_t Crc32(const uint8_t* p, size_t n) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return c ^ 0xFFFFFFFFu;
}

uint32_t Adler32(const Bytes& b) {
  uint32_t s1 = 1, s2 = 0;
  for (uint8_t v : b) {
    s1 = (s1 + v) % 65521;
    s2 = (s2 + s1) % 65521;
  }
  return (s2 << 16) | s1;
}

Bytes Chunk(const std::string& type, const Bytes& data) {
  Bytes c;
  Put32(c, static_cast<uint32_t>(data.size()), true);
  c.insert(c.end(), type.begin(), type.end());
  c.insert(c.end(), data.begin(), data.end());
  const uint32_t crc = Crc32(c.data() + 4, c.size() - 4);
  Put32(c, crc, true);
  return c;
}

}  // namespace

Bytes ExifTiffBlock(int orientation, bool be) {
  Bytes t;
  if (be) {
    t = {'M', 'M', 0, 42};
  } else {
    t = {'I', 'I', 42, 0};
  }
  Put32(t, 8, be);       // IFD0 offset
  Put16(t, 2, be);       // two entries: a harmless one, then Orientation
  Put16(t, 0x010F, be);  // Make, ASCII, 4 bytes inline "gth\0"
  Put16(t, 2, be);
  Put32(t, 4, be);
  t.insert(t.end(), {'g', 't', 'h', 0});
  Put16(t, 0x0112, be);  // Orientation, SHORT, count 1
  Put16(t, 3, be);
  Put32(t, 1, be);
  Put16(t, static_cast<uint16_t>(orientation), be);
  Put16(t, 0, be);
  Put32(t, 0, be);  // no next IFD
  return t;
}

namespace {

// One IFD entry: its values already in the block's byte order, or (points_to >= 0) a LONG
// pointer to another IFD of the block.
struct Tag {
  uint16_t tag = 0, type = 0;
  uint32_t count = 0;
  Bytes value;
  int points_to = -1;
};

// A TIFF block of IFDs laid out one after the other (IFD 0 first), each followed by its values
// that do not fit in 4 bytes.
Bytes TiffWithIfds(std::vector<std::vector<Tag>> ifds, bool be) {
  std::vector<uint32_t> start(ifds.size());
  uint32_t at = 8;
  for (size_t i = 0; i < ifds.size(); ++i) {
    start[i] = at;
    at += 2 + 12 * static_cast<uint32_t>(ifds[i].size()) + 4;
    for (const Tag& t : ifds[i])
      if (t.value.size() > 4) at += static_cast<uint32_t>(t.value.size() + t.value.size() % 2);
  }
  Bytes b = be ? Bytes{'M', 'M', 0, 42} : Bytes{'I', 'I', 42, 0};
  Put32(b, 8, be);
  for (size_t i = 0; i < ifds.size(); ++i) {
    std::sort(ifds[i].begin(), ifds[i].end(), [](const Tag& x, const Tag& y) { return x.tag < y.tag; });
    uint32_t data = start[i] + 2 + 12 * static_cast<uint32_t>(ifds[i].size()) + 4;
    Bytes values;
    Put16(b, static_cast<uint16_t>(ifds[i].size()), be);
    for (Tag t : ifds[i]) {
      if (t.points_to >= 0) Put32(t.value, start[t.points_to], be);
      Put16(b, t.tag, be);
      Put16(b, t.type, be);
      Put32(b, t.count, be);
      if (t.value.size() <= 4) {
        t.value.resize(4, 0);
        b.insert(b.end(), t.value.begin(), t.value.end());
      } else {
        Put32(b, data + static_cast<uint32_t>(values.size()), be);
        values.insert(values.end(), t.value.begin(), t.value.end());
        if (t.value.size() % 2) values.push_back(0);
      }
    }
    Put32(b, 0, be);  // no next IFD
    b.insert(b.end(), values.begin(), values.end());
  }
  return b;
}

Tag Ascii(uint16_t tag, const std::string& text) {
  Tag t{tag, 2, static_cast<uint32_t>(text.size() + 1), Bytes(text.begin(), text.end())};
  t.value.push_back(0);
  return t;
}

Tag Rationals(uint16_t tag, const std::vector<std::pair<uint32_t, uint32_t>>& values, bool be) {
  Tag t{tag, 5, static_cast<uint32_t>(values.size()), {}};
  for (const auto& [num, den] : values) {
    Put32(t.value, num, be);
    Put32(t.value, den, be);
  }
  return t;
}

// Degrees as degrees, minutes and seconds (micro-arcseconds: 3e-8 m on the ground).
std::vector<std::pair<uint32_t, uint32_t>> Dms(double deg) {
  deg = std::abs(deg);
  const uint32_t d = static_cast<uint32_t>(deg);
  const double minutes = (deg - d) * 60;
  const uint32_t m = static_cast<uint32_t>(minutes);
  return {{d, 1}, {m, 1}, {static_cast<uint32_t>(std::llround((minutes - m) * 60 * 1e6)), 1000000}};
}

}  // namespace

Bytes CameraExifBlock(const ExifTags& tags, bool be) {
  std::vector<std::vector<Tag>> ifds(1);
  if (!tags.make.empty()) ifds[0].push_back(Ascii(0x010F, tags.make));
  if (!tags.model.empty()) ifds[0].push_back(Ascii(0x0110, tags.model));
  std::vector<Tag> exif;
  if (tags.focal_num > 0) exif.push_back(Rationals(0x920A, {{tags.focal_num, tags.focal_den}}, be));
  if (tags.focal_35mm > 0) {
    Tag t{0xA405, 3, 1, {}};
    Put16(t.value, static_cast<uint16_t>(tags.focal_35mm), be);
    exif.push_back(t);
  }
  if (!exif.empty()) {
    ifds[0].push_back(Tag{0x8769, 4, 1, {}, static_cast<int>(ifds.size())});
    ifds.push_back(exif);
  }
  if (tags.gps) {
    std::vector<Tag> gps = {Ascii(0x0001, tags.latitude_deg < 0 ? "S" : "N"),
                            Rationals(0x0002, Dms(tags.latitude_deg), be),
                            Ascii(0x0003, tags.longitude_deg < 0 ? "W" : "E"),
                            Rationals(0x0004, Dms(tags.longitude_deg), be),
                            Tag{0x0005, 1, 1, {static_cast<uint8_t>(tags.altitude_m < 0 ? 1 : 0)}},
                            Rationals(0x0006, {{static_cast<uint32_t>(std::llround(std::abs(tags.altitude_m) * 1000)), 1000}}, be)};
    ifds[0].push_back(Tag{0x8825, 4, 1, {}, static_cast<int>(ifds.size())});
    ifds.push_back(gps);
  }
  return TiffWithIfds(ifds, be);
}

Bytes InsertJpegExif(const Bytes& jpeg, int orientation) {
  return InsertJpegApp1(jpeg, ExifTiffBlock(orientation, true));
}

Bytes InsertJpegApp1(const Bytes& jpeg, const Bytes& tiff) {
  Bytes payload = {'E', 'x', 'i', 'f', 0, 0};
  payload.insert(payload.end(), tiff.begin(), tiff.end());
  Bytes seg = {0xFF, 0xE1};
  Put16(seg, static_cast<uint16_t>(payload.size() + 2), true);
  seg.insert(seg.end(), payload.begin(), payload.end());
  Bytes out(jpeg.size() + seg.size());
  std::copy(jpeg.begin(), jpeg.begin() + 2, out.begin());  // SOI
  std::copy(seg.begin(), seg.end(), out.begin() + 2);
  std::copy(jpeg.begin() + 2, jpeg.end(), out.begin() + 2 + seg.size());
  return out;
}

Bytes InsertPngChunk(const Bytes& png, const std::string& type, const Bytes& data) {
  const size_t after_ihdr = 8 + 12 + 13;
  Bytes out(png.begin(), png.begin() + after_ihdr);
  const Bytes c = Chunk(type, data);
  out.insert(out.end(), c.begin(), c.end());
  out.insert(out.end(), png.begin() + after_ihdr, png.end());
  return out;
}

Bytes EncodePng(const Bytes& samples, int width, int height, int channels) {
  static const uint8_t kColorType[5] = {0, 0, 4, 2, 6};
  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Bytes ihdr;
  Put32(ihdr, width, true);
  Put32(ihdr, height, true);
  ihdr.insert(ihdr.end(), {8, kColorType[channels], 0, 0, 0});
  Bytes c = Chunk("IHDR", ihdr);
  png.insert(png.end(), c.begin(), c.end());
  // Filter type 0 per row, then zlib with stored blocks.
  Bytes raw;
  const size_t row = static_cast<size_t>(width) * channels;
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);
    raw.insert(raw.end(), samples.begin() + y * row, samples.begin() + (y + 1) * row);
  }
  Bytes z = {0x78, 0x01};
  for (size_t pos = 0; pos < raw.size() || pos == 0;) {
    const size_t n = std::min<size_t>(65535, raw.size() - pos);
    const bool last = pos + n == raw.size();
    z.push_back(last ? 1 : 0);
    Put16(z, static_cast<uint16_t>(n), false);
    Put16(z, static_cast<uint16_t>(~n), false);
    z.insert(z.end(), raw.begin() + pos, raw.begin() + pos + n);
    pos += n;
    if (last) break;
  }
  Put32(z, Adler32(raw), true);
  c = Chunk("IDAT", z);
  png.insert(png.end(), c.begin(), c.end());
  c = Chunk("IEND", {});
  png.insert(png.end(), c.begin(), c.end());
  return png;
}

Bytes EncodeTiff(
    const Bytes& samples, int width, int height, int channels, int bits, int orientation) {
  const bool be = false;
  Bytes t = {'I', 'I', 42, 0};
  const uint32_t data_offset = 8;
  const uint32_t data_size = static_cast<uint32_t>(samples.size());
  uint32_t bps_offset = data_offset + data_size;  // BitsPerSample array when channels > 2
  uint32_t ifd_offset = bps_offset + (channels > 2 ? 2 * channels : 0);
  ifd_offset += ifd_offset & 1;
  Put32(t, ifd_offset, be);
  t.insert(t.end(), samples.begin(), samples.end());
  if (channels > 2) {
    for (int c = 0; c < channels; ++c) Put16(t, bits, be);
  }
  while (t.size() < ifd_offset) t.push_back(0);
  struct Entry {
    uint16_t tag, type;
    uint32_t count, value;
  };
  std::vector<Entry> e;
  e.push_back({256, 4, 1, static_cast<uint32_t>(width)});
  e.push_back({257, 4, 1, static_cast<uint32_t>(height)});
  if (channels > 2) {
    e.push_back({258, 3, static_cast<uint32_t>(channels), bps_offset});
  } else {
    // Up to two SHORTs fit in the value field.
    e.push_back({258, 3, static_cast<uint32_t>(channels),
                 static_cast<uint32_t>(bits) | (channels == 2 ? uint32_t(bits) << 16 : 0)});
  }
  e.push_back({259, 3, 1, 1});                        // no compression
  e.push_back({262, 3, 1, channels >= 3 ? 2u : 1u});  // RGB or min-is-black
  e.push_back({273, 4, 1, data_offset});              // one strip
  if (orientation) e.push_back({274, 3, 1, static_cast<uint32_t>(orientation)});
  e.push_back({277, 3, 1, static_cast<uint32_t>(channels)});
  e.push_back({278, 4, 1, static_cast<uint32_t>(height)});
  e.push_back({279, 4, 1, data_size});
  e.push_back({284, 3, 1, 1});                                      // interleaved
  if (channels == 2 || channels == 4) e.push_back({338, 3, 1, 2});  // unassociated alpha
  Put16(t, static_cast<uint16_t>(e.size()), be);
  for (const Entry& x : e) {
    Put16(t, x.tag, be);
    Put16(t, x.type, be);
    Put32(t, x.count, be);
    if (x.type == 3 && x.count == 1) {
      Put16(t, static_cast<uint16_t>(x.value), be);
      Put16(t, 0, be);
    } else {
      Put32(t, x.value, be);
    }
  }
  Put32(t, 0, be);
  return t;
}

RgbImage Orient(const RgbImage& s, int o) {
  const bool swap = o >= 5;
  RgbImage out(swap ? s.height : s.width, swap ? s.width : s.height);
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      // Source pixel of displayed pixel (x, y) for each EXIF orientation.
      int sx = x, sy = y;
      const int W = s.width, H = s.height;
      switch (o) {
        case 2:
          sx = W - 1 - x;
          break;
        case 3:
          sx = W - 1 - x;
          sy = H - 1 - y;
          break;
        case 4:
          sy = H - 1 - y;
          break;
        case 5:
          sx = y;
          sy = x;
          break;
        case 6:
          sx = y;
          sy = H - 1 - x;
          break;
        case 7:
          sx = W - 1 - y;
          sy = H - 1 - x;
          break;
        case 8:
          sx = W - 1 - y;
          sy = x;
          break;
        default:
          break;
      }
      std::memcpy(out.Pixel(x, y), s.Pixel(sx, sy), 3);
    }
  }
  return out;
}

void WriteBytes(const std::string& path, const Bytes& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
}

Bytes ReadBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

}  // namespace gth::image::testing
