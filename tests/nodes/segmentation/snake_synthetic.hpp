// tests/nodes/segmentation/snake_synthetic.hpp — synthetic slices for the snake tests: noisy
// ellipses (bright or dark object, a ring of "myocardium", smooth multiplicative inhomogeneity,
// partial volume by 4x4 supersampling) and the area-overlap measures (Dice, mean contour
// distance) computed against an exact inside test.
#pragma once

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "nodes/segmentation/bspline_snake.hpp"

namespace cathflow::snake::test {

struct Ellipse {
  double cx = 64, cy = 60, a = 22, b = 15, angle = 0.35;  // pixels, radians
  bool inside(double x, double y, double grow = 0) const {
    const double c = std::cos(angle), s = std::sin(angle);
    const double u = (x - cx) * c + (y - cy) * s, v = -(x - cx) * s + (y - cy) * c;
    const double aa = a + grow, bb = b + grow;
    return (u * u) / (aa * aa) + (v * v) / (bb * bb) <= 1;
  }
  std::vector<Point2> polygon(int n, double scale = 1) const {
    std::vector<Point2> p;
    const double c = std::cos(angle), s = std::sin(angle);
    for (int i = 0; i < n; ++i) {
      const double t = 2 * M_PI * i / n;
      const double u = a * scale * std::cos(t), v = b * scale * std::sin(t);
      p.push_back({cx + u * c - v * s, cy + u * s + v * c});
    }
    return p;
  }
};

struct SyntheticOptions {
  int width = 128, height = 128;
  double inside = 0.60, ring = 0.30, outside = 0.45, ring_width = 7;
  double noise = 0.04;         // Gaussian noise sigma (same units as intensities)
  double inhomogeneity = 0.3;  // peak-to-peak fraction of the smooth multiplicative bias field
  unsigned seed = 7;
};

/// A noisy slice of `e` (inside), a ring around it and a background.
inline ImageF synthetic_slice(const Ellipse& e, const SyntheticOptions& o = {}) {
  ImageF im;
  im.width = o.width;
  im.height = o.height;
  im.pixels.resize(static_cast<std::size_t>(o.width) * o.height);
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> nd(0, o.noise);
  for (int j = 0; j < o.height; ++j)
    for (int i = 0; i < o.width; ++i) {
      double acc = 0;
      for (int sj = 0; sj < 4; ++sj)
        for (int si = 0; si < 4; ++si) {
          const double x = i - 0.375 + 0.25 * si, y = j - 0.375 + 0.25 * sj;
          acc += e.inside(x, y) ? o.inside : (e.inside(x, y, o.ring_width) ? o.ring : o.outside);
        }
      const double bias = 1 + o.inhomogeneity * (0.5 * std::sin(2.0 * i / o.width + 0.3) +
                                                 0.5 * std::cos(1.7 * j / o.height) - 0.5);
      im.pixels[static_cast<std::size_t>(j) * o.width + i] =
          static_cast<float>(acc / 16 * bias + nd(rng));
    }
  return im;
}

/// Dice between a polygon and an exact inside test, on a 4x4 supersampled grid.
inline double dice(const std::vector<Point2>& poly,
                   const std::function<bool(double, double)>& truth, int width, int height) {
  double inter = 0, a = 0, b = 0;
  for (int j = 0; j < height; ++j)
    for (int i = 0; i < width; ++i)
      for (int sj = 0; sj < 4; ++sj)
        for (int si = 0; si < 4; ++si) {
          const double x = i - 0.375 + 0.25 * si, y = j - 0.375 + 0.25 * sj;
          const bool p = inside_polygon(poly, {x, y}), t = truth(x, y);
          inter += p && t;
          a += p;
          b += t;
        }
  return a + b > 0 ? 2 * inter / (a + b) : 1.0;
}

/// Symmetric mean distance between two closed polygons (pixels), point-to-segment.
inline double mean_contour_distance(const std::vector<Point2>& p, const std::vector<Point2>& q) {
  const auto one_way = [](const std::vector<Point2>& a, const std::vector<Point2>& b) {
    double sum = 0;
    for (const auto& x : a) {
      double best = 1e300;
      for (std::size_t i = 0; i < b.size(); ++i) {
        const Point2 u = b[i], v = b[(i + 1) % b.size()];
        const double dx = v.x - u.x, dy = v.y - u.y, l2 = dx * dx + dy * dy;
        double t = l2 > 0 ? ((x.x - u.x) * dx + (x.y - u.y) * dy) / l2 : 0;
        t = std::clamp(t, 0.0, 1.0);
        best = std::min(best, std::hypot(x.x - u.x - t * dx, x.y - u.y - t * dy));
      }
      sum += best;
    }
    return sum / a.size();
  };
  return 0.5 * (one_way(resample_closed(p, 400), q) + one_way(resample_closed(q, 400), p));
}

}  // namespace cathflow::snake::test
