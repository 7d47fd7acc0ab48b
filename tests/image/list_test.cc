#include "image/list.h"

#include <gtest/gtest.h>

#include <map>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/check.h"
#include "core/fs.h"

namespace gth::image {
namespace {

namespace fs = std::filesystem;

TEST(NaturalLess, NumbersCompareByValue) {
  EXPECT_TRUE(NaturalLess("img2", "img10"));
  EXPECT_FALSE(NaturalLess("img10", "img2"));
  EXPECT_TRUE(NaturalLess("img9.jpg", "img10.jpg"));
  EXPECT_TRUE(NaturalLess("frame_1_3", "frame_1_20"));
  EXPECT_TRUE(NaturalLess("a", "a1"));
  EXPECT_TRUE(NaturalLess("x99", "x123456789012345678901234567890"));  // beyond 64 bits
  EXPECT_TRUE(NaturalLess("10", "a"));  // digits before letters, as in ASCII
}

TEST(NaturalLess, CaseIsFoldedAndTiesAreBrokenByBytes) {
  EXPECT_TRUE(NaturalLess("A2", "b1"));      // a < b whatever the case
  EXPECT_TRUE(NaturalLess("Img1", "img1"));  // equal when folded: byte order ('I' < 'i')
  EXPECT_FALSE(NaturalLess("img1", "Img1"));
  EXPECT_TRUE(NaturalLess("img01", "img1"));  // equal value: byte order ('0' < '1')
  EXPECT_TRUE(NaturalLess("img001", "img01"));
  EXPECT_FALSE(NaturalLess("img1", "img1"));   // irreflexive
  EXPECT_TRUE(NaturalLess("img1", "img01a"));  // value ties, then the rest decides
}

TEST(NaturalLess, IsAStrictTotalOrderOnShuffledNames) {
  const std::vector<std::string> sorted = {
      "0.jpg",   "00.jpg", "1.jpg",   "01a.jpg",  "2.jpg",    "10.jpg",    "A.jpg",
      "a.jpg",   "a0.jpg", "a01.jpg", "a1.jpg",   "a1.png",   "a1b.jpg",   "a2.jpg",
      "a10.jpg", "B1.jpg", "b1.jpg",  "img2.jpg", "IMG3.jpg", "img10.jpg", "z.jpg"};
  // Hand-checked order; every shuffle must sort back to it.
  std::mt19937 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::string> v = sorted;
    std::shuffle(v.begin(), v.end(), rng);
    std::sort(v.begin(), v.end(), NaturalLess);
    ASSERT_EQ(v, sorted);
  }
}

TEST(HasImageExtension, AnyCaseOfTheListedExtensions) {
  for (const char* yes :
       {"a.jpg", "a.JPG", "b.jpeg", "c.PnG", "d.tif", "e.TIFF", "f.bmp", "x.y.jpg"}) {
    EXPECT_TRUE(HasImageExtension(yes)) << yes;
  }
  for (const char* no : {"a.txt", "jpg", "a.jpg.txt", "a.", "a.webp", "a.jpgx", ".jpg"}) {
    EXPECT_FALSE(HasImageExtension(no)) << no;
  }
}

void Touch(const fs::path& p) { std::ofstream(p) << "x"; }

TEST(ListImages, ListsImageFilesInNaturalOrder) {
  TempDirectory dir;
  for (const char* name : {"img10.jpg", "img2.JPG", "img1.png", "IMG3.jpeg", "scan.TIFF", "b.bmp",
                           "a.tif", ".hidden.jpg", "notes.txt", "noext", "img4.jpg~"}) {
    Touch(dir.path() / name);
  }
  fs::create_directory(dir.path() / "folder.jpg");  // not a file
  fs::create_symlink(dir.path() / "img1.png", dir.path() / "link5.png");
  const std::string folder = dir.path().string();
  const std::vector<std::string> got = ListImages(folder);
  const std::vector<std::string> names = {"a.tif",     "b.bmp",     "img1.png",  "img2.JPG",
                                          "IMG3.jpeg", "img10.jpg", "link5.png", "scan.TIFF"};
  ASSERT_EQ(got.size(), names.size());
  for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(got[i], folder + "/" + names[i]);
  // A trailing slash does not double.
  EXPECT_EQ(ListImages(folder + "/").front(), folder + "/a.tif");
}

TEST(ListImages, SaysWhyEveryOtherEntryIsNotTaken) {
  TempDirectory dir;
  Touch(dir.path() / "a.png");
  Touch(dir.path() / "notes.txt");
  Touch(dir.path() / ".hidden.png");
  fs::create_directory(dir.path() / "masks");
  fs::create_symlink("gone.png", dir.path() / "dangling.png");
  fs::create_symlink("loop2.jpg", dir.path() / "loop1.jpg");
  fs::create_symlink("loop1.jpg", dir.path() / "loop2.jpg");
  std::vector<SkippedFile> skipped;
  const std::vector<std::string> got = ListImages(dir.path().string(), &skipped);
  ASSERT_EQ(got.size(), 1u);
  std::map<std::string, std::pair<std::string, bool>> why;
  for (const SkippedFile& f : skipped) why[f.name] = {f.reason, f.suspicious};
  ASSERT_EQ(why.size(), 5u);  // hidden names are ignored silently
  EXPECT_EQ(why["dangling.png"].first, "broken symbolic link (its target does not exist)");
  EXPECT_TRUE(why["dangling.png"].second);
  EXPECT_EQ(why["loop1.jpg"].first, "symbolic link loop");
  EXPECT_EQ(why["loop2.jpg"].first, "symbolic link loop");
  EXPECT_NE(why["notes.txt"].first.find("not an image file name"), std::string::npos);
  EXPECT_FALSE(why["notes.txt"].second);
  EXPECT_NE(why["masks"].first.find("a folder"), std::string::npos);
}

void ExpectError(const std::string& folder, const std::string& problem) {
  try {
    ListImages(folder);
    ADD_FAILURE() << "no error for " << folder;
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(folder + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(problem), std::string::npos) << what;
  }
}

TEST(ListImages, ClearErrors) {
  TempDirectory dir;
  ExpectError((dir.path() / "missing").string(), "does not exist");
  Touch(dir.path() / "file.jpg");
  ExpectError((dir.path() / "file.jpg").string(), "not a folder");
  fs::create_directory(dir.path() / "empty");
  ExpectError((dir.path() / "empty").string(), "no image files");
  fs::create_directory(dir.path() / "other");
  Touch(dir.path() / "other" / "readme.txt");
  Touch(dir.path() / "other" / ".secret.png");
  ExpectError((dir.path() / "other").string(), "no image files");
}

}  // namespace
}  // namespace gth::image
