#include "synth/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/check.h"
#include "core/parallel.h"
#include "refine/camera_models.h"
#include "synth/hit.h"

namespace gth::synth {

namespace {

// What a random texture is made of: a smooth random background with channels uniform in
// [fill_lo, fill_hi), and marks (blobs and bars) of colours uniform in [mark_lo, mark_hi) and
// log-uniform radius from 2 texels to `max_radius`, one for every `texels_per_mark` texels.
struct TextureStyle {
  double max_radius = 0;
  double texels_per_mark = 300;
  cv::Scalar fill_lo = cv::Scalar::all(40), fill_hi = cv::Scalar::all(215);
  cv::Scalar mark_lo = cv::Scalar::all(0), mark_hi = cv::Scalar::all(256);
};

// A random multi-scale texture: mostly small marks, so that most SIFT keypoints are small-scale
// and their positions barely drift under perspective; lightly blurred.
cv::Mat RandomTexture(int cols, int rows, const TextureStyle& style, cv::RNG& rng) {
  cv::Mat tex(rows, cols, CV_8UC3);
  rng.fill(tex, cv::RNG::UNIFORM, style.fill_lo, style.fill_hi);
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), std::min(cols, rows) / 80.0);
  const int num_marks = static_cast<int>(cols * rows / style.texels_per_mark);
  auto channel = [&](int k) {
    return rng.uniform(static_cast<int>(style.mark_lo[k]), static_cast<int>(style.mark_hi[k]));
  };
  for (int i = 0; i < num_marks; ++i) {
    // One draw a statement, so that the order of the draws is the code's whatever the compiler
    // (the order GCC gave the tests' scenes when these were function arguments).
    const int y = rng.uniform(0, rows);
    const int x = rng.uniform(0, cols);
    const int c2 = channel(2);
    const int c1 = channel(1);
    const int c0 = channel(0);
    const cv::Scalar color(c0, c1, c2);
    const int r =
        static_cast<int>(std::exp(rng.uniform(std::log(2.0), std::log(style.max_radius))));
    if (i % 3 == 0) {
      cv::rectangle(tex, cv::Rect(x, y, r, r * rng.uniform(1, 3)), color, cv::FILLED);
    } else {
      cv::circle(tex, cv::Point(x, y), r, color, i % 5 == 0 ? 2 : cv::FILLED, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(tex, tex, cv::Size(0, 0), 0.8);
  return tex;
}

std::shared_ptr<const Texture> ToTexture(const cv::Mat& mat) {
  auto tex = std::make_shared<Texture>();
  tex->width = mat.cols;
  tex->height = mat.rows;
  tex->bgr.assign(mat.data, mat.data + mat.total() * mat.elemSize());
  return tex;
}

// Adds the rectangle origin + a u + b v (untextured) and returns its index.
size_t AddRectangle(const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& u,
                    const Eigen::Vector3d& v,
                    std::vector<TexturedRectangle>* out) {
  TexturedRectangle r;
  r.origin = origin;
  r.u = u;
  r.v = v;
  r.normal = u.cross(v).normalized();
  out->push_back(std::move(r));
  return out->size() - 1;
}

// The box corner + [0, 1]^3 (ex, ey, ez) without its bottom face; the faces' outward normals
// are appended to `outward` when given.
void AddBox(const Eigen::Vector3d& corner,
            const Eigen::Vector3d& ex,
            const Eigen::Vector3d& ey,
            const Eigen::Vector3d& ez,
            std::vector<TexturedRectangle>* out,
            std::vector<Eigen::Vector3d>* outward = nullptr) {
  const Eigen::Vector3d center = corner + (ex + ey + ez) / 2;
  const std::array<std::array<Eigen::Vector3d, 3>, 5> faces = {{{corner, ex, ez},
                                                                {corner + ey, ex, ez},
                                                                {corner, ey, ez},
                                                                {corner + ex, ey, ez},
                                                                {corner + ez, ex, ey}}};
  for (const auto& f : faces) {
    const TexturedRectangle& r = (*out)[AddRectangle(f[0], f[1], f[2], out)];
    if (!outward) continue;
    const Eigen::Vector3d face_center = r.origin + (r.u + r.v) / 2;
    outward->push_back(r.normal.dot(face_center - center) >= 0 ? r.normal : -r.normal);
  }
}

// The courtyard's procedural parameters.
constexpr double kTexelsPerMetre = 160;
constexpr double kMaxMarkMetres = 0.2;
constexpr double kFillSpread = 30, kMarkSpread = 80;  // about each face's colour
constexpr double kGroundTile = 3;                     // ground and wall panels, metres
constexpr int kCentralObjects = 8;
constexpr int kOuterObjects = 24;
constexpr double kOuterScale = 1.6;

// Where an object stands: its centre and the radius of its bounding circle.
struct Footprint {
  Eigen::Vector2d center;
  double radius = 0;
};

// A box of half sizes (hx, hy), height h, standing on z = z0 at `center`, turned by `yaw`.
void AddYawedBox(const Eigen::Vector2d& center,
                 double z0,
                 double yaw,
                 double hx,
                 double hy,
                 double h,
                 std::vector<TexturedRectangle>* out,
                 std::vector<Eigen::Vector3d>* outward) {
  const Eigen::Vector3d ax(std::cos(yaw), std::sin(yaw), 0), ay(-std::sin(yaw), std::cos(yaw), 0);
  const Eigen::Vector3d corner = Eigen::Vector3d(center.x(), center.y(), z0) - hx * ax - hy * ay;
  AddBox(corner, 2 * hx * ax, 2 * hy * ay, Eigen::Vector3d(0, 0, h), out, outward);
}

// An object's shape: a box, a pillar, a slab, or a smaller box on a box (kind 0 to 3).
struct ObjectShape {
  int kind = 0;
  double yaw = 0, hx = 0, hy = 0, h = 0;
  double top_yaw = 0, top_scale = 0, top_h = 0;  // stacked boxes: the upper box
  double Radius() const { return std::hypot(hx, hy); }
  void Scale(double f) { hx *= f, hy *= f, h *= f, top_h *= f; }
};

// Sizes (metres) and turns drawn from `rng`.
ObjectShape DrawShape(int kind, std::mt19937_64& rng) {
  auto uniform = [&rng](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  ObjectShape s;
  s.kind = kind;
  s.yaw = uniform(0, M_PI);
  switch (kind) {
    case 0:  // box
      s.hx = uniform(0.25, 0.6);
      s.hy = uniform(0.25, 0.6);
      s.h = uniform(0.5, 1.6);
      break;
    case 1:  // pillar
      s.hx = uniform(0.15, 0.3);
      s.hy = uniform(0.15, 0.3);
      s.h = uniform(1.6, 2.6);
      break;
    case 2:  // slab
      s.hx = uniform(0.4, 0.7);
      s.hy = uniform(0.3, 0.6);
      s.h = uniform(0.15, 0.4);
      break;
    default:  // a smaller box on a box
      s.hx = uniform(0.35, 0.6);
      s.hy = uniform(0.35, 0.6);
      s.h = uniform(0.4, 0.9);
      s.top_yaw = uniform(0, M_PI);
      s.top_scale = uniform(0.4, 0.65);
      s.top_h = uniform(0.3, 0.7);
      break;
  }
  return s;
}

void AddObject(const ObjectShape& s,
               const Eigen::Vector2d& center,
               std::vector<TexturedRectangle>* out,
               std::vector<Eigen::Vector3d>* outward) {
  AddYawedBox(center, 0, s.yaw, s.hx, s.hy, s.h, out, outward);
  if (s.kind == 3) {
    const double half = s.top_scale * std::min(s.hx, s.hy);
    AddYawedBox(center, s.h, s.top_yaw, half, half, s.top_h, out, outward);
  }
}

// The courtyard's faces before their textures: each with its outward normal (for the sun) and
// the colour its texture varies about.
struct Faces {
  std::vector<TexturedRectangle>* rects;
  std::vector<Eigen::Vector3d> outward;
  std::vector<cv::Scalar> tint;
  void Tint(const cv::Scalar& color) { tint.resize(rects->size(), color); }
};

// A muted random colour, for one object.
cv::Scalar DrawTint(std::mt19937_64& rng) {
  std::uniform_int_distribution<int> channel(60, 200);
  const int b = channel(rng);
  const int g = channel(rng);
  const int r = channel(rng);
  return cv::Scalar(b, g, r);
}

// Places `count` objects, their sizes times `scale`, by rejection sampling: centres from
// `draw_center`, accepted where `fits(center, radius)` and clear of every object placed so far
// (whose footprints `placed` holds); an object that finds no place in 1000 draws is left out.
template <typename DrawCenter, typename Fits>
void PlaceObjects(int count,
                  double scale,
                  std::mt19937_64& rng,
                  DrawCenter draw_center,
                  Fits fits,
                  std::vector<Footprint>* placed,
                  Faces* faces) {
  constexpr double kGap = 0.3;
  for (int i = 0; i < count; ++i) {
    ObjectShape shape = DrawShape(i % 4, rng);
    shape.Scale(scale);
    const cv::Scalar tint = DrawTint(rng);
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const Eigen::Vector2d c = draw_center();
      if (!fits(c, shape.Radius())) continue;
      const bool clear = std::all_of(placed->begin(), placed->end(), [&](const Footprint& f) {
        return (f.center - c).norm() >= f.radius + shape.Radius() + kGap;
      });
      if (!clear) continue;
      placed->push_back({c, shape.Radius()});
      AddObject(shape, c, faces->rects, &faces->outward);
      faces->Tint(tint);
      break;
    }
  }
}

// SplitMix64: independent seeds for the courtyard's textures, so that they can be drawn in
// parallel and each stays the same whatever the thread count.
uint64_t MixSeed(uint64_t seed, uint64_t index) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (index + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace

TexturedScene MakeTexturedScene(uint64_t seed) {
  TexturedScene scene;
  std::vector<TexturedRectangle>& rects = scene.rectangles;
  AddRectangle(Eigen::Vector3d(-2.5, -2.5, 0), Eigen::Vector3d(5, 0, 0), Eigen::Vector3d(0, 5, 0),
               &rects);
  auto add_box = [&rects](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    const Eigen::Vector3d d = hi - lo;
    AddBox(lo, Eigen::Vector3d(d.x(), 0, 0), Eigen::Vector3d(0, d.y(), 0),
           Eigen::Vector3d(0, 0, d.z()), &rects);
  };
  add_box({-1.2, -0.9, 0}, {-0.2, 0.3, 0.9});
  add_box({0.3, -0.2, 0}, {1.1, 0.9, 1.3});
  add_box({-0.4, 0.6, 0}, {0.2, 1.4, 0.5});
  // One generator for every texture, in this order: the tests' renders depend on it.
  cv::RNG rng(seed);
  for (size_t i = 0; i < rects.size(); ++i) {
    const int size = i == 0 ? 2048 : 512;
    TextureStyle style;
    style.max_radius = size / 24.0;
    rects[i].texture = ToTexture(RandomTexture(size, size, style, rng));
  }
  return scene;
}

TexturedScene MakeCourtyardScene(uint64_t seed) {
  using C = Courtyard;
  TexturedScene scene;
  scene.background_bgr = {235, 206, 170};  // a pale blue sky
  Faces faces{&scene.rectangles, {}, {}};
  std::mt19937_64 rng(seed);
  const int tiles = static_cast<int>(std::lround(2 * C::kHalfSize / kGroundTile));
  std::uniform_int_distribution<int> shade(-12, 12);
  for (int i = 0; i < tiles; ++i) {
    for (int j = 0; j < tiles; ++j) {
      AddRectangle(
          Eigen::Vector3d(-C::kHalfSize + i * kGroundTile, -C::kHalfSize + j * kGroundTile, 0),
          Eigen::Vector3d(kGroundTile, 0, 0), Eigen::Vector3d(0, kGroundTile, 0), faces.rects);
      faces.outward.push_back(Eigen::Vector3d::UnitZ());
      faces.Tint(cv::Scalar::all(125 + shade(rng)) + cv::Scalar(-10, 0, 10));  // warm grey
    }
  }
  // The walls, panel by panel, facing the centre; each wall its own colour.
  const Eigen::Vector3d up(0, 0, C::kWallHeight);
  for (int side = 0; side < 4; ++side) {
    const double angle = side * M_PI / 2;
    const Eigen::Vector3d inward(-std::cos(angle), -std::sin(angle), 0);
    const Eigen::Vector3d along(-inward.y(), inward.x(), 0);
    const Eigen::Vector3d start = -C::kHalfSize * inward - C::kHalfSize * along;
    const cv::Scalar tint = DrawTint(rng);
    for (int k = 0; k < tiles; ++k) {
      AddRectangle(start + k * kGroundTile * along, kGroundTile * along, up, faces.rects);
      faces.outward.push_back(inward);
      faces.Tint(tint);
    }
  }
  std::uniform_real_distribution<double> unit(-1, 1);
  std::vector<Footprint> placed;
  PlaceObjects(
      kCentralObjects, 1, rng,
      [&] {
        const double y = unit(rng);
        const double x = unit(rng);
        return Eigen::Vector2d(C::kInnerRadius * x, C::kInnerRadius * y);
      },
      [](const Eigen::Vector2d& c, double r) { return c.norm() + r <= C::kInnerRadius; }, &placed,
      &faces);
  constexpr double kWallGap = 0.3;
  // Larger out there, to be seen across the free ring.
  PlaceObjects(
      kOuterObjects, kOuterScale, rng,
      [&] {
        const double y = unit(rng);
        const double x = unit(rng);
        return Eigen::Vector2d(C::kHalfSize * x, C::kHalfSize * y);
      },
      [](const Eigen::Vector2d& c, double r) {
        return c.norm() - r >= C::kOuterRadius &&
               c.cwiseAbs().maxCoeff() + r <= C::kHalfSize - kWallGap;
      },
      &placed, &faces);

  // Textures at one texel density in each face's colours, darkened on the faces turned from the
  // sun.
  const Eigen::Vector3d sun = Eigen::Vector3d(-0.45, -0.3, 0.84).normalized();
  std::vector<TexturedRectangle>& rects = scene.rectangles;
  ParallelFor(static_cast<int64_t>(rects.size()), 1, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      TexturedRectangle& r = rects[i];
      TextureStyle style;
      style.max_radius = kMaxMarkMetres * kTexelsPerMetre;
      const cv::Scalar& tint = faces.tint[i];
      style.fill_lo = tint - cv::Scalar::all(kFillSpread);
      style.fill_hi = tint + cv::Scalar::all(kFillSpread);
      for (int k = 0; k < 3; ++k) {
        style.mark_lo[k] = std::max(0.0, tint[k] - kMarkSpread);
        style.mark_hi[k] = std::min(256.0, tint[k] + kMarkSpread);
      }
      cv::RNG texture_rng(MixSeed(seed, i));
      const int cols = std::max(64, static_cast<int>(std::lround(r.u.norm() * kTexelsPerMetre)));
      const int rows = std::max(64, static_cast<int>(std::lround(r.v.norm() * kTexelsPerMetre)));
      cv::Mat tex = RandomTexture(cols, rows, style, texture_rng);
      tex.convertTo(tex, -1, 0.45 + 0.55 * std::max(0.0, faces.outward[i].dot(sun)));
      r.texture = ToTexture(tex);
    }
  });
  return scene;
}

RayHit Intersect(const TexturedScene& scene,
                 const Eigen::Vector3d& center,
                 const Eigen::Vector3d& ray) {
  RayHit hit;
  hit.t = std::numeric_limits<double>::infinity();
  for (const TexturedRectangle& rect : scene.rectangles)
    internal::HitIfNearer(rect, center, ray, &hit);
  return hit;
}

bool RayCast(const TexturedScene& scene,
             const colmap::Camera& camera,
             const colmap::Rigid3d& cam_from_world,
             const Eigen::Vector2d& pixel,
             Eigen::Vector3d* point_in_world) {
  const Eigen::Vector2d n = refine::PixelToNormalized(camera, pixel);
  const Eigen::Vector3d ray =
      cam_from_world.rotation.conjugate() * Eigen::Vector3d(n.x(), n.y(), 1);
  const Eigen::Vector3d center = refine::CameraCenter(cam_from_world);
  const RayHit hit = Intersect(scene, center, ray);
  if (!hit.rectangle) return false;
  *point_in_world = center + hit.t * ray;
  return true;
}

double DistanceToSurface(const TexturedScene& scene, const Eigen::Vector3d& point) {
  double nearest = std::numeric_limits<double>::infinity();
  for (const TexturedRectangle& r : scene.rectangles) {
    const Eigen::Vector3d q = point - r.origin;
    const double a = std::clamp(q.dot(r.u) / r.u.squaredNorm(), 0.0, 1.0);
    const double b = std::clamp(q.dot(r.v) / r.v.squaredNorm(), 0.0, 1.0);
    nearest = std::min(nearest, (r.origin + a * r.u + b * r.v - point).norm());
  }
  return nearest;
}

std::array<uint8_t, 3> SurfaceColor(const TexturedRectangle& rectangle, double a, double b) {
  std::array<uint8_t, 3> out;
  internal::SampleTexture(*rectangle.texture, a, b, out.data());
  return out;
}

std::vector<SurfacePoint> SampleSurface(const TexturedScene& scene, int count, uint64_t seed) {
  std::vector<double> cumulative_area;
  double total = 0;
  for (const TexturedRectangle& r : scene.rectangles) {
    total += r.u.cross(r.v).norm();
    cumulative_area.push_back(total);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<SurfacePoint> points(std::max(count, 0));
  for (SurfacePoint& p : points) {
    const double where = unit(rng) * total;
    p.rectangle = static_cast<int>(
        std::min<size_t>(std::upper_bound(cumulative_area.begin(), cumulative_area.end(), where) -
                             cumulative_area.begin(),
                         scene.rectangles.size() - 1));
    p.a = unit(rng);
    p.b = unit(rng);
    const TexturedRectangle& r = scene.rectangles[p.rectangle];
    p.point = r.origin + p.a * r.u + p.b * r.v;
  }
  return points;
}

}  // namespace gth::synth
