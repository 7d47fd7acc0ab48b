// Reader for NumPy's array files: `.npy` (one array) and `.npz` (a zip archive of `.npy` files,
// stored or deflated, as numpy.savez / savez_compressed write them), and a float32 `.npy` writer.
//
// .npy layout (NumPy's format spec, versions 1.0, 2.0 and 3.0):
//   "\x93NUMPY" major minor, header length (u16 LE in 1.0, u32 LE in 2.0/3.0), the header: a
//   Python dict literal {'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), } padded with
//   spaces and a newline, then the array's bytes in C order.
// The header parser is ours and accepts only that literal form: numeric little-endian (or
// byte-order-free) dtypes (f2 f4 f8, i1 i2 i4 i8, u1, b1), C order, non-negative dimensions,
// and a data block of exactly shape x item size bytes. Object arrays (pickles), structured
// dtypes, big-endian and Fortran-ordered data are refused by name. The zip container is read with
// libzip; every member's sizes are checked before anything is allocated.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/safetensors.h"
#include "core/tensor.h"

namespace gth {

struct NpyHeader {
  DType dtype = DType::kF32;
  std::string descr;      // as written, e.g. "<f4" (for messages)
  Shape shape;
  size_t data_offset = 0;  // bytes before the array data
  int64_t data_bytes = 0;  // numel x item size
};

// Parses the header of a .npy held in data[0, size) (`size` may be only a prefix of the file:
// the header must lie inside it). Throws gth::Error naming `label` and the problem.
NpyHeader ParseNpyHeader(const uint8_t* data, size_t size, const std::string& label);

// One array file: a .npz archive or a single .npy (the array then named after the file).
// Arrays are read on request, converted to float32.
class NpyArrays {
 public:
  // Throws gth::Error naming `path` (and the member) on any problem.
  static NpyArrays Open(const std::string& path);
  // The same from an in-memory .npz (the fuzzer and tests); `data` must outlive the object.
  static NpyArrays FromZipBuffer(const uint8_t* data, size_t size, const std::string& label);
  NpyArrays(NpyArrays&&) noexcept;
  NpyArrays& operator=(NpyArrays&&) noexcept;
  ~NpyArrays();

  const std::string& label() const { return label_; }
  // Array names: the member names without ".npy", sorted (including members that turn out
  // unreadable, e.g. pickled object arrays: Info and GetFloat say why).
  std::vector<std::string> names() const;
  bool Has(const std::string& name) const { return members_.count(name) != 0; }
  const NpyHeader& Info(const std::string& name) const;
  Tensor GetFloat(const std::string& name) const;

 private:
  NpyArrays() = default;
  void Index();
  struct Member {
    int64_t index = -1;  // zip entry (-1: the single .npy file)
    NpyHeader header;
    std::string problem;  // why it cannot be read (reported when it is asked for)
  };
  std::string label_;
  void* zip_ = nullptr;  // zip_t*
  std::string npy_path_;  // a single .npy
  std::map<std::string, Member> members_;
};

// Writes `data` (float32, C order, ShapeNumel(shape) values) as a format 1.0 `.npy`, as
// numpy.save does. Plain writes, no fsync or rename: meant for the many files of a
// StagedDirectory (core/fs.h). Throws gth::Error naming `path`.
void WriteNpyFloat32(const std::string& path, const float* data, const Shape& shape);

}  // namespace gth
