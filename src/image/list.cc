#include "image/list.h"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "core/check.h"

namespace fs = std::filesystem;

namespace gth::image {
namespace {

char Fold(char c) { return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c; }
bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// -1, 0, 1 under the natural order without the tie-break.
int NaturalCompare(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (IsDigit(a[i]) && IsDigit(b[j])) {
      // Compare digit runs by value: skip leading zeros, then longer is larger, then digits.
      size_t ie = i, je = j;
      while (ie < a.size() && IsDigit(a[ie])) ++ie;
      while (je < b.size() && IsDigit(b[je])) ++je;
      size_t is = i, js = j;
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js ? -1 : 1;
      for (; is < ie; ++is, ++js) {
        if (a[is] != b[js]) return a[is] < b[js] ? -1 : 1;
      }
      i = ie;
      j = je;
      continue;
    }
    const unsigned char ca = static_cast<unsigned char>(Fold(a[i]));
    const unsigned char cb = static_cast<unsigned char>(Fold(b[j]));
    if (ca != cb) return ca < cb ? -1 : 1;
    ++i;
    ++j;
  }
  if (i < a.size()) return 1;  // b is a prefix of a
  if (j < b.size()) return -1;
  return 0;
}

}  // namespace

bool HasImageExtension(const std::string& file_name) {
  const size_t dot = file_name.rfind('.');
  if (dot == std::string::npos || dot == 0) return false;
  std::string ext = file_name.substr(dot + 1);
  for (char& c : ext) c = Fold(c);
  static const char* const kExtensions[] = {"jpg", "jpeg", "png", "tif", "tiff", "bmp"};
  return std::any_of(std::begin(kExtensions), std::end(kExtensions),
                     [&](const char* e) { return ext == e; });
}

bool NaturalLess(const std::string& a, const std::string& b) {
  const int c = NaturalCompare(a, b);
  return c != 0 ? c < 0 : a < b;
}

namespace {

// Why an entry with an image extension is not a readable image file, or "" when it is one.
SkippedFile Classify(const fs::directory_entry& entry, const std::string& name) {
  std::error_code ec;
  const fs::file_status link = entry.symlink_status(ec);
  const bool is_link = !ec && fs::is_symlink(link);
  const fs::file_status target = entry.status(ec);
  if (ec) {
    if (ec == std::errc::too_many_symbolic_link_levels) return {name, "symbolic link loop", true};
    if (is_link && ec == std::errc::no_such_file_or_directory)
      return {name, "broken symbolic link (its target does not exist)", true};
    return {name, "cannot be inspected (" + ec.message() + ")", true};
  }
  if (is_link && !fs::exists(target)) return {name, "broken symbolic link (its target does not exist)", true};
  if (fs::is_directory(target)) return {name, "a folder (the image folder is not searched recursively)", false};
  if (!fs::is_regular_file(target)) return {name, "not a regular file (device, pipe or socket)", true};
  return {"", "", false};
}

}  // namespace

std::vector<std::string> ListImages(const std::string& folder, std::vector<SkippedFile>* skipped) {
  std::error_code ec;
  const fs::file_status st = fs::status(folder, ec);
  GTH_USER_CHECK(!ec || ec == std::errc::no_such_file_or_directory)
      << folder << ": cannot access image folder (" << ec.message() << ")";
  GTH_USER_CHECK(fs::exists(st)) << folder << ": image folder does not exist";
  GTH_USER_CHECK(fs::is_directory(st)) << folder << ": not a folder (expected a folder of images)";

  std::vector<std::string> names;
  fs::directory_iterator it(folder, ec);
  GTH_USER_CHECK(!ec) << folder << ": cannot read image folder (" << ec.message() << ")";
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    GTH_USER_CHECK(!ec) << folder << ": cannot read image folder (" << ec.message() << ")";
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    SkippedFile why = Classify(*it, name);  // follows links
    if (why.name.empty() && !HasImageExtension(name))
      why = {name, "not an image file name (taken: .jpg .jpeg .png .tif .tiff .bmp)", false};
    if (why.name.empty())
      names.push_back(name);
    else if (skipped)
      skipped->push_back(std::move(why));
  }
  GTH_USER_CHECK(!ec) << folder << ": cannot read image folder (" << ec.message() << ")";
  GTH_USER_CHECK(!names.empty()) << folder
                                 << ": no image files (looked for .jpg .jpeg .png .tif .tiff .bmp)";
  std::sort(names.begin(), names.end(), NaturalLess);
  if (skipped)
    std::sort(skipped->begin(), skipped->end(),
              [](const SkippedFile& a, const SkippedFile& b) { return NaturalLess(a.name, b.name); });
  std::vector<std::string> paths;
  paths.reserve(names.size());
  const std::string prefix = (!folder.empty() && folder.back() == '/') ? folder : folder + "/";
  for (const std::string& n : names) paths.push_back(prefix + n);
  return paths;
}

}  // namespace gth::image
