// Finding the input images of a run: the image files of one folder, in natural order.
#pragma once

#include <string>
#include <vector>

namespace gth::image {

// Whether a file name has an image extension we list: jpg, jpeg, png, tif, tiff, bmp (any case).
bool HasImageExtension(const std::string& file_name);

// Natural ("human") order of file names: runs of digits compare by numeric value (img2 < img10),
// everything else byte-wise with ASCII letters case-folded (Img1 and img1 are neighbours). Names
// equal under that rule (img01 / img1, IMG1 / img1) are ordered by plain byte comparison, so the
// order is total and deterministic.
bool NaturalLess(const std::string& a, const std::string& b);

// An entry of the folder that is not taken as an image, and why.
struct SkippedFile {
  std::string name;
  std::string reason;  // e.g. "broken symbolic link (its target does not exist)"
  bool suspicious;     // a link or special file that looks meant as an image (worth a warning)
};

// Full paths (folder + "/" + name) of the regular files (or links to them) in `folder` with an
// image extension, sorted with NaturalLess on the file name. Not recursive; names starting with
// '.' are ignored. Every other entry not taken (other extensions, folders, broken links, link
// loops, special files) is appended to *skipped with the reason, when given. Throws gth::Error
// naming the folder when it does not exist, is not a folder, cannot be read, or holds no image.
std::vector<std::string> ListImages(const std::string& folder, std::vector<SkippedFile>* skipped = nullptr);

}  // namespace gth::image
