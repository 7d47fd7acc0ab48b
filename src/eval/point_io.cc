#include "eval/point_io.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "colmap_plugin/reconstruction_io.h"
#include "core/check.h"
#include "eval/model_eval.h"

namespace gth::eval {

namespace {

enum class PlyFormat { kAscii, kBinaryLe, kBinaryBe };

int TypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double Decode(const unsigned char* p, const std::string& t, bool swap) {
  unsigned char b[8];
  const int n = TypeSize(t);
  for (int i = 0; i < n; ++i) b[i] = swap ? p[n - 1 - i] : p[i];
  auto get = [&](auto v) {
    std::memcpy(&v, b, sizeof(v));
    return static_cast<double>(v);
  };
  if (t == "char" || t == "int8") return get(int8_t{});
  if (t == "uchar" || t == "uint8") return get(uint8_t{});
  if (t == "short" || t == "int16") return get(int16_t{});
  if (t == "ushort" || t == "uint16") return get(uint16_t{});
  if (t == "int" || t == "int32") return get(int32_t{});
  if (t == "uint" || t == "uint32") return get(uint32_t{});
  if (t == "float" || t == "float32") return get(float{});
  return get(double{});
}

struct Property {
  std::string type, name;
  bool is_list = false;
};
struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
};

bool HostIsLittleEndian() {
  const uint16_t one = 1;
  unsigned char c;
  std::memcpy(&c, &one, 1);
  return c == 1;
}

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<Element> elements;
};

// The header after the 'ply' magic, through end_header: the format and the elements with their
// properties.
PlyHeader ReadPlyHeader(std::istream& in, const std::string& path) {
  PlyHeader header;
  bool have_format = false;
  std::string line;
  int line_no = 1;
  while (true) {
    GTH_USER_CHECK(std::getline(in, line)) << path << ": header has no end_header";
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ss(line);
    std::string word;
    ss >> word;
    if (word == "end_header") break;
    if (word == "comment" || word == "obj_info" || word.empty()) continue;
    if (word == "format") {
      std::string f;
      ss >> f;
      if (f == "ascii")
        header.format = PlyFormat::kAscii;
      else if (f == "binary_little_endian")
        header.format = PlyFormat::kBinaryLe;
      else if (f == "binary_big_endian")
        header.format = PlyFormat::kBinaryBe;
      else
        GTH_FAIL() << path << ":" << line_no << ": unknown PLY format '" << f << "'";
      have_format = true;
    } else if (word == "element") {
      Element e;
      GTH_USER_CHECK(ss >> e.name >> e.count) << path << ":" << line_no << ": bad element line";
      header.elements.push_back(e);
    } else if (word == "property") {
      GTH_USER_CHECK(!header.elements.empty())
          << path << ":" << line_no << ": property before element";
      Property p;
      std::string type;
      ss >> type;
      if (type == "list") {
        std::string count_type, item_type;
        ss >> count_type >> item_type >> p.name;
        p.is_list = true;
        p.type = item_type;
      } else {
        p.type = type;
        ss >> p.name;
        GTH_USER_CHECK(TypeSize(type) > 0)
            << path << ":" << line_no << ": unknown property type '" << type << "'";
      }
      header.elements.back().props.push_back(p);
    } else {
      GTH_FAIL() << path << ":" << line_no << ": unexpected header line '" << line << "'";
    }
  }
  GTH_USER_CHECK(have_format) << path << ": header has no format line";
  return header;
}

// The indices of the vertex element's x, y and z properties.
struct XyzIndices {
  int ix = -1, iy = -1, iz = -1;
};

XyzIndices FindXyz(const Element& vertex, const std::string& path) {
  XyzIndices xyz;
  for (size_t k = 0; k < vertex.props.size(); ++k) {
    GTH_USER_CHECK(!vertex.props[k].is_list) << path << ": list property in vertex element";
    if (vertex.props[k].name == "x") xyz.ix = static_cast<int>(k);
    if (vertex.props[k].name == "y") xyz.iy = static_cast<int>(k);
    if (vertex.props[k].name == "z") xyz.iz = static_cast<int>(k);
  }
  GTH_USER_CHECK(xyz.ix >= 0 && xyz.iy >= 0 && xyz.iz >= 0)
      << path << ": vertex element lacks x, y or z";
  return xyz;
}

// Skips the rows of the elements [begin, end), which must have no list properties.
void SkipElements(std::istream& in,
                  const std::string& path,
                  PlyFormat format,
                  std::vector<Element>::const_iterator begin,
                  std::vector<Element>::const_iterator end) {
  std::string line;
  for (auto it = begin; it != end; ++it) {
    for (const Property& p : it->props) {
      GTH_USER_CHECK(!p.is_list) << path << ": cannot skip list property of element '" << it->name
                                 << "' before the vertices";
    }
    for (uint64_t i = 0; i < it->count; ++i) {
      if (format == PlyFormat::kAscii) {
        GTH_USER_CHECK(std::getline(in, line))
            << path << ": truncated element '" << it->name << "'";
      } else {
        size_t row = 0;
        for (const Property& p : it->props) row += TypeSize(p.type);
        in.ignore(static_cast<std::streamsize>(row));
        GTH_USER_CHECK(in) << path << ": truncated element '" << it->name << "'";
      }
    }
  }
}

// The vertices' (x, y, z), one text line each, numbers in the C locale.
void ReadAsciiVertices(std::istream& in,
                       const std::string& path,
                       const Element& vertex,
                       const XyzIndices& xyz,
                       std::vector<Eigen::Vector3d>* points) {
  std::string line;
  for (uint64_t i = 0; i < vertex.count; ++i) {
    GTH_USER_CHECK(std::getline(in, line))
        << path << ": truncated: " << i << " of " << vertex.count << " vertices";
    std::istringstream ss(line);
    ss.imbue(std::locale::classic());
    std::vector<double> v(vertex.props.size());
    for (double& x : v) {
      GTH_USER_CHECK(ss >> x) << path << ": vertex " << i << ": malformed number";
    }
    points->emplace_back(v[xyz.ix], v[xyz.iy], v[xyz.iz]);
  }
}

// The vertices' (x, y, z) from fixed-size binary rows, byte-swapped where the file's byte order
// is not the host's.
void ReadBinaryVertices(std::istream& in,
                        const std::string& path,
                        PlyFormat format,
                        const Element& vertex,
                        const XyzIndices& xyz,
                        std::vector<Eigen::Vector3d>* points) {
  const bool swap = (format == PlyFormat::kBinaryLe) != HostIsLittleEndian();
  std::vector<size_t> offset(vertex.props.size());
  size_t row = 0;
  for (size_t k = 0; k < vertex.props.size(); ++k) {
    offset[k] = row;
    row += TypeSize(vertex.props[k].type);
  }
  std::vector<unsigned char> buf(row);
  for (uint64_t i = 0; i < vertex.count; ++i) {
    in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(row));
    GTH_USER_CHECK(in) << path << ": truncated: " << i << " of " << vertex.count << " vertices";
    points->emplace_back(Decode(&buf[offset[xyz.ix]], vertex.props[xyz.ix].type, swap),
                         Decode(&buf[offset[xyz.iy]], vertex.props[xyz.iy].type, swap),
                         Decode(&buf[offset[xyz.iz]], vertex.props[xyz.iz].type, swap));
  }
}

}  // namespace

std::vector<Eigen::Vector3d> ReadPlyPoints(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  GTH_USER_CHECK(in) << path << ": cannot open";
  std::string line;
  GTH_USER_CHECK(std::getline(in, line) && (line == "ply" || line == "ply\r"))
      << path << ": not a PLY file (no 'ply' magic)";
  const PlyHeader header = ReadPlyHeader(in, path);

  const auto vertex_it = std::find_if(header.elements.begin(), header.elements.end(),
                                      [](const Element& e) { return e.name == "vertex"; });
  GTH_USER_CHECK(vertex_it != header.elements.end()) << path << ": no vertex element";
  const Element& vertex = *vertex_it;
  const XyzIndices xyz = FindXyz(vertex, path);

  // Skip elements before the vertices.
  SkipElements(in, path, header.format, header.elements.begin(), vertex_it);

  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(std::min<uint64_t>(vertex.count, 1 << 24)));
  if (header.format == PlyFormat::kAscii) {
    ReadAsciiVertices(in, path, vertex, xyz, &points);
  } else {
    ReadBinaryVertices(in, path, header.format, vertex, xyz, &points);
  }
  return points;
}

std::vector<Eigen::Vector3d> ReadPointCloud(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return PointsFromReconstruction(colmap::ReadReconstruction(path));
  }
  return ReadPlyPoints(path);
}

}  // namespace gth::eval
