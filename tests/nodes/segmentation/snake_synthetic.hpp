// tests/nodes/segmentation/snake_synthetic.hpp — synthetic slices for the snake tests: noisy
// ellipses (bright or dark object, a ring of "myocardium", smooth multiplicative inhomogeneity,
// partial volume by 4x4 supersampling) and the area-overlap measures (Dice, mean contour
// distance) computed against an exact inside test.
#pragma once

#include <algorithm>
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

/// Axis-aligned bounding box (pixels).
struct Box {
  double x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  bool empty() const { return x1 < x0 || y1 < y0; }
};
inline Box bbox(const std::vector<Point2>& p) {
  Box b;
  if (p.empty()) return b;
  b = {p[0].x, p[0].y, p[0].x, p[0].y};
  for (const auto& q : p) {
    b.x0 = std::min(b.x0, q.x), b.x1 = std::max(b.x1, q.x);
    b.y0 = std::min(b.y0, q.y), b.y1 = std::max(b.y1, q.y);
  }
  return b;
}
inline Box box_union(const Box& a, const Box& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.x0, b.x0), std::min(a.y0, b.y0), std::max(a.x1, b.x1), std::max(a.y1, b.y1)};
}

/// Even-odd crossings of a closed polygon's edges with the line at height y, sorted: a point
/// (x, y) is inside (same rule as inside_polygon) when x lies in [xs[2i], xs[2i+1]).
inline void row_crossings(const std::vector<Point2>& p, double y, std::vector<double>& xs) {
  xs.clear();
  const std::size_t n = p.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++)
    if ((p[i].y > y) != (p[j].y > y))
      xs.push_back((p[j].x - p[i].x) * (y - p[i].y) / (p[j].y - p[i].y) + p[i].x);
  std::sort(xs.begin(), xs.end());
}

/// Dice between a polygon and an exact inside test, on a 4x4 supersampled pixel grid (samples at
/// i - 0.375 + 0.25 s). The polygon is rasterised by scanline; `truth` is called only inside
/// `truth_box` (it must be false outside it), or on the whole image when the box is empty.
inline double dice(const std::vector<Point2>& poly,
                   const std::function<bool(double, double)>& truth, int width, int height,
                   Box truth_box = {}) {
  // Samples s = 0 .. 4 * size - 1 at coordinate 0.25 s - 0.375.
  Box region = truth_box.empty() ? Box{-1, -1, double(width), double(height)}
                                 : box_union(bbox(poly), truth_box);
  auto first = [](double v, int n) {
    return std::clamp(static_cast<int>(std::ceil((v + 0.375) / 0.25)), 0, 4 * n);
  };
  auto last = [](double v, int n) {
    return std::clamp(static_cast<int>(std::floor((v + 0.375) / 0.25)), -1, 4 * n - 1);
  };
  const int sx0 = first(region.x0, width), sx1 = last(region.x1, width);
  const int sy0 = first(region.y0, height), sy1 = last(region.y1, height);
  double inter = 0, a = 0, b = 0;
  std::vector<double> xs;
  for (int sy = sy0; sy <= sy1; ++sy) {
    const double y = 0.25 * sy - 0.375;
    row_crossings(poly, y, xs);
    std::size_t c = 0;  // crossings at or left of x
    for (int sx = sx0; sx <= sx1; ++sx) {
      const double x = 0.25 * sx - 0.375;
      while (c < xs.size() && xs[c] <= x) ++c;
      const bool p = (c % 2) == 1, t = truth(x, y);
      inter += p && t;
      a += p;
      b += t;
    }
  }
  return a + b > 0 ? 2 * inter / (a + b) : 1.0;
}

/// Dice between two polygons (the second is the truth), as dice() above.
inline double dice_polygons(const std::vector<Point2>& poly, const std::vector<Point2>& truth,
                            int width, int height) {
  // The truth polygon rasterised row by row, cached for the row being scanned.
  double row_y = std::nan("");
  std::vector<double> txs;
  return dice(
      poly,
      [&](double x, double y) {
        if (!(y == row_y)) {
          row_crossings(truth, y, txs);
          row_y = y;
        }
        const auto c = std::upper_bound(txs.begin(), txs.end(), x) - txs.begin();
        return (c % 2) == 1;
      },
      width, height, bbox(truth));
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
