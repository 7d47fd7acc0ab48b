// A JPEG's compressed stream checked with libjpeg itself before the image is decoded.
//
// libjpeg recovers from corrupt entropy-coded data with a warning ("Corrupt JPEG data: ...")
// and fills what it could not decode with grey blocks; OpenCV passes such an image on as good
// and lets libjpeg print the warning on stderr. This check runs libjpeg's whole decoder over
// the stream (at 1/8 scale, so nearly all of the cost is the entropy decoding where the
// corruption shows) with an error manager of ours that collects the messages instead.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gth::image {

struct JpegDiagnostics {
  std::string fatal;                  // libjpeg could not decode the stream (its message)
  std::vector<std::string> corrupt;   // recovered corruption: the image would be damaged
  std::vector<std::string> warnings;  // harmless notes (unknown JFIF revision, Adobe transform...)
};

JpegDiagnostics CheckJpegStream(const uint8_t* data, size_t size);

}  // namespace gth::image
