// Reading and writing COLMAP sparse models (cameras, images, points3D) in COLMAP's binary
// (.bin) and text (.txt) formats, as COLMAP 3.8 reads and writes them; and points.ply.
//
// Binary layout, all little-endian (decoded byte by byte, so the host's byte order does not
// matter); ref: https://colmap.github.io/format.html, checked against `colmap model_converter`:
//   cameras.bin:  u64 count, then per camera: u32 camera_id, i32 model_id, u64 width,
//                 u64 height, f64 params[NumParams(model)]
//   images.bin:   u64 count, then per image: u32 image_id, f64 qw qx qy qz, f64 tx ty tz,
//                 u32 camera_id, name bytes + '\0', u64 num_points2D,
//                 then per point2D: f64 x, f64 y, u64 point3D_id (2^64-1 = none)
//   points3D.bin: u64 count, then per point: u64 point3D_id, f64 x y z, u8 r g b, f64 error,
//                 u64 track_length, then per element: u32 image_id, u32 point2D_idx
// Text layout: '#' comment lines, one line per camera / point, two lines per image (the second,
// POINTS2D as "x y point3D_id" triples with -1 for none, may be empty). Image names cannot
// contain whitespace in the text format (COLMAP 3.8 cuts a name at its first space).
//
// Readers accept exactly these layouts: any truncation, trailing bytes, unknown camera model,
// wrong parameter count, duplicate id, count that does not fit in the remaining bytes, malformed
// number or field count throws gth::Error with one line naming the file (its path, or the
// `label` given to a stream overload), for text files the line number, and the problem. They
// never allocate more than a small multiple of the input's size. The per-file readers check
// one file; ReadReconstruction also runs ValidateReconstruction across the three files.
// Quaternions and all other values are kept exactly as stored (no normalisation).
//
// Writers emit entities sorted by id. Text output uses the classic locale and 17 significant
// digits (so doubles round-trip exactly) under COLMAP's header comments. Path overloads write
// through a temporary file and a rename (gth::WriteFileAtomic). Writers throw gth::Error for a
// model the format cannot represent (wrong parameter count, unknown model, names with NUL bytes,
// or for text, names with whitespace); WriteReconstruction validates the whole model first.
#pragma once

#include <iosfwd>
#include <map>
#include <optional>
#include <string>

#include "colmap_plugin/reconstruction.h"

namespace gth::colmap {

enum class Format { kBinary, kText };

// --- cameras
std::map<camera_t, Camera> ReadCamerasBinary(std::istream& in,
                                             const std::string& label = "<stream>");
std::map<camera_t, Camera> ReadCamerasBinary(const std::string& path);
std::map<camera_t, Camera> ReadCamerasText(std::istream& in,
                                           const std::string& label = "<stream>");
std::map<camera_t, Camera> ReadCamerasText(const std::string& path);
void WriteCamerasBinary(std::ostream& out, const std::map<camera_t, Camera>& cameras);
void WriteCamerasBinary(const std::string& path, const std::map<camera_t, Camera>& cameras);
void WriteCamerasText(std::ostream& out, const std::map<camera_t, Camera>& cameras);
void WriteCamerasText(const std::string& path, const std::map<camera_t, Camera>& cameras);

// --- images (the registered images; COLMAP 3.8 files hold only those)
// Whether images.txt can hold this image name: not empty, no whitespace, no NUL byte (COLMAP
// splits the line at spaces).
bool TextFormatAcceptsName(const std::string& name);
std::map<image_t, Image> ReadImagesBinary(std::istream& in, const std::string& label = "<stream>");
std::map<image_t, Image> ReadImagesBinary(const std::string& path);
std::map<image_t, Image> ReadImagesText(std::istream& in, const std::string& label = "<stream>");
std::map<image_t, Image> ReadImagesText(const std::string& path);
void WriteImagesBinary(std::ostream& out, const std::map<image_t, Image>& images);
void WriteImagesBinary(const std::string& path, const std::map<image_t, Image>& images);
void WriteImagesText(std::ostream& out, const std::map<image_t, Image>& images);
void WriteImagesText(const std::string& path, const std::map<image_t, Image>& images);

// --- points3D
std::map<point3D_t, Point3D> ReadPoints3DBinary(std::istream& in,
                                                const std::string& label = "<stream>");
std::map<point3D_t, Point3D> ReadPoints3DBinary(const std::string& path);
std::map<point3D_t, Point3D> ReadPoints3DText(std::istream& in,
                                              const std::string& label = "<stream>");
std::map<point3D_t, Point3D> ReadPoints3DText(const std::string& path);
void WritePoints3DBinary(std::ostream& out, const std::map<point3D_t, Point3D>& points3D);
void WritePoints3DBinary(const std::string& path, const std::map<point3D_t, Point3D>& points3D);
void WritePoints3DText(std::ostream& out, const std::map<point3D_t, Point3D>& points3D);
void WritePoints3DText(const std::string& path, const std::map<point3D_t, Point3D>& points3D);

// --- whole models in a folder
// The format of the model in `dir`: binary when cameras.bin, images.bin and points3D.bin all
// exist (COLMAP's own preference), else text when the three .txt files exist, else nullopt.
std::optional<Format> DetectModelFormat(const std::string& dir);
// Reads the model in `dir` (format detected as above) and validates it; throws gth::Error naming
// the folder or the offending file.
Reconstruction ReadReconstruction(const std::string& dir);
// The cameras and images of the model in `dir` (cameras.bin and images.bin, else cameras.txt and
// images.txt; points3D is neither needed nor read, and the images' points2D are dropped): what a
// model says of each image's camera and pose. gth::Error naming the file when an image names a
// camera the model does not hold.
Reconstruction ReadCamerasAndImages(const std::string& dir);
// Validates and serialises `rec`, creates `dir` if needed, then writes the three files of
// `format` into it, each atomically. Files of the other format already in `dir` are left alone
// (a warning is logged when .bin files would shadow the .txt written now).
void WriteReconstruction(const std::string& dir, const Reconstruction& rec, Format format);

// File names inside a model folder.
std::string CamerasFileName(Format format);   // "cameras.bin" / "cameras.txt"
std::string ImagesFileName(Format format);    // "images.bin" / "images.txt"
std::string Points3DFileName(Format format);  // "points3D.bin" / "points3D.txt"

// --- points.ply: binary little-endian PLY, one vertex per point3D (in id order) with
// x, y, z (float32 or float64) and red, green, blue (uchar). Written atomically.
enum class PlyCoordinates { kFloat, kDouble };
void WritePly(const std::string& path, const Reconstruction& rec,
              PlyCoordinates coordinates = PlyCoordinates::kFloat);

}  // namespace gth::colmap
