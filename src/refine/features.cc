#include "refine/features.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>
#include <vector>

#include "core/check.h"
#include "core/log.h"
#include "core/parallel.h"
#include "image/image.h"

namespace gth::refine {

namespace fs = std::filesystem;

std::string ImagePath(const std::string& image_dir, const colmap::Image& image) {
  return (fs::path(image_dir) / image.name).string();
}

void CheckImagesExist(const std::string& image_dir, const colmap::Reconstruction& rec) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_directory(image_dir, ec)) << image_dir << ": image folder not found";
  for (const auto& [image_id, image] : rec.images) {
    const std::string path = ImagePath(image_dir, image);
    GTH_USER_CHECK(fs::is_regular_file(path, ec))
        << path << ": image file not found (image " << image_id << " '" << image.name
        << "' of the model)";
  }
}

namespace {

// Shrinks `gray` with area averaging so that its longer side is at most max_image_size; returns
// the file pixels per detection pixel (1 where it is small enough).
double DownscaleForDetection(int max_image_size, cv::Mat* gray) {
  const int width = gray->cols;
  double detect_scale = 1;
  const int longer = std::max(gray->cols, gray->rows);
  if (longer > max_image_size) {
    detect_scale = static_cast<double>(longer) / max_image_size;
    cv::Mat resized;
    cv::resize(*gray, resized,
               cv::Size(std::max(1, static_cast<int>(std::lround(gray->cols / detect_scale))),
                        std::max(1, static_cast<int>(std::lround(gray->rows / detect_scale)))),
               0, 0, cv::INTER_AREA);
    *gray = resized;
    detect_scale = static_cast<double>(width) / gray->cols;
  }
  return detect_scale;
}

// SIFT keypoints and descriptors of `gray`, in a reproducible order and at most
// options.max_num_features of them.
void DetectSift(const SiftOptions& options,
                const cv::Mat& gray,
                std::vector<cv::KeyPoint>* keypoints_out,
                cv::Mat* descriptors_out) {
  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(options.max_num_features, options.num_octave_layers,
                       options.contrast_threshold, options.edge_threshold, options.sigma);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  sift->detectAndCompute(gray, cv::noArray(), keypoints, descriptors);
  // cv::SIFT detects in parallel and its output order depends on thread timing. Put keypoints in
  // a canonical order (position, then scale, orientation, response) so that everything
  // downstream (kd-trees, ties in the ratio test) is reproducible; then enforce the feature cap
  // exactly (cv::SIFT keeps ties at the nfeatures cut), strongest first, ties by that order.
  std::vector<int> order(keypoints.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  auto key = [&](int i) {
    const cv::KeyPoint& k = keypoints[i];
    return std::make_tuple(k.pt.y, k.pt.x, k.size, k.angle, -k.response, k.octave);
  };
  std::sort(order.begin(), order.end(), [&](int a, int b) { return key(a) < key(b); });
  if (static_cast<int>(order.size()) > options.max_num_features) {
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
    order.resize(options.max_num_features);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return key(a) < key(b); });
  }
  std::vector<cv::KeyPoint> kept;
  cv::Mat kept_desc(static_cast<int>(order.size()), descriptors.cols, descriptors.type());
  for (size_t i = 0; i < order.size(); ++i) {
    kept.push_back(keypoints[order[i]]);
    descriptors.row(order[i]).copyTo(kept_desc.row(static_cast<int>(i)));
  }
  *keypoints_out = std::move(kept);
  *descriptors_out = kept_desc;
}

// One 128-float descriptor normalised: RootSIFT (L1, then square roots) or L2.
void NormalizeDescriptor(const float* src, bool root_sift, float* dst) {
  if (root_sift) {
    double l1 = 0;
    for (int c = 0; c < 128; ++c) l1 += std::abs(src[c]);
    const double inv = l1 > 0 ? 1.0 / l1 : 0;
    for (int c = 0; c < 128; ++c) dst[c] = static_cast<float>(std::sqrt(std::abs(src[c]) * inv));
  } else {
    double l2 = 0;
    for (int c = 0; c < 128; ++c) l2 += static_cast<double>(src[c]) * src[c];
    const double inv = l2 > 0 ? 1.0 / std::sqrt(l2) : 0;
    for (int c = 0; c < 128; ++c) dst[c] = static_cast<float>(src[c] * inv);
  }
}

}  // namespace

ImageFeatures ExtractImageFeatures(const SiftOptions& options,
                                   const std::string& path,
                                   int camera_width,
                                   int camera_height) {
  std::error_code ec;
  GTH_USER_CHECK(fs::is_regular_file(path, ec)) << path << ": image file not found";
  // The project's one decoder (format guard, corrupt-JPEG check); pixels as stored, as COLMAP
  // reads them, and alpha dropped, as COLMAP's feature extractor does.
  image::RgbImage rgb =
      image::LoadImage(path, image::LoadOptions{false, image::AlphaMode::kDiscard}).rgb;
  const cv::Mat color(rgb.height, rgb.width, CV_8UC3, rgb.data.data());
  cv::Mat gray;
  cv::cvtColor(color, gray, cv::COLOR_RGB2GRAY);

  ImageFeatures features;
  features.image_width = gray.cols;
  features.image_height = gray.rows;
  // The camera may describe a resized copy of the file; only a uniform scale is accepted.
  const double scale_x = static_cast<double>(camera_width) / gray.cols;
  const double scale_y = static_cast<double>(camera_height) / gray.rows;
  GTH_USER_CHECK(std::abs(scale_x / scale_y - 1) < 0.01)
      << path << ": image is " << gray.cols << "x" << gray.rows << " but its camera is "
      << camera_width << "x" << camera_height << " (not a uniform scaling)";

  const double detect_scale = DownscaleForDetection(options.max_image_size, &gray);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  DetectSift(options, gray, &keypoints, &descriptors);

  const int n = static_cast<int>(keypoints.size());
  features.keypoints.resize(n);
  features.colors.resize(n);
  features.descriptors.resize(n, 128);
  if (n == 0) return features;
  GTH_CHECK(descriptors.cols == 128 && descriptors.type() == CV_32F)
      << "unexpected SIFT descriptor layout";
  for (int i = 0; i < n; ++i) {
    // OpenCV puts pixel centres on integers, COLMAP the top-left corner at 0: +0.5. And cv::SIFT
    // (4.6) reports positions 0.25 px too large: it upsamples the image 2x (firstOctave = -1),
    // where pixel c lies at c / 2 - 0.25 of the input, but divides by 2 only (measured on
    // Gaussian blobs at known sub-pixel positions: mean offset +0.249, +0.250). So +0.25 in all.
    const double x_file = (keypoints[i].pt.x + 0.25) * detect_scale;
    const double y_file = (keypoints[i].pt.y + 0.25) * detect_scale;
    features.keypoints[i] = Eigen::Vector2d(x_file * scale_x, y_file * scale_y);
    const int cx = std::clamp(static_cast<int>(x_file), 0, color.cols - 1);
    const int cy = std::clamp(static_cast<int>(y_file), 0, color.rows - 1);
    const cv::Vec3b bgr = color.at<cv::Vec3b>(cy, cx);
    features.colors[i] = Eigen::Matrix<uint8_t, 3, 1>(bgr[2], bgr[1], bgr[0]);
    NormalizeDescriptor(descriptors.ptr<float>(i), options.root_sift,
                        features.descriptors.row(i).data());
  }
  return features;
}

FeatureMap ExtractFeatures(const SiftOptions& options,
                           const std::string& image_dir,
                           const colmap::Reconstruction& rec) {
  options.Check();
  CheckImagesExist(image_dir, rec);
  std::vector<const colmap::Image*> images;
  for (const auto& [image_id, image] : rec.images) images.push_back(&image);
  std::vector<ImageFeatures> results(images.size());

  Progress progress("refine: SIFT", static_cast<int64_t>(images.size()));
  std::atomic<int64_t> done{0};
  ParallelFor(static_cast<int64_t>(images.size()), 1, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      const colmap::Image& image = *images[i];
      auto camera = rec.cameras.find(image.camera_id);
      GTH_USER_CHECK(camera != rec.cameras.end())
          << "image " << image.image_id << " '" << image.name << "': camera " << image.camera_id
          << " is not in the model";
      results[i] = ExtractImageFeatures(options, ImagePath(image_dir, image),
                                        static_cast<int>(camera->second.width),
                                        static_cast<int>(camera->second.height));
      const int64_t now = ++done;
      if (ThreadIndex() == 0) progress.Update(now);
    }
  });
  progress.Finish();

  FeatureMap features;
  for (size_t i = 0; i < images.size(); ++i) {
    features.emplace(images[i]->image_id, std::move(results[i]));
  }
  return features;
}

}  // namespace gth::refine
