#include "core/npy.h"

#include <zip.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>

#include "core/check.h"
#include "core/memory.h"

namespace gth {

namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicBytes = 6;
// NumPy writes headers of a few hundred bytes; this bounds what a forged length can ask for.
constexpr size_t kMaxHeaderBytes = 1 << 20;

struct DescrEntry {
  const char* code;  // kind and size, after the byte-order character
  DType dtype;
};
constexpr DescrEntry kDescrs[] = {
    {"f2", DType::kF16}, {"f4", DType::kF32}, {"f8", DType::kF64}, {"i1", DType::kI8}, {"i2", DType::kI16},
    {"i4", DType::kI32}, {"i8", DType::kI64}, {"u1", DType::kU8},  {"b1", DType::kBool},
};

// A cursor over the header's dict literal.
class Literal {
 public:
  Literal(const std::string& text, const std::string& label) : s_(text), label_(label) {}
  void SkipSpace() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  bool Take(char c) {
    SkipSpace();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void Expect(char c, const char* what) {
    GTH_USER_CHECK(Take(c)) << label_ << ": malformed .npy header (expected " << what << " at byte " << i_ << ")";
  }
  std::string String() {
    SkipSpace();
    GTH_USER_CHECK(i_ < s_.size() && (s_[i_] == '\'' || s_[i_] == '"'))
        << label_ << ": malformed .npy header (expected a quoted string at byte " << i_ << ")";
    const char quote = s_[i_++];
    const size_t end = s_.find(quote, i_);
    GTH_USER_CHECK(end != std::string::npos) << label_ << ": malformed .npy header (unterminated string)";
    std::string out = s_.substr(i_, end - i_);
    i_ = end + 1;
    return out;
  }
  bool Word(const char* w) {
    SkipSpace();
    const size_t n = std::strlen(w);
    if (s_.compare(i_, n, w) != 0) return false;
    i_ += n;
    return true;
  }
  int64_t Integer() {
    SkipSpace();
    size_t j = i_;
    while (j < s_.size() && s_[j] >= '0' && s_[j] <= '9') ++j;
    GTH_USER_CHECK(j > i_ && j - i_ <= 15)
        << label_ << ": malformed .npy header (expected a dimension at byte " << i_ << ")";
    const int64_t v = std::stoll(s_.substr(i_, j - i_));
    i_ = j;
    return v;
  }
  bool AtEnd() {
    SkipSpace();
    return i_ == s_.size();
  }
  char Peek() {
    SkipSpace();
    return i_ < s_.size() ? s_[i_] : '\0';
  }

 private:
  const std::string& s_;
  const std::string& label_;
  size_t i_ = 0;
};

void ParseDescr(const std::string& descr, const std::string& label, NpyHeader* h) {
  GTH_USER_CHECK(descr.size() == 3) << label << ": unsupported .npy dtype '" << descr
                                    << "' (numeric arrays only: float16/32/64, int8-64, uint8, bool)";
  GTH_USER_CHECK(descr[0] != '>') << label << ": big-endian .npy data ('" << descr
                                  << "') is not supported; save it little-endian (numpy: a.astype('<f4'))";
  GTH_USER_CHECK(descr[0] == '<' || descr[0] == '|' || descr[0] == '=')
      << label << ": unsupported .npy dtype '" << descr << "'";
  for (const DescrEntry& e : kDescrs)
    if (descr.compare(1, 2, e.code) == 0) {
      h->dtype = e.dtype;
      h->descr = descr;
      return;
    }
  GTH_FAIL() << label << ": unsupported .npy dtype '" << descr
             << "' (numeric arrays only: float16/32/64, int8-64, uint8, bool)";
}

// Sequential reads of one array's bytes (a zip member or a plain file).
class ByteStream {
 public:
  virtual ~ByteStream() = default;
  // Reads exactly n bytes or throws.
  virtual void Read(uint8_t* out, size_t n) = 0;
};

class ZipStream : public ByteStream {
 public:
  ZipStream(zip_t* zip, int64_t index, const std::string& label) : label_(label) {
    file_ = zip_fopen_index(zip, static_cast<zip_uint64_t>(index), 0);
    GTH_USER_CHECK(file_) << label_ << ": cannot read the member (" << zip_strerror(zip) << ")";
  }
  ~ZipStream() override { zip_fclose(file_); }
  void Read(uint8_t* out, size_t n) override {
    size_t done = 0;
    while (done < n) {
      const zip_int64_t got = zip_fread(file_, out + done, n - done);
      GTH_USER_CHECK(got > 0) << label_ << ": truncated or corrupt zip member ("
                              << (got < 0 ? zip_file_strerror(file_) : "ends early") << ")";
      done += static_cast<size_t>(got);
    }
  }

 private:
  zip_file_t* file_ = nullptr;
  const std::string& label_;
};

class FileStream : public ByteStream {
 public:
  explicit FileStream(const std::string& path) : path_(path), f_(std::fopen(path.c_str(), "rb")) {
    GTH_USER_CHECK(f_) << path << ": cannot open (" << std::strerror(errno) << ")";
  }
  ~FileStream() override { std::fclose(f_); }
  void Read(uint8_t* out, size_t n) override {
    GTH_USER_CHECK(std::fread(out, 1, n, f_) == n) << path_ << ": truncated .npy file";
  }

 private:
  const std::string& path_;
  FILE* f_;
};

// The fixed part before the header dict: its length (`fixed`) and the dict's length.
void Preamble(const uint8_t* data, size_t size, const std::string& label, size_t* fixed, uint64_t* header_len) {
  GTH_USER_CHECK(size >= kMagicBytes + 4 && std::memcmp(data, kMagic, kMagicBytes) == 0)
      << label << ": not a .npy array (bad magic)";
  const int major = data[6];
  if (major == 1) {
    *fixed = kMagicBytes + 4;
    *header_len = data[8] | (data[9] << 8);
  } else {
    GTH_USER_CHECK(major == 2 || major == 3) << label << ": unsupported .npy version " << major;
    GTH_USER_CHECK(size >= kMagicBytes + 6) << label << ": truncated .npy header";
    *fixed = kMagicBytes + 6;
    *header_len = data[8] | (data[9] << 8) | (uint64_t{data[10]} << 16) | (uint64_t{data[11]} << 24);
  }
  GTH_USER_CHECK(*header_len <= kMaxHeaderBytes)
      << label << ": .npy header length " << *header_len << " is implausible";
}

// The header from the start of a stream whose total size is `size`.
NpyHeader ReadHeader(ByteStream* in, uint64_t size, const std::string& label) {
  GTH_USER_CHECK(size >= kMagicBytes + 6) << label << ": not a .npy array (" << size << " bytes)";
  std::vector<uint8_t> prefix(kMagicBytes + 6);
  in->Read(prefix.data(), prefix.size());
  size_t fixed = 0;
  uint64_t header_len = 0;
  Preamble(prefix.data(), prefix.size(), label, &fixed, &header_len);
  GTH_USER_CHECK(fixed + header_len <= size)
      << label << ": .npy header length " << header_len << " does not fit the array's " << size << " bytes";
  prefix.resize(fixed + header_len);
  if (prefix.size() > kMagicBytes + 6) in->Read(prefix.data() + kMagicBytes + 6, prefix.size() - kMagicBytes - 6);
  NpyHeader h = ParseNpyHeader(prefix.data(), prefix.size(), label);
  GTH_USER_CHECK(h.data_offset + static_cast<uint64_t>(h.data_bytes) == size)
      << label << ": the array's data is " << size - h.data_offset << " bytes, but its header (" << h.descr
      << ", shape " << ShapeToString(h.shape) << ") needs " << h.data_bytes;
  return h;
}

// The array's data, converted to float32 in chunks (the raw bytes are never all in memory).
Tensor ReadData(ByteStream* in, const NpyHeader& h) {
  // Skip the header: it was parsed before (the stream starts over at the beginning).
  std::vector<uint8_t> skip(h.data_offset);
  in->Read(skip.data(), skip.size());
  Tensor out = Tensor::Empty(h.shape);
  const int item = DTypeSize(h.dtype);
  const int64_t n = out.numel();
  if (h.dtype == DType::kF32) {
    in->Read(reinterpret_cast<uint8_t*>(out.data()), static_cast<size_t>(n) * 4);
    return out;
  }
  constexpr int64_t kChunk = 1 << 18;  // elements
  std::vector<uint8_t> buf(static_cast<size_t>(std::min(n, kChunk) * item));
  for (int64_t b = 0; b < n; b += kChunk) {
    const int64_t m = std::min(kChunk, n - b);
    in->Read(buf.data(), static_cast<size_t>(m * item));
    ConvertToFloat(h.dtype, buf.data(), m, out.data() + b);
  }
  return out;
}

std::string ZipError(int code) {
  zip_error_t e;
  zip_error_init_with_code(&e, code);
  std::string s = zip_error_strerror(&e);
  zip_error_fini(&e);
  return s;
}

}  // namespace

NpyHeader ParseNpyHeader(const uint8_t* data, size_t size, const std::string& label) {
  size_t fixed = 0;
  uint64_t header_len = 0;
  Preamble(data, size, label, &fixed, &header_len);
  GTH_USER_CHECK(fixed + header_len <= size) << label << ": truncated .npy header (" << header_len << " bytes announced)";
  const std::string text(reinterpret_cast<const char*>(data + fixed), header_len);
  NpyHeader h;
  h.data_offset = fixed + header_len;
  Literal lit(text, label);
  lit.Expect('{', "'{'");
  bool have_descr = false, have_order = false, have_shape = false;
  while (!lit.Take('}')) {
    const std::string key = lit.String();
    lit.Expect(':', "':'");
    if (key == "descr") {
      GTH_USER_CHECK(lit.Peek() == '\'' || lit.Peek() == '"')
          << label << ": structured .npy dtypes are not supported (numeric arrays only)";
      ParseDescr(lit.String(), label, &h);
      have_descr = true;
    } else if (key == "fortran_order") {
      const bool fortran = lit.Word("True");
      GTH_USER_CHECK(fortran || lit.Word("False")) << label << ": malformed .npy header (fortran_order)";
      GTH_USER_CHECK(!fortran) << label
                               << ": Fortran-ordered .npy arrays are not supported (numpy: np.ascontiguousarray)";
      have_order = true;
    } else if (key == "shape") {
      lit.Expect('(', "'('");
      while (!lit.Take(')')) {
        h.shape.push_back(lit.Integer());
        GTH_USER_CHECK(h.shape.size() <= 8) << label << ": .npy array of more than 8 dimensions";
        if (!lit.Take(',')) {
          lit.Expect(')', "')'");
          break;
        }
      }
      have_shape = true;
    } else {
      GTH_FAIL() << label << ": malformed .npy header (unknown key '" << key << "')";
    }
    if (!lit.Take(',')) {
      lit.Expect('}', "'}'");
      break;
    }
  }
  GTH_USER_CHECK(lit.AtEnd()) << label << ": malformed .npy header (text after the dict)";
  GTH_USER_CHECK(have_descr && have_order && have_shape)
      << label << ": malformed .npy header (needs descr, fortran_order and shape)";
  // numel x item size without overflow: every dimension < 1e15, the product bounded as it grows.
  int64_t numel = 1;
  for (int64_t d : h.shape) {
    GTH_USER_CHECK(d == 0 || numel <= (int64_t{1} << 50) / d)
        << label << ": .npy shape " << ShapeToString(h.shape) << " is too large";
    numel *= d;
  }
  h.data_bytes = numel * DTypeSize(h.dtype);
  return h;
}

NpyArrays::NpyArrays(NpyArrays&& o) noexcept { *this = std::move(o); }

NpyArrays& NpyArrays::operator=(NpyArrays&& o) noexcept {
  std::swap(label_, o.label_);
  std::swap(zip_, o.zip_);
  std::swap(npy_path_, o.npy_path_);
  std::swap(members_, o.members_);
  return *this;
}

NpyArrays::~NpyArrays() {
  if (zip_) zip_discard(static_cast<zip_t*>(zip_));
}

NpyArrays NpyArrays::Open(const std::string& path) {
  NpyArrays a;
  a.label_ = path;
  std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  GTH_USER_CHECK(f) << path << ": cannot open (" << std::strerror(errno) << ")";
  uint8_t magic[6] = {};
  const size_t got = std::fread(magic, 1, sizeof(magic), f.get());
  if (got == sizeof(magic) && std::memcmp(magic, kMagic, kMagicBytes) == 0) {
    std::fseek(f.get(), 0, SEEK_END);
    const long size = std::ftell(f.get());
    a.npy_path_ = path;
    FileStream in(path);
    std::string name = path.substr(path.find_last_of('/') + 1);
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    a.members_[name] = Member{-1, ReadHeader(&in, static_cast<uint64_t>(size), path), ""};
    return a;
  }
  GTH_USER_CHECK(got >= 4 && magic[0] == 'P' && magic[1] == 'K')
      << path << ": neither a .npz (zip) archive nor a .npy array";
  int err = 0;
  a.zip_ = zip_open(path.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &err);
  GTH_USER_CHECK(a.zip_) << path << ": not a readable .npz archive (" << ZipError(err) << ")";
  a.Index();
  return a;
}

NpyArrays NpyArrays::FromZipBuffer(const uint8_t* data, size_t size, const std::string& label) {
  NpyArrays a;
  a.label_ = label;
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* src = zip_source_buffer_create(data, size, 0, &error);
  GTH_USER_CHECK(src) << label << ": " << zip_error_strerror(&error);
  a.zip_ = zip_open_from_source(src, ZIP_RDONLY | ZIP_CHECKCONS, &error);
  if (!a.zip_) {
    zip_source_free(src);
    const std::string why = zip_error_strerror(&error);
    zip_error_fini(&error);
    GTH_FAIL() << label << ": not a readable .npz archive (" << why << ")";
  }
  zip_error_fini(&error);
  a.Index();
  return a;
}

void NpyArrays::Index() {
  zip_t* zip = static_cast<zip_t*>(zip_);
  const zip_int64_t n = zip_get_num_entries(zip, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    zip_stat_init(&st);
    GTH_USER_CHECK(zip_stat_index(zip, static_cast<zip_uint64_t>(i), 0, &st) == 0 && (st.valid & ZIP_STAT_NAME) &&
                   (st.valid & ZIP_STAT_SIZE))
        << label_ << ": unreadable zip entry " << i << " (" << zip_strerror(zip) << ")";
    std::string name = st.name;
    if (!name.empty() && name.back() == '/') continue;  // a folder entry
    const std::string member = label_ + ":" + name;
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    GTH_USER_CHECK(!members_.count(name)) << member << ": the archive holds two arrays named '" << name << "'";
    // A member we cannot read (an object array such as the demo's pose_enc_list, another file)
    // is an error only when it is asked for.
    Member m;
    m.index = i;
    try {
      ZipStream in(zip, i, member);
      m.header = ReadHeader(&in, st.size, member);
    } catch (const Error& e) {
      m.problem = e.what();
    }
    members_[name] = m;
  }
  GTH_USER_CHECK(!members_.empty()) << label_ << ": the archive holds no array";
}

std::vector<std::string> NpyArrays::names() const {
  std::vector<std::string> out;
  for (const auto& [name, m] : members_) out.push_back(name);
  return out;
}

const NpyHeader& NpyArrays::Info(const std::string& name) const {
  const auto it = members_.find(name);
  GTH_USER_CHECK(it != members_.end()) << label_ << ": no array '" << name << "'";
  GTH_USER_CHECK(it->second.problem.empty()) << it->second.problem;
  return it->second.header;
}

Tensor NpyArrays::GetFloat(const std::string& name) const {
  const NpyHeader& h = Info(name);
  // A forged size must not become an allocation the machine cannot hold.
  const int64_t need = h.data_bytes / DTypeSize(h.dtype) * 4;
  const int64_t available = AvailableMemoryBytes();
  GTH_USER_CHECK(available <= 0 || need <= available)
      << label_ << ": array '" << name << "' (" << h.descr << ", shape " << ShapeToString(h.shape) << ") needs "
      << need / 1e9 << " GB as float32 but only " << available / 1e9 << " GB of memory is available";
  const Member& m = members_.at(name);
  if (m.index < 0) {
    FileStream in(npy_path_);
    return ReadData(&in, h);
  }
  const std::string member = label_ + ":" + name + ".npy";
  ZipStream in(static_cast<zip_t*>(zip_), m.index, member);
  return ReadData(&in, h);
}

void WriteNpyFloat32(const std::string& path, const float* data, const Shape& shape) {
  std::string dims;  // Python's tuple: "()", "(5,)", "(2, 3)"
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Padded with spaces and a newline so that the data starts on a 64-byte boundary.
  const size_t unpadded = kMagicBytes + 4 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';
  GTH_CHECK_LE(header.size(), 0xffffu);
  const uint8_t preamble[4] = {1, 0, static_cast<uint8_t>(header.size() & 0xff),
                               static_cast<uint8_t>(header.size() >> 8)};
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(kMagic, kMagicBytes);
  out.write(reinterpret_cast<const char*>(preamble), sizeof(preamble));
  out << header;
  out.write(reinterpret_cast<const char*>(data),
            static_cast<std::streamsize>(ShapeNumel(shape) * sizeof(float)));
  out.close();
  GTH_USER_CHECK(out) << path << ": write failed";
}

}  // namespace gth
