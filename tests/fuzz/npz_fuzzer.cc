// Fuzzes the .npz / .npy reader: any byte string, taken as a zip archive (libzip) and as a bare
// .npy header, must either give arrays whose every element can be read, or throw gth::Error;
// never crash, hang or read out of bounds.
#include <cstddef>
#include <cstdint>

#include "core/check.h"
#include "core/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const gth::NpyHeader h = gth::ParseNpyHeader(data, size, "fuzz.npy");
    (void)h;
  } catch (const gth::Error&) {
  }
  try {
    const gth::NpyArrays arrays = gth::NpyArrays::FromZipBuffer(data, size, "fuzz.npz");
    for (const std::string& name : arrays.names()) {
      try {
        const gth::Tensor t = arrays.GetFloat(name);
        volatile float sink = t.numel() ? t[t.numel() - 1] : 0.0f;
        (void)sink;
      } catch (const gth::Error&) {
      }
    }
  } catch (const gth::Error&) {
  }
  return 0;
}
