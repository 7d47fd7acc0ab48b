#include "core/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "core/fs.h"

namespace gth {

namespace {

constexpr uint64_t kMaxHeaderBytes = 100u << 20;  // the format's own limit
constexpr int kMaxJsonDepth = 8;                  // a valid header nests 3 deep

struct DTypeEntry {
  const char* name;
  DType dtype;
  int size;
};
constexpr DTypeEntry kDTypes[] = {
    {"F64", DType::kF64, 8},   {"F32", DType::kF32, 4}, {"F16", DType::kF16, 2},
    {"BF16", DType::kBF16, 2}, {"I64", DType::kI64, 8}, {"I32", DType::kI32, 4},
    {"I16", DType::kI16, 2},   {"I8", DType::kI8, 1},   {"U8", DType::kU8, 1},
    {"BOOL", DType::kBool, 1},
};

bool ParseDType(const std::string& s, DType* dtype) {
  for (const auto& e : kDTypes) {
    if (s == e.name) {
      *dtype = e.dtype;
      return true;
    }
  }
  return false;
}

// Rejects absurd nesting before handing the header to the JSON parser.
bool JsonDepthOk(const char* p, size_t n) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < n; ++i) {
    char c = p[i];
    if (in_string) {
      if (c == '\\')
        ++i;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > kMaxJsonDepth) return false;
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
  return true;
}

uint64_t ReadU64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

const char* DTypeName(DType dtype) {
  for (const auto& e : kDTypes)
    if (e.dtype == dtype) return e.name;
  return "?";
}

int DTypeSize(DType dtype) {
  for (const auto& e : kDTypes)
    if (e.dtype == dtype) return e.size;
  return 0;
}

float Bf16ToFloat(uint16_t bits) {
  uint32_t u = static_cast<uint32_t>(bits) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

uint16_t FloatToBf16(float value) {
  uint32_t u;
  std::memcpy(&u, &value, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((u >> 16) | 0x40);  // NaN
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<uint16_t>(u >> 16);
}

float Fp16ToFloat(uint16_t h) {
  uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  uint32_t exp = (h >> 10) & 0x1fu;
  uint32_t mant = h & 0x3ffu;
  uint32_t u;
  if (exp == 0) {
    if (mant == 0) {
      u = sign;
    } else {  // subnormal: renormalise
      int e = -1;
      do {
        ++e;
        mant <<= 1;
      } while ((mant & 0x400u) == 0);
      u = sign | ((127 - 15 - e) << 23) | ((mant & 0x3ffu) << 13);
    }
  } else if (exp == 31) {
    u = sign | 0x7f800000u | (mant << 13);
  } else {
    u = sign | ((exp + 127 - 15) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

namespace {

// The header after the 8-byte little-endian length: checked against the buffer and the limits,
// parsed as a JSON object. Sets *header_len.
nlohmann::json ParseHeader(const uint8_t* data,
                           size_t size,
                           const std::string& where,
                           uint64_t* header_len_out) {
  GTH_USER_CHECK(size >= 8) << where << ": not a safetensors file (" << size
                            << " bytes, shorter than the 8-byte header length)";
  uint64_t header_len = ReadU64(data);
  GTH_USER_CHECK(header_len <= size - 8)
      << where << ": truncated or not a safetensors file (header length " << header_len
      << " bytes, but the file has only " << size - 8 << " bytes after it)";
  GTH_USER_CHECK(header_len <= kMaxHeaderBytes)
      << where << ": header of " << header_len << " bytes exceeds the 100 MiB limit";
  GTH_USER_CHECK(header_len >= 2) << where << ": empty safetensors header";
  const char* hp = reinterpret_cast<const char*>(data + 8);
  GTH_USER_CHECK(JsonDepthOk(hp, header_len)) << where << ": header JSON nests too deeply";
  nlohmann::json header = nlohmann::json::parse(hp, hp + header_len, nullptr, false);
  GTH_USER_CHECK(!header.is_discarded()) << where << ": header is not valid JSON";
  GTH_USER_CHECK(header.is_object()) << where << ": header is not a JSON object";
  *header_len_out = header_len;
  return header;
}

// One tensor's header entry {dtype, shape, data_offsets}, checked: a known dtype, a shape whose
// byte count cannot overflow, and offsets inside the data block (data_size bytes) that hold
// exactly that many bytes.
TensorInfo ParseTensorEntry(const std::string& name,
                            const nlohmann::json& v,
                            const std::string& where,
                            uint64_t data_size) {
  const std::string tw = where + ": tensor '" + name + "'";
  GTH_USER_CHECK(v.is_object()) << tw << ": entry is not an object";
  auto dt = v.find("dtype");
  auto sh = v.find("shape");
  auto off = v.find("data_offsets");
  GTH_USER_CHECK(dt != v.end() && dt->is_string()) << tw << ": missing or bad dtype";
  GTH_USER_CHECK(sh != v.end() && sh->is_array()) << tw << ": missing or bad shape";
  GTH_USER_CHECK(off != v.end() && off->is_array() && off->size() == 2)
      << tw << ": missing or bad data_offsets";
  TensorInfo info;
  info.name = name;
  GTH_USER_CHECK(ParseDType(dt->get<std::string>(), &info.dtype))
      << tw << ": unsupported dtype " << dt->get<std::string>();
  uint64_t numel = 1;
  for (const auto& d : *sh) {
    GTH_USER_CHECK(d.is_number_unsigned()) << tw << ": shape entries must be non-negative integers";
    uint64_t n = d.get<uint64_t>();
    GTH_USER_CHECK(n == 0 || numel <= std::numeric_limits<uint64_t>::max() / 16 / n)
        << tw << ": shape too large";
    numel *= n;
    info.shape.push_back(static_cast<int64_t>(n));
  }
  GTH_USER_CHECK((*off)[0].is_number_unsigned() && (*off)[1].is_number_unsigned())
      << tw << ": data_offsets must be non-negative integers";
  info.begin = (*off)[0].get<uint64_t>();
  info.end = (*off)[1].get<uint64_t>();
  GTH_USER_CHECK(info.begin <= info.end) << tw << ": data_offsets begin > end";
  GTH_USER_CHECK(info.end <= data_size)
      << tw << ": data [" << info.begin << ", " << info.end << ") lies past the end of the data ("
      << data_size << " bytes): file truncated or corrupt";
  GTH_USER_CHECK(info.end - info.begin == numel * DTypeSize(info.dtype))
      << tw << ": " << info.end - info.begin << " bytes stored, but " << DTypeName(info.dtype)
      << " " << ShapeToString(info.shape) << " needs " << numel * DTypeSize(info.dtype);
  return info;
}

// No two non-empty tensors share bytes; checked in storage order.
void CheckNoOverlap(const std::vector<TensorInfo>& tensors, const std::string& where) {
  std::vector<const TensorInfo*> by_offset;
  for (const auto& t : tensors) by_offset.push_back(&t);
  std::sort(by_offset.begin(), by_offset.end(), [](const TensorInfo* a, const TensorInfo* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  for (size_t i = 1; i < by_offset.size(); ++i) {
    const TensorInfo* a = by_offset[i - 1];
    const TensorInfo* b = by_offset[i];
    GTH_USER_CHECK(b->begin >= a->end || a->begin == a->end || b->begin == b->end)
        << where << ": tensors '" << a->name << "' and '" << b->name << "' overlap";
  }
}

}  // namespace

SafetensorsFile SafetensorsFile::FromBuffer(const uint8_t* data,
                                            size_t size,
                                            const std::string& label) {
  SafetensorsFile file;
  file.path_ = label;
  const std::string& where = label;
  uint64_t header_len = 0;
  const nlohmann::json header = ParseHeader(data, size, where, &header_len);

  const uint64_t data_size = size - 8 - header_len;
  file.data_ = data + 8 + header_len;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& v = it.value();
    if (name == "__metadata__") {
      GTH_USER_CHECK(v.is_object()) << where << ": __metadata__ is not an object";
      for (auto m = v.begin(); m != v.end(); ++m)
        file.metadata_[m.key()] =
            m.value().is_string() ? m.value().get<std::string>() : m.value().dump();
      continue;
    }
    file.tensors_.push_back(ParseTensorEntry(name, v, where, data_size));
  }
  CheckNoOverlap(file.tensors_, where);
  std::sort(file.tensors_.begin(), file.tensors_.end(),
            [](const TensorInfo& a, const TensorInfo& b) { return a.name < b.name; });
  for (size_t i = 0; i < file.tensors_.size(); ++i) file.index_[file.tensors_[i].name] = i;
  return file;
}

SafetensorsFile SafetensorsFile::Open(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  GTH_USER_CHECK(fd >= 0) << path << ": cannot open (" << std::strerror(errno) << ")";
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    GTH_FAIL() << path << ": not a regular file";
  }
  size_t size = static_cast<size_t>(st.st_size);
  void* map = nullptr;
  if (size > 0) {
    map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
    if (map == MAP_FAILED) {
      int err = errno;
      ::close(fd);
      GTH_FAIL() << path << ": cannot map (" << std::strerror(err) << ")";
    }
  }
  ::close(fd);
  std::shared_ptr<void> mapping(map, [size](void* p) {
    if (p) ::munmap(p, size);
  });
  static const uint8_t kEmpty[1] = {0};
  SafetensorsFile file = FromBuffer(map ? static_cast<const uint8_t*>(map) : kEmpty, size, path);
  file.mapping_ = std::move(mapping);
  return file;
}

const TensorInfo& SafetensorsFile::Info(const std::string& name) const {
  auto it = index_.find(name);
  GTH_USER_CHECK(it != index_.end()) << path_ << ": no tensor named '" << name << "'";
  return tensors_[it->second];
}

const uint8_t* SafetensorsFile::RawData(const std::string& name) const {
  return data_ + Info(name).begin;
}

void ConvertToFloat(DType dtype, const uint8_t* src, int64_t n, float* dst) {
  for (int64_t i = 0; i < n; ++i) {
    switch (dtype) {
      case DType::kF32:
        std::memcpy(&dst[i], src + 4 * i, 4);
        break;
      case DType::kF64: {
        double d;
        std::memcpy(&d, src + 8 * i, 8);
        dst[i] = static_cast<float>(d);
        break;
      }
      case DType::kF16: {
        uint16_t h;
        std::memcpy(&h, src + 2 * i, 2);
        dst[i] = Fp16ToFloat(h);
        break;
      }
      case DType::kBF16: {
        uint16_t h;
        std::memcpy(&h, src + 2 * i, 2);
        dst[i] = Bf16ToFloat(h);
        break;
      }
      case DType::kI64: {
        int64_t v;
        std::memcpy(&v, src + 8 * i, 8);
        dst[i] = static_cast<float>(v);
        break;
      }
      case DType::kI32: {
        int32_t v;
        std::memcpy(&v, src + 4 * i, 4);
        dst[i] = static_cast<float>(v);
        break;
      }
      case DType::kI16: {
        int16_t v;
        std::memcpy(&v, src + 2 * i, 2);
        dst[i] = static_cast<float>(v);
        break;
      }
      case DType::kI8:
        dst[i] = static_cast<float>(static_cast<int8_t>(src[i]));
        break;
      case DType::kU8:
      case DType::kBool:
        dst[i] = static_cast<float>(src[i]);
        break;
    }
  }
}

Tensor SafetensorsFile::GetFloat(const std::string& name) const {
  const TensorInfo& info = Info(name);
  const uint8_t* src = data_ + info.begin;
  int64_t n = ShapeNumel(info.shape);
  if (info.dtype == DType::kF32 && reinterpret_cast<uintptr_t>(src) % alignof(float) == 0 &&
      mapping_) {
    return Tensor::View(const_cast<float*>(reinterpret_cast<const float*>(src)), info.shape,
                        mapping_);
  }
  Tensor out = Tensor::Empty(info.shape);
  ConvertToFloat(info.dtype, src, n, out.data());
  return out;
}

std::vector<int64_t> SafetensorsFile::GetInt64(const std::string& name) const {
  const TensorInfo& info = Info(name);
  GTH_USER_CHECK(info.dtype == DType::kI64 || info.dtype == DType::kI32)
      << path_ << ": tensor '" << name << "' is " << DTypeName(info.dtype) << ", expected I64";
  int64_t n = ShapeNumel(info.shape);
  std::vector<int64_t> out(n);
  const uint8_t* src = data_ + info.begin;
  for (int64_t i = 0; i < n; ++i) {
    if (info.dtype == DType::kI64) {
      std::memcpy(&out[i], src + 8 * i, 8);
    } else {
      int32_t v;
      std::memcpy(&v, src + 4 * i, 4);
      out[i] = v;
    }
  }
  return out;
}

void SafetensorsWriter::Add(const std::string& name, const Tensor& tensor) {
  std::vector<uint8_t> bytes(sizeof(float) * tensor.numel());
  if (!bytes.empty()) std::memcpy(bytes.data(), tensor.data(), bytes.size());
  AddRaw(name, DType::kF32, tensor.shape(), std::move(bytes));
}

void SafetensorsWriter::AddInt64(const std::string& name,
                                 const std::vector<int64_t>& values,
                                 Shape shape) {
  GTH_CHECK_EQ(ShapeNumel(shape), static_cast<int64_t>(values.size()));
  std::vector<uint8_t> bytes(8 * values.size());
  if (!bytes.empty()) std::memcpy(bytes.data(), values.data(), bytes.size());
  AddRaw(name, DType::kI64, std::move(shape), std::move(bytes));
}

void SafetensorsWriter::AddRaw(const std::string& name,
                               DType dtype,
                               Shape shape,
                               std::vector<uint8_t> bytes) {
  GTH_CHECK(name != "__metadata__" && !name.empty()) << "bad tensor name";
  GTH_CHECK_EQ(static_cast<int64_t>(bytes.size()), ShapeNumel(shape) * DTypeSize(dtype));
  entries_[name] = Entry{dtype, std::move(shape), std::move(bytes)};
}

std::vector<uint8_t> SafetensorsWriter::Serialize() const {
  nlohmann::json header = nlohmann::json::object();
  uint64_t offset = 0;
  for (const auto& [name, e] : entries_) {
    header[name] = {{"dtype", DTypeName(e.dtype)},
                    {"shape", e.shape},
                    {"data_offsets", {offset, offset + e.bytes.size()}}};
    offset += e.bytes.size();
  }
  if (!metadata_.empty()) header["__metadata__"] = metadata_;
  std::string text = header.dump();
  while ((text.size() + 8) % 8 != 0) text.push_back(' ');
  std::vector<uint8_t> out(8 + text.size() + offset);
  uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 8, text.data(), text.size());
  uint8_t* p = out.data() + 8 + text.size();
  for (const auto& [name, e] : entries_) {
    if (!e.bytes.empty()) std::memcpy(p, e.bytes.data(), e.bytes.size());
    p += e.bytes.size();
  }
  return out;
}

void SafetensorsWriter::Write(const std::string& path) const {
  std::vector<uint8_t> bytes = Serialize();
  WriteFileAtomic(path, bytes.data(), bytes.size());
}

}  // namespace gth
