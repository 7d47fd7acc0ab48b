// Reader and writer for the safetensors format:
//   [u64 little-endian N][N bytes of JSON header][data block]
//   header = {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ...,
//             "__metadata__": {"key": "value"}}   (offsets relative to the data block)
//
// The reader memory-maps the file and validates everything before any tensor is touched: the
// header length against the file size, the JSON itself, every dtype, shape and offset pair, that
// each byte range matches dtype size x element count, lies inside the data block, and does not
// overlap another tensor. Any violation throws gth::Error naming the file and the problem.
// F32 tensors are returned as zero-copy views of the mapping when aligned; F16, BF16, F64 and
// integer tensors are converted to float32 on request.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/tensor.h"

namespace gth {

enum class DType { kF64, kF32, kF16, kBF16, kI64, kI32, kI16, kI8, kU8, kBool };
const char* DTypeName(DType dtype);
int DTypeSize(DType dtype);

struct TensorInfo {
  std::string name;
  DType dtype = DType::kF32;
  Shape shape;
  uint64_t begin = 0;  // byte offsets inside the data block
  uint64_t end = 0;
};

class SafetensorsFile {
 public:
  // Maps and validates `path`; throws gth::Error on any problem.
  static SafetensorsFile Open(const std::string& path);
  // Parses an in-memory buffer (the fuzzer and tests use this); `data` must outlive the object.
  static SafetensorsFile FromBuffer(const uint8_t* data, size_t size, const std::string& label);

  const std::string& path() const { return path_; }
  bool Has(const std::string& name) const { return index_.count(name) != 0; }
  const TensorInfo& Info(const std::string& name) const;
  // All tensors, sorted by name.
  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

  // Float32 view or converted copy of a floating-point or integer tensor.
  Tensor GetFloat(const std::string& name) const;
  std::vector<int64_t> GetInt64(const std::string& name) const;
  // Raw bytes of a tensor (little-endian, as stored).
  const uint8_t* RawData(const std::string& name) const;

 private:
  std::string path_;
  std::shared_ptr<void> mapping_;  // keeps the mmap alive for zero-copy views
  const uint8_t* data_ = nullptr;  // start of the data block
  std::vector<TensorInfo> tensors_;
  std::map<std::string, size_t> index_;
  std::map<std::string, std::string> metadata_;
};

// Accumulates tensors and writes one safetensors file atomically (temp file + rename).
class SafetensorsWriter {
 public:
  void Add(const std::string& name, const Tensor& tensor);
  void AddInt64(const std::string& name, const std::vector<int64_t>& values, Shape shape);
  void AddRaw(const std::string& name, DType dtype, Shape shape, std::vector<uint8_t> bytes);
  void SetMetadata(const std::string& key, const std::string& value) { metadata_[key] = value; }
  bool Has(const std::string& name) const { return entries_.count(name) != 0; }
  // Serialises to bytes (header sorted by name, padded to 8 bytes).
  std::vector<uint8_t> Serialize() const;
  void Write(const std::string& path) const;

 private:
  struct Entry {
    DType dtype;
    Shape shape;
    std::vector<uint8_t> bytes;
  };
  std::map<std::string, Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

// Number conversions used by the loader (exposed for tests).
float Bf16ToFloat(uint16_t bits);
float Fp16ToFloat(uint16_t bits);
uint16_t FloatToBf16(float value);  // round to nearest even
// n little-endian values of `dtype` at src -> float32 (float64 and int64 rounded to nearest).
void ConvertToFloat(DType dtype, const uint8_t* src, int64_t n, float* dst);

}  // namespace gth
