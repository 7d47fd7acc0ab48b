#include "image/jpeg_stream.h"

#include <csetjmp>
#include <cstdio>
#include <cstring>

// jpeglib.h needs size_t and FILE declared first.
#include <jpeglib.h>

namespace gth::image {

namespace {

struct ErrorManager {
  jpeg_error_mgr base;
  std::jmp_buf jump;
  JpegDiagnostics* out;
};

std::string Message(j_common_ptr cinfo) {
  char buf[JMSG_LENGTH_MAX];
  (*cinfo->err->format_message)(cinfo, buf);
  return buf;
}

void OnError(j_common_ptr cinfo) {
  auto* err = reinterpret_cast<ErrorManager*>(cinfo->err);
  err->out->fatal = Message(cinfo);
  std::longjmp(err->jump, 1);
}

// level -1: a warning (recoverable corruption or a note); >= 0: trace messages, ignored.
void OnMessage(j_common_ptr cinfo, int level) {
  if (level >= 0) return;
  auto* err = reinterpret_cast<ErrorManager*>(cinfo->err);
  const std::string m = Message(cinfo);
  const bool damage = m.find("Corrupt") != std::string::npos || m.find("Premature") != std::string::npos ||
                      m.find("Invalid SOS") != std::string::npos;
  (damage ? err->out->corrupt : err->out->warnings).push_back(m);
}

// Runs the decoder; a libjpeg error longjmps back here. Only plain C data lives in this frame.
void Decode(jpeg_decompress_struct* cinfo, ErrorManager* err, const uint8_t* data, size_t size) {
  if (setjmp(err->jump)) return;
  jpeg_create_decompress(cinfo);
  jpeg_mem_src(cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(cinfo, TRUE);
  // OpenCV refuses images above 2^30 pixels; so do we, before libjpeg allocates anything big.
  if (static_cast<uint64_t>(cinfo->image_width) * cinfo->image_height > (uint64_t{1} << 30)) {
    err->out->fatal = "image too large (" + std::to_string(cinfo->image_width) + "x" +
                      std::to_string(cinfo->image_height) + " pixels)";
    return;
  }
  cinfo->scale_num = 1;
  cinfo->scale_denom = 8;
  cinfo->dct_method = JDCT_IFAST;
  cinfo->do_fancy_upsampling = FALSE;
  if (cinfo->jpeg_color_space == JCS_YCbCr) cinfo->out_color_space = JCS_GRAYSCALE;
  jpeg_start_decompress(cinfo);
  const size_t row = static_cast<size_t>(cinfo->output_width) * cinfo->output_components;
  JSAMPARRAY buffer = (*cinfo->mem->alloc_sarray)(reinterpret_cast<j_common_ptr>(cinfo), JPOOL_IMAGE,
                                                  static_cast<JDIMENSION>(row), 1);
  while (cinfo->output_scanline < cinfo->output_height) jpeg_read_scanlines(cinfo, buffer, 1);
  jpeg_finish_decompress(cinfo);
}

}  // namespace

JpegDiagnostics CheckJpegStream(const uint8_t* data, size_t size) {
  JpegDiagnostics out;
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof(cinfo));
  ErrorManager err;
  cinfo.err = jpeg_std_error(&err.base);
  err.base.error_exit = OnError;
  err.base.emit_message = OnMessage;
  err.out = &out;
  Decode(&cinfo, &err, data, size);
  jpeg_destroy_decompress(&cinfo);
  return out;
}

}  // namespace gth::image
