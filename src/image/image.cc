#include "image/image.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <new>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/check.h"
#include "core/log.h"
#include "image/exif.h"
#include "image/jpeg_stream.h"

namespace gth::image {

RgbImage::RgbImage(int w, int h, uint8_t fill) : width(w), height(h) {
  GTH_CHECK(w >= 0 && h >= 0) << "image size " << w << "x" << h;
  data.assign(static_cast<size_t>(w) * h * 3, fill);
}

namespace {

// OpenCV messages may span lines; ours are one line.
std::string OneLine(std::string s) {
  for (char& c : s) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// 16-bit -> 8-bit: round(v * 255 / 65535). 257 is odd, so v / 257 is never exactly k + 1/2 and
// floor((v + 128) / 257) is the correctly rounded value (see image.h for why this rule).
inline uint8_t From16(uint16_t v) { return static_cast<uint8_t>((v + 128u) / 257u); }

template <typename T>
inline uint8_t FromFloat(T v) {
  if (!(v > T(0))) return 0;  // also NaN
  if (v >= T(1)) return 255;
  return static_cast<uint8_t>(v * T(255) + T(0.5));
}

// Any supported depth -> CV_8U with the same channel count.
cv::Mat To8Bit(const cv::Mat& in, const std::string& label) {
  if (in.depth() == CV_8U) return in;
  cv::Mat out(in.rows, in.cols, CV_MAKETYPE(CV_8U, in.channels()));
  const int n = in.cols * in.channels();
  for (int y = 0; y < in.rows; ++y) {
    uint8_t* dst = out.ptr<uint8_t>(y);
    switch (in.depth()) {
      case CV_16U: {
        const uint16_t* src = in.ptr<uint16_t>(y);
        for (int i = 0; i < n; ++i) dst[i] = From16(src[i]);
        break;
      }
      case CV_32F: {
        const float* src = in.ptr<float>(y);
        for (int i = 0; i < n; ++i) dst[i] = FromFloat(src[i]);
        break;
      }
      case CV_64F: {
        const double* src = in.ptr<double>(y);
        for (int i = 0; i < n; ++i) dst[i] = FromFloat(src[i]);
        break;
      }
      default:
        GTH_FAIL() << label << ": unsupported sample type (signed integer samples)";
    }
  }
  return out;
}

// Rotates/flips a decoded image into viewing orientation (see exif.h for the eight values).
cv::Mat ApplyOrientation(const cv::Mat& in, int orientation) {
  // 2 mirror left-right, 3 rotate 180, 4 mirror top-bottom, 5 transpose, 6 rotate clockwise,
  // 7 transverse (transpose + 180), 8 rotate counter-clockwise.
  cv::Mat out;
  switch (orientation) {
    case 2:
      cv::flip(in, out, 1);
      break;
    case 3:
      cv::flip(in, out, -1);
      break;
    case 4:
      cv::flip(in, out, 0);
      break;
    case 5:
      cv::transpose(in, out);
      break;
    case 6:
      cv::rotate(in, out, cv::ROTATE_90_CLOCKWISE);
      break;
    case 7:
      cv::transpose(in, out);
      cv::flip(out, out, -1);
      break;
    case 8:
      cv::rotate(in, out, cv::ROTATE_90_COUNTERCLOCKWISE);
      break;
    default:
      out = in;
      break;
  }
  return out;
}

// PIL Image.alpha_composite(dst, src) for one channel, for an opaque white destination.
// PIL's integer form (AlphaComposite.c; 7 extra bits of precision, divisions by 255 done as
// ((x >> 8) + x) >> 8 with rounding):
//   blend = dst_a * (255 - a);  out_a255 = a * 255 + blend
//   coef1 = a * 255 * 255 * 128 / out_a255;  coef2 = 255 * 128 - coef1
//   out   = div255(src * coef1 + dst * coef2 + (128 << 7)) >> 7
// and out = dst where a == 0. With dst_a = 255, out_a255 = 65025 so coef1 = 128 a exactly, and
// the result equals round(c * a / 255) + 255 - a for every (c, a) (checked exhaustively in
// image_test.cc).
inline uint8_t OverWhite(uint32_t c, uint32_t a) {
  if (a == 0) return 255;
  constexpr uint32_t kDst = 255;
  const uint32_t out_a255 = a * 255 + kDst * (255 - a);
  const uint32_t coef1 = a * 255 * 255 * 128 / out_a255;
  const uint32_t coef2 = 255 * 128 - coef1;
  const uint32_t t = c * coef1 + kDst * coef2 + (0x80u << 7);
  return static_cast<uint8_t>((((t >> 8) + t) >> 8) >> 7);
}

// The same for colour already multiplied by alpha (c_p = round(c * a / 255)): PIL's result is
// round(c * a / 255) + 255 - a (see OverWhite), i.e. c_p + 255 - a.
inline uint8_t PremultipliedOverWhite(uint32_t cp, uint32_t a) {
  const uint32_t v = cp + 255 - a;
  return static_cast<uint8_t>(v > 255 ? 255 : v);
}

// Undoes premultiplication (for AlphaMode::kDiscard); exact only where a == 255.
inline uint8_t Unpremultiply(uint32_t cp, uint32_t a) {
  if (a == 0) return 0;
  const uint32_t v = (cp * 255 + a / 2) / a;
  return static_cast<uint8_t>(v > 255 ? 255 : v);
}

inline uint8_t FromAlpha(uint32_t c, uint32_t a, AlphaMode mode, bool premultiplied) {
  if (mode == AlphaMode::kCompositeOnWhite) {
    return premultiplied ? PremultipliedOverWhite(c, a) : OverWhite(c, a);
  }
  return premultiplied ? Unpremultiply(c, a) : static_cast<uint8_t>(c);
}

// 8-bit OpenCV channel order (gray, gray+alpha, BGR, BGRA) -> RGB.
RgbImage ToRgb(const cv::Mat& m, AlphaMode alpha, bool premultiplied) {
  RgbImage out(m.cols, m.rows);
  // Plain channel shuffles go through OpenCV's vectorised conversions, written in place.
  cv::Mat dst(m.rows, m.cols, CV_8UC3, out.data.data());
  if (m.channels() == 1 || m.channels() == 3 ||
      (m.channels() == 4 && alpha == AlphaMode::kDiscard && !premultiplied)) {
    const int code = m.channels() == 1   ? cv::COLOR_GRAY2RGB
                     : m.channels() == 3 ? cv::COLOR_BGR2RGB
                                         : cv::COLOR_BGRA2RGB;
    cv::cvtColor(m, dst, code);
    GTH_CHECK(dst.data == out.data.data()) << "cvtColor reallocated its output";
    return out;
  }
  // With alpha: gray + alpha (2 channels) or B, G, R, A (4).
  for (int y = 0; y < m.rows; ++y) {
    const uint8_t* s = m.ptr<uint8_t>(y);
    uint8_t* d = out.Row(y);
    if (m.channels() == 2) {
      for (int x = 0; x < m.cols; ++x, s += 2, d += 3) {
        d[0] = d[1] = d[2] = FromAlpha(s[0], s[1], alpha, premultiplied);
      }
    } else {
      for (int x = 0; x < m.cols; ++x, s += 4, d += 3) {
        d[0] = FromAlpha(s[2], s[3], alpha, premultiplied);
        d[1] = FromAlpha(s[1], s[3], alpha, premultiplied);
        d[2] = FromAlpha(s[0], s[3], alpha, premultiplied);
      }
    }
  }
  return out;
}

// Formats handed to OpenCV, by signature (the decoder OpenCV picks is chosen the same way).
// Everything else is refused before any decoder sees it. DICOM is refused even when another
// signature matches: OpenCV's GDCM decoder claims any data with "DICM" at offset 128, and GDCM
// aborts the process (a failed assert) on malformed data (found by image_decode_fuzzer).
bool Is(const uint8_t* d, size_t n, size_t at, const char* magic, size_t len) {
  return n >= at + len && std::memcmp(d + at, magic, len) == 0;
}

const char* SignatureProblem(const uint8_t* d, size_t n) {
  if (Is(d, n, 128, "DICM", 4)) return "DICOM files are not supported";
  const bool known =
      Is(d, n, 0, "\xFF\xD8\xFF", 3) ||                      // JPEG
      Is(d, n, 0, "\x89PNG\r\n\x1A\n", 8) ||                 // PNG
      Is(d, n, 0, "II*\0", 4) || Is(d, n, 0, "MM\0*", 4) ||  // TIFF
      Is(d, n, 0, "II+\0", 4) || Is(d, n, 0, "MM\0+", 4) ||  // BigTIFF
      Is(d, n, 0, "BM", 2) ||                                // BMP
      (Is(d, n, 0, "RIFF", 4) && Is(d, n, 8, "WEBP", 4)) ||  // WebP
      (n >= 2 && d[0] == 'P' &&
       ((d[1] >= '1' && d[1] <= '7') || d[1] == 'F' || d[1] == 'f')) ||  // PNM, PAM, PFM
      Is(d, n, 0, "\x59\xA6\x6A\x95", 4) ||                              // Sun raster
      Is(d, n, 0, "#?RADIANCE", 10) ||
      Is(d, n, 0, "#?RGBE", 6) ||                     // Radiance HDR
      Is(d, n, 0, "\0\0\0\x0CjP  \r\n\x87\n", 12) ||  // JPEG 2000 (JP2)
      Is(d, n, 0, "\xFF\x4F\xFF\x51", 4) ||           // JPEG 2000 stream
      Is(d, n, 0, "\x76\x2F\x31\x01", 4);             // OpenEXR
  return known ? nullptr : "not a supported image format (unrecognised file signature)";
}

int BitDepth(int cv_depth) {
  switch (cv_depth) {
    case CV_8U:
    case CV_8S:
      return 8;
    case CV_16U:
    case CV_16S:
    case CV_16F:
      return 16;
    case CV_32S:
    case CV_32F:
      return 32;
    default:
      return 64;
  }
}

// The checks before decoding: a size OpenCV takes, a known signature, and for a JPEG an
// end-of-image marker and a stream libjpeg reads without corruption. Returns what libjpeg warned
// about, one line each.
std::vector<std::string> CheckEncodedImage(const uint8_t* data,
                                           size_t size,
                                           const std::string& label) {
  GTH_USER_CHECK(data != nullptr && size > 0) << label << ": empty file (0 bytes)";
  GTH_USER_CHECK(size <= static_cast<size_t>(INT32_MAX))
      << label << ": file too large to decode (" << size << " bytes)";
  const char* problem = SignatureProblem(data, size);
  GTH_USER_CHECK(problem == nullptr) << label << ": " << problem;
  const bool jpeg = size >= 2 && data[0] == 0xFF && data[1] == 0xD8;
  GTH_USER_CHECK(!jpeg || JpegHasEndOfImage(data, size))
      << label << ": corrupt or truncated JPEG (no end-of-image marker after the image data)";
  std::vector<std::string> notes;  // what the decoding libraries said, one line each
  if (jpeg) {
    const JpegDiagnostics diag = CheckJpegStream(data, size);
    for (const std::string& w : diag.warnings) notes.push_back(w + " (libjpeg)");
    GTH_USER_CHECK(diag.fatal.empty())
        << label << ": cannot decode image (libjpeg: " << diag.fatal << ")";
    GTH_USER_CHECK(diag.corrupt.empty())
        << label << ": corrupt JPEG data (libjpeg: " << diag.corrupt[0]
        << "); parts of the image would decode as grey blocks";
  }
  return notes;
}

// cv::imdecode with IMREAD_UNCHANGED (alpha and 16-bit/float samples kept). What the libraries
// print on stderr is added to `notes`, each line once; a failure to decode throws with them.
cv::Mat DecodeWithOpenCv(const uint8_t* data,
                         size_t size,
                         const std::string& label,
                         std::vector<std::string>* notes) {
  cv::Mat decoded;
  std::string why;
  // libpng, libtiff, libwebp and OpenCV's logger print on stderr themselves: heard here instead.
  const std::string printed = CaptureStderr([&] {
    try {
      // IMREAD_UNCHANGED keeps alpha and 16-bit/float samples; orientation is handled below.
      const cv::Mat buffer(1, static_cast<int>(size), CV_8U, const_cast<uint8_t*>(data));
      decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      why = OneLine(e.err.empty() ? e.what() : e.err);
    } catch (const std::bad_alloc&) {
      why = "out of memory";
    }
  });
  std::istringstream lines(printed);
  for (std::string line; std::getline(lines, line);) {
    line = OneLine(line);
    const bool repeat = std::any_of(notes->begin(), notes->end(), [&](const std::string& n) {
      return n.compare(0, line.size(), line) == 0;  // libjpeg saying again what the check heard
    });
    if (!line.empty() && !repeat) notes->push_back(line);
  }
  std::string said;
  for (const std::string& n : *notes) said += (said.empty() ? "" : "; ") + n;
  GTH_USER_CHECK(why.empty()) << label << ": cannot decode image (" << why
                              << (said.empty() ? "" : "; " + said) << ")";
  GTH_USER_CHECK(!decoded.empty())
      << label << ": cannot decode image ("
      << (said.empty() ? "corrupt, truncated, or not a format OpenCV reads" : said) << ")";
  GTH_USER_CHECK(decoded.dims == 2 && decoded.rows > 0 && decoded.cols > 0)
      << label << ": zero-size image";
  GTH_USER_CHECK(decoded.channels() >= 1 && decoded.channels() <= 4)
      << label << ": unsupported channel count " << decoded.channels();
  return decoded;
}

}  // namespace

LoadedImage DecodeImage(const uint8_t* data,
                        size_t size,
                        const std::string& label,
                        const LoadOptions& options) {
  std::vector<std::string> notes = CheckEncodedImage(data, size, label);
  const cv::Mat decoded = DecodeWithOpenCv(data, size, label, &notes);

  LoadedImage out;
  for (const std::string& n : notes) {
    if (options.log_warnings) GTH_LOG(kWarning) << label << ": " << n;
    out.warnings.push_back(n);
  }
  out.source_channels = decoded.channels();
  out.source_bit_depth = BitDepth(decoded.depth());
  out.exif = ReadExif(data, size);
  // What OpenCV 4.6 itself does (verified by image_test.cc): its TIFF decoder applies the
  // Orientation tag even under IMREAD_UNCHANGED, and returns 8-bit RGBA with unassociated alpha
  // (ExtraSamples = 2) premultiplied, through libtiff's RGBA interface; associated alpha
  // (ExtraSamples = 1) is premultiplied in the file itself. Other decoders apply nothing.
  const bool tiff = SniffContainer(data, size) == Container::kTiff;
  int transform = options.apply_exif_orientation ? out.exif.orientation : 1;
  if (tiff) {
    transform = options.apply_exif_orientation ? 1 : InverseOrientation(out.exif.orientation);
  }
  bool premultiplied = false;
  if (tiff && decoded.channels() == 4) {
    const int extra = TiffExtraSamples(data, size);
    premultiplied = extra == 1 || (extra == 2 && decoded.depth() == CV_8U);
  }
  try {
    cv::Mat m8 = To8Bit(decoded, label);
    m8 = ApplyOrientation(m8, transform);
    out.rgb = ToRgb(m8, options.alpha, premultiplied);
  } catch (const cv::Exception& e) {
    GTH_FAIL() << label << ": cannot convert image (" << OneLine(e.err) << ")";
  } catch (const std::bad_alloc&) {
    GTH_FAIL() << label << ": out of memory converting a " << decoded.cols << "x" << decoded.rows
               << " image";
  }
  return out;
}

LoadedImage LoadImage(const std::string& path, const LoadOptions& options) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    GTH_FAIL() << path << ": cannot open image ("
               << (errno == ENOENT ? "no such file" : std::strerror(errno)) << ")";
  }
  GTH_USER_CHECK(!S_ISDIR(st.st_mode)) << path << ": is a directory, not an image file";
  GTH_USER_CHECK(S_ISREG(st.st_mode)) << path << ": not a regular file";
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  GTH_USER_CHECK(fd >= 0) << path << ": cannot open image (" << std::strerror(errno) << ")";
  std::vector<uint8_t> bytes;
  std::string read_error;
  try {
    bytes.resize(static_cast<size_t>(st.st_size));
    size_t done = 0;
    while (done < bytes.size()) {
      ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        read_error = std::strerror(errno);
        break;
      }
      if (n == 0) break;  // the file shrank while reading
      done += static_cast<size_t>(n);
    }
    bytes.resize(done);
  } catch (const std::bad_alloc&) {
    read_error = "out of memory";
  }
  ::close(fd);
  GTH_USER_CHECK(read_error.empty()) << path << ": cannot read image (" << read_error << ")";
  GTH_USER_CHECK(!bytes.empty()) << path << ": empty file (0 bytes)";
  return DecodeImage(bytes.data(), bytes.size(), path, options);
}

std::vector<uint8_t> EncodePng(const RgbImage& image) {
  GTH_CHECK(!image.empty()) << "EncodePng: empty image";
  cv::Mat bgr;
  cv::cvtColor(cv::Mat(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.data.data())),
               bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> png;
  GTH_CHECK(cv::imencode(".png", bgr, png))
      << "EncodePng: OpenCV could not encode " << image.width << "x" << image.height;
  return png;
}

}  // namespace gth::image
