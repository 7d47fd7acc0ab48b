#include "sfm/viewer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <sstream>

namespace gth::sfm {

std::string Base64(const uint8_t* data, size_t size) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  for (size_t i = 0; i < size; i += 3) {
    const uint32_t b0 = data[i], b1 = i + 1 < size ? data[i + 1] : 0, b2 = i + 2 < size ? data[i + 2] : 0;
    const uint32_t v = (b0 << 16) | (b1 << 8) | b2;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
    out += i + 2 < size ? kAlphabet[v & 63] : '=';
  }
  return out;
}

namespace {

// Focal lengths and principal point of any COLMAP model (the simple models share one focal).
Eigen::Vector4d PinholeOf(const colmap::Camera& c) {
  switch (c.model_id) {
    case colmap::CameraModelId::kSimplePinhole:
    case colmap::CameraModelId::kSimpleRadial:
    case colmap::CameraModelId::kRadial:
    case colmap::CameraModelId::kSimpleRadialFisheye:
    case colmap::CameraModelId::kRadialFisheye:
      return {c.params[0], c.params[0], c.params[1], c.params[2]};
    default:
      return {c.params[0], c.params[1], c.params[2], c.params[3]};
  }
}

// The renderer: a perspective orbit camera around the scene's centre, "up" the cameras' mean up
// direction, points drawn far to near as small squares, frusta as lines.
constexpr const char* kViewerScript = R"JS(
(function () {
  var canvas = document.getElementById('gth-view');
  var data = JSON.parse(document.getElementById('gth-view-data').textContent);
  function bytes(b64) {
    var s = atob(b64), a = new Uint8Array(s.length);
    for (var i = 0; i < s.length; ++i) a[i] = s.charCodeAt(i);
    return a;
  }
  var xyz = new Float32Array(bytes(data.xyz).buffer), rgb = bytes(data.rgb);
  var n = xyz.length / 3;
  var colours = new Array(n);
  for (var i = 0; i < n; ++i) colours[i] = 'rgb(' + rgb[3 * i] + ',' + rgb[3 * i + 1] + ',' + rgb[3 * i + 2] + ')';
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function scaled(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function unit(a) { var l = Math.sqrt(dot(a, a)) || 1; return scaled(a, 1 / l); }
  var up = data.up, front = data.front;  // unit and orthogonal
  var side = cross(front, up);
  var view;
  // From the target towards the eye: behind the cameras' mean viewing direction, raised by pitch.
  function eyeDir() {
    return add(add(scaled(front, -Math.cos(view.pitch) * Math.cos(view.yaw)),
                   scaled(side, Math.cos(view.pitch) * Math.sin(view.yaw))), scaled(up, Math.sin(view.pitch)));
  }
  function reset() { view = {yaw: 0, pitch: 0.5, dist: 2.2 * data.radius, target: data.center.slice()}; }
  reset();
  var order = new Uint32Array(n), depth = new Float32Array(n);
  function draw() {
    var w = canvas.clientWidth, h = canvas.clientHeight, ratio = window.devicePixelRatio || 1;
    if (canvas.width !== Math.round(w * ratio) || canvas.height !== Math.round(h * ratio)) {
      canvas.width = Math.round(w * ratio);
      canvas.height = Math.round(h * ratio);
    }
    var ctx = canvas.getContext('2d');
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, w, h);
    var eye = add(view.target, scaled(eyeDir(), view.dist));
    var fwd = unit(sub(view.target, eye)), right = unit(cross(fwd, up)), vup = cross(right, fwd);
    var f = 0.9 * Math.max(w, h), near = 1e-3 * view.dist;
    function project(p) {
      var v = sub(p, eye), z = dot(v, fwd);
      if (z <= near) return null;
      return [w / 2 + f * dot(v, right) / z, h / 2 - f * dot(v, vup) / z, z];
    }
    var m = 0;
    for (var i = 0; i < n; ++i) {
      var v0 = xyz[3 * i] - eye[0], v1 = xyz[3 * i + 1] - eye[1], v2 = xyz[3 * i + 2] - eye[2];
      var z = v0 * fwd[0] + v1 * fwd[1] + v2 * fwd[2];
      if (z <= near) continue;
      order[m] = i;
      depth[m++] = z;
    }
    var byDepth = [];
    for (var k = 0; k < m; ++k) byDepth.push(k);
    byDepth.sort(function (a, b) { return depth[b] - depth[a]; });
    var size = Math.max(1.5, 2.5 * Math.min(1, 3 * data.radius / view.dist));
    for (var k = 0; k < m; ++k) {
      var i = order[byDepth[k]];
      var p = project([xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]]);
      ctx.fillStyle = colours[i];
      ctx.fillRect(p[0] - size / 2, p[1] - size / 2, size, size);
    }
    var drawn = 0;
    ctx.lineWidth = 2;
    data.cameras.forEach(function (c) {
      var q = c.frustum.map(project);
      if (q.some(function (x) { return x === null; })) return;
      ++drawn;
      ctx.strokeStyle = c.anchor ? '#ff0000' : '#0000ff';
      ctx.beginPath();
      for (var j = 1; j <= 4; ++j) { ctx.moveTo(q[0][0], q[0][1]); ctx.lineTo(q[j][0], q[j][1]); }
      ctx.moveTo(q[1][0], q[1][1]);
      for (var j = 2; j <= 4; ++j) ctx.lineTo(q[j][0], q[j][1]);
      ctx.closePath();
      ctx.stroke();
    });
    canvas.dataset.drawnCameras = drawn;
  }
  canvas.dataset.cameras = data.cameras.length;
  canvas.dataset.anchors = data.cameras.filter(function (c) { return c.anchor; }).length;
  canvas.dataset.points = n;
  var drag = null;
  canvas.addEventListener('contextmenu', function (e) { e.preventDefault(); });
  canvas.addEventListener('mousedown', function (e) {
    drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2};
  });
  window.addEventListener('mouseup', function () { drag = null; });
  window.addEventListener('mousemove', function (e) {
    if (!drag) return;
    var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (drag.pan) {
      var s = view.dist / (0.9 * Math.max(canvas.clientWidth, canvas.clientHeight));
      var fwd = scaled(eyeDir(), -1), right = unit(cross(fwd, up)), vup = cross(right, fwd);
      view.target = add(view.target, add(scaled(right, -dx * s), scaled(vup, dy * s)));
    } else {
      view.yaw -= dx * 0.01;
      view.pitch = Math.max(-1.55, Math.min(1.55, view.pitch + dy * 0.01));
    }
    draw();
  });
  canvas.addEventListener('wheel', function (e) {
    e.preventDefault();
    view.dist *= Math.exp(0.0015 * e.deltaY);
    draw();
  }, {passive: false});
  canvas.addEventListener('dblclick', function () { reset(); draw(); });
  function layout() {
    document.body.classList.toggle('view-only', location.hash === '#view3d');
    draw();
  }
  window.addEventListener('hashchange', layout);
  window.addEventListener('resize', draw);
  layout();
})();
)JS";

}  // namespace

std::string PointCloudViewerHtml(const colmap::Reconstruction& cams, const colmap::Reconstruction& points,
                                 const std::vector<int>& anchors, int64_t max_points) {
  // Decimated evenly in id order: every step-th point.
  const int64_t total = static_cast<int64_t>(points.points3D.size());
  const int64_t step = max_points > 0 ? std::max<int64_t>(1, (total + max_points - 1) / max_points) : 1;
  std::vector<float> xyz;
  std::vector<uint8_t> rgb;
  int64_t k = 0;
  for (const auto& [id, p] : points.points3D) {
    if (k++ % step) continue;
    for (int c = 0; c < 3; ++c) {
      xyz.push_back(static_cast<float>(p.xyz[c]));
      rgb.push_back(p.color[c]);
    }
  }
  // The scene's centre and size: medians, robust to a few stray points.
  std::vector<Eigen::Vector3d> centres;
  Eigen::Vector3d up_sum = Eigen::Vector3d::Zero(), front_sum = Eigen::Vector3d::Zero();
  for (const auto& [id, img] : cams.images) {
    centres.push_back(img.ProjectionCenter());
    const Eigen::Matrix3d world_from_cam = img.cam_from_world.rotation.inverse().toRotationMatrix();
    up_sum -= world_from_cam.col(1);  // OpenCV axes: y points down in the image
    front_sum += world_from_cam.col(2);
  }
  std::vector<Eigen::Vector3d> all = centres;
  for (size_t i = 0; i + 2 < xyz.size(); i += 3) all.emplace_back(xyz[i], xyz[i + 1], xyz[i + 2]);
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (int c = 0; c < 3; ++c) {
    std::vector<double> v;
    for (const auto& p : all) v.push_back(p[c]);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    center[c] = v.empty() ? 0 : v[v.size() / 2];
  }
  // Large enough for nine points in ten and for every camera.
  std::vector<double> dist;
  for (size_t i = centres.size(); i < all.size(); ++i) dist.push_back((all[i] - center).norm());
  std::sort(dist.begin(), dist.end());
  double radius = dist.empty() ? 0 : dist[dist.size() * 9 / 10];
  for (const auto& c : centres) radius = std::max(radius, (c - center).norm());
  radius = std::max(radius, 1e-6);
  // Frusta: the centre and the image corners, about 0.15 of the cameras' spread across.
  std::vector<double> spread;
  for (const auto& c : centres) spread.push_back((c - center).norm());
  std::sort(spread.begin(), spread.end());
  const double size = 0.15 * std::max(spread.empty() ? radius : spread[spread.size() / 2], 0.05 * radius);
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& [id, img] : cams.images) {
    const colmap::Camera& cam = cams.cameras.at(img.camera_id);
    const Eigen::Vector4d k4 = PinholeOf(cam);
    const colmap::Rigid3d world_from_cam = img.cam_from_world.Inverse();
    // The image plane about `size` wide (at most twice as deep, for a narrow field of view).
    const double depth = size * std::min(2.0, k4[0] / std::max<double>(cam.width, cam.height));
    nlohmann::json frustum = nlohmann::json::array();
    auto push = [&](const Eigen::Vector3d& p) { frustum.push_back({p.x(), p.y(), p.z()}); };
    push(img.ProjectionCenter());
    for (const auto& [x, y] : {std::pair<double, double>{0, 0}, {1, 0}, {1, 1}, {0, 1}}) {
      const Eigen::Vector3d ray((x * cam.width - k4[2]) / k4[0], (y * cam.height - k4[3]) / k4[1], 1);
      push(world_from_cam * (ray * depth));
    }
    const bool anchor = std::find(anchors.begin(), anchors.end(), static_cast<int>(id) - 1) != anchors.end();
    cameras.push_back({{"id", id}, {"anchor", anchor}, {"frustum", frustum}});
  }
  // The orbit's axes: "up" the cameras' mean up direction, "front" their mean viewing direction
  // across it (any direction across when the cameras agree on neither).
  const Eigen::Vector3d up = up_sum.norm() > 1e-9 ? Eigen::Vector3d(up_sum.normalized()) : Eigen::Vector3d(0, -1, 0);
  Eigen::Vector3d front = front_sum - front_sum.dot(up) * up;
  front = front.norm() > 1e-9 ? Eigen::Vector3d(front.normalized()) : Eigen::Vector3d(up.unitOrthogonal());
  const nlohmann::json data = {
      {"xyz", Base64(reinterpret_cast<const uint8_t*>(xyz.data()), xyz.size() * sizeof(float))},
      {"rgb", Base64(rgb.data(), rgb.size())},
      {"center", {center.x(), center.y(), center.z()}},
      {"radius", radius},
      {"up", {up.x(), up.y(), up.z()}},
      {"front", {front.x(), front.y(), front.z()}},
      {"cameras", cameras}};
  std::ostringstream h;
  const int64_t anchor_count = std::count_if(cameras.begin(), cameras.end(),
                                             [](const nlohmann::json& c) { return c["anchor"].get<bool>(); });
  h << "<div id=\"view3d\" class=\"view3d\"><canvas id=\"gth-view\"></canvas><div class=\"note\">"
    << cameras.size() << " cameras"
    << (anchor_count ? " (red: the " + std::to_string(anchor_count) + " anchor frames; blue: the others)" : "")
    << " and " << xyz.size() / 3 << " of " << total << " points. Drag to orbit, shift-drag or right-drag to pan, wheel to zoom, double-click to reset; "
       "<a href=\"#view3d\">full window</a> (<a href=\"#\">back</a>).</div></div>"
    // JSON of numbers and base64 only: nothing in it can close the script element.
    << "<script type=\"application/json\" id=\"gth-view-data\">" << data.dump() << "</script>"
    << "<script>" << kViewerScript << "</script>";
  return h.str();
}

}  // namespace gth::sfm
