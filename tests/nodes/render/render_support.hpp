// tests/nodes/render/render_support.hpp — shared pieces of the render GL tests: test meshes,
// frames, the registration node's projection, CPU rasterisation of projected meshes and golden
// image comparison.
#pragma once

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

namespace cathflow::test {

/// A closed ellipsoid (outward normals), nu x nv grid.
inline Mesh ellipsoid(Vec3 c, Vec3 r, int nu = 48, int nv = 24, std::string frame = "carm") {
  Mesh m;
  m.frame = std::move(frame);
  const double pi = 3.14159265358979323846;
  m.vertices.push_back({c.x, c.y, c.z + r.z});
  for (int j = 1; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const double th = pi * j / nv, ph = 2 * pi * i / nu;
      m.vertices.push_back({c.x + r.x * std::sin(th) * std::cos(ph),
                            c.y + r.y * std::sin(th) * std::sin(ph), c.z + r.z * std::cos(th)});
    }
  m.vertices.push_back({c.x, c.y, c.z - r.z});
  const auto id = [&](int j, int i) {
    return static_cast<std::uint32_t>(1 + (j - 1) * nu + (i % nu));
  };
  const auto south = static_cast<std::uint32_t>(m.vertices.size() - 1);
  for (int i = 0; i < nu; ++i) m.triangles.push_back({0, id(1, i), id(1, i + 1)});
  for (int j = 1; j < nv - 1; ++j)
    for (int i = 0; i < nu; ++i) {
      m.triangles.push_back({id(j, i), id(j + 1, i), id(j + 1, i + 1)});
      m.triangles.push_back({id(j, i), id(j + 1, i + 1), id(j, i + 1)});
    }
  for (int i = 0; i < nu; ++i) m.triangles.push_back({id(nv - 1, i), south, id(nv - 1, i + 1)});
  return m;
}

/// A series of `n` ellipsoids whose centres move along x by `step` mm per phase.
inline std::shared_ptr<const MeshSeries> moving_series(int n, double step, Vec3 c0 = {0, 0, 0},
                                                       Vec3 r = {30, 22, 26}) {
  auto s = std::make_shared<MeshSeries>();
  for (int k = 0; k < n; ++k) {
    auto m = std::make_shared<Mesh>(ellipsoid({c0.x + step * k, c0.y, c0.z}, r));
    m->phase_index = k;
    m->phase_count = n;
    s->phases.push_back(m);
    s->trigger_times_ms.push_back(800.0 * k / n);
  }
  s->nominal_interval_ms = 800;
  return s;
}

/// The projection registration.CArmProjection emits for these params.
inline Projection carm_projection(const json& params) {
  auto n = make_node("registration.CArmProjection", params);
  n.node->generate(*n.ctx);
  auto out = n.ctx->out<Projection>("projection");
  REQUIRE(out.size() == 1);
  return *out[0];
}

/// A 16-bit (or 8-bit) frame: a left-to-right ramp over the bit range plus a brighter disc.
inline std::shared_ptr<const XrayFrame> ramp_frame(int w, int h, int bits = 16) {
  auto f = std::make_shared<XrayFrame>();
  f->width = w;
  f->height = h;
  f->bits = bits;
  const double maxv = std::ldexp(1.0, bits) - 1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double v = 0.15 + 0.5 * x / std::max(1, w - 1);
      const double dx = x - 0.3 * w, dy = y - 0.35 * h;
      if (dx * dx + dy * dy < 0.01 * w * w) v += 0.3;
      f->pixels.push_back(static_cast<std::uint16_t>(std::lround(std::min(v, 1.0) * maxv)));
    }
  return f;
}

/// CPU rasterisation of a projected mesh: 255 where a pixel centre (u, v integers) lies inside
/// or on a projected triangle.
inline std::vector<std::uint8_t> cpu_mask(const Mesh& m, const Projection& p, int w, int h) {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(w) * h, 0);
  std::vector<std::array<double, 2>> uv;
  for (const auto& v : m.vertices) uv.push_back(p.project(v));
  for (const auto& t : m.triangles) {
    const auto &a = uv[t[0]], &b = uv[t[1]], &c = uv[t[2]];
    const double area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if (std::abs(area) < 1e-12) continue;
    const int u0 = std::max(0, static_cast<int>(std::floor(std::min({a[0], b[0], c[0]}))));
    const int u1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({a[0], b[0], c[0]}))));
    const int v0 = std::max(0, static_cast<int>(std::floor(std::min({a[1], b[1], c[1]}))));
    const int v1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({a[1], b[1], c[1]}))));
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const double e0 = ((b[0] - a[0]) * (v - a[1]) - (b[1] - a[1]) * (u - a[0])) / area;
        const double e1 = ((c[0] - b[0]) * (v - b[1]) - (c[1] - b[1]) * (u - b[0])) / area;
        const double e2 = ((a[0] - c[0]) * (v - c[1]) - (a[1] - c[1]) * (u - c[0])) / area;
        if (e0 >= 0 && e1 >= 0 && e2 >= 0) mask[static_cast<std::size_t>(v) * w + u] = 255;
      }
  }
  return mask;
}

/// Whether pixel (u, v) of a mask lies within 1 pixel of its boundary (its 3x3 neighbourhood
/// holds both inside and outside pixels).
inline bool near_boundary(const std::vector<std::uint8_t>& m, int w, int h, int u, int v) {
  bool in = false, out = false;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const int x = u + du, y = v + dv;
      if (x < 0 || y < 0 || x >= w || y >= h) continue;
      (m[static_cast<std::size_t>(y) * w + x] ? in : out) = true;
    }
  return in && out;
}

/// Red warning-box pixels in the top quarter (where render.Overlay draws its warnings).
inline int warning_pixels(const Image2D& img) {
  int n = 0;
  for (int y = 0; y < img.height / 4; ++y)
    for (int x = 0; x < img.width; ++x) {
      const auto* p = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * 3];
      if (p[0] > 150 && p[1] < 40 && p[2] < 40) ++n;
    }
  return n;
}

inline cv::Mat to_bgr(const Image2D& img) {
  REQUIRE(img.channels == 3);
  cv::Mat m(img.height, img.width, CV_8UC3, const_cast<std::uint8_t*>(img.pixels.data()));
  cv::Mat bgr;
  cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

/// Compares an RGB image with tests/nodes/render/golden/<name>.png: mean absolute difference
/// below 1.5 levels and at most 0.5 % of the pixels off by more than 48 in any channel. With
/// CATHFLOW_UPDATE_GOLDEN=1 the golden file is (re)written instead. The rendered image is always
/// left in the test's temp folder for inspection.
inline void check_golden(const Image2D& img, const std::string& name) {
  const auto golden = source_dir() / "tests/nodes/render/golden" / (name + ".png");
  const cv::Mat got = to_bgr(img);
  cv::imwrite((temp_dir("render_golden_" + name) / (name + ".png")).string(), got);
  if (const char* u = std::getenv("CATHFLOW_UPDATE_GOLDEN"); u && std::string(u) == "1") {
    REQUIRE(cv::imwrite(golden.string(), got));
    WARN("golden image rewritten: " << golden);
    return;
  }
  INFO("golden " << golden << " (set CATHFLOW_UPDATE_GOLDEN=1 to rewrite)");
  const cv::Mat want = cv::imread(golden.string(), cv::IMREAD_COLOR);
  REQUIRE(!want.empty());
  REQUIRE(want.cols == got.cols);
  REQUIRE(want.rows == got.rows);
  cv::Mat diff;
  cv::absdiff(want, got, diff);
  const cv::Scalar mean = cv::mean(diff);
  const double mad = (mean[0] + mean[1] + mean[2]) / 3;
  cv::Mat big;
  cv::Mat diff1 = diff.reshape(1, diff.rows * diff.cols);
  cv::reduce(diff1, big, 1, cv::REDUCE_MAX);
  const int off = cv::countNonZero(big > 48);
  INFO("mean abs diff " << mad << ", pixels off by > 48: " << off);
  CHECK(mad < 1.5);
  CHECK(off <= 0.005 * got.cols * got.rows);
}

}  // namespace cathflow::test
