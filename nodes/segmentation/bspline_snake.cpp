// nodes/segmentation/bspline_snake.cpp — closed cubic B-spline snakes: curve, precomputed image,
// energies with exact gradients, L-BFGS optimiser, coarse-to-fine, coupled snakes.
//
// [SECTION] curve        ClosedBSpline, fitting, geometry helpers
// [SECTION] image        SnakeImage::build (normalise, smooth, Laplacian, cumulative sums)
// [SECTION] energy       snake_energy (two passes: totals, then exact gradient)
// [SECTION] optimiser    L-BFGS with Armijo backtracking and a step cap
// [SECTION] driver       evolve_snakes (polarity, levels, block-coordinate rounds, flags)
#include "nodes/segmentation/bspline_snake.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace cathflow::snake {
namespace {

// Uniform cubic B-spline basis on one span, u in [0, 1): weights of c_{j-1}, c_j, c_{j+1}, c_{j+2}.
inline void basis(double u, double* b, double* d1, double* d2) {
  const double u2 = u * u, u3 = u2 * u, v = 1 - u;
  b[0] = v * v * v / 6;
  b[1] = (3 * u3 - 6 * u2 + 4) / 6;
  b[2] = (-3 * u3 + 3 * u2 + 3 * u + 1) / 6;
  b[3] = u3 / 6;
  if (d1) {
    d1[0] = -v * v / 2;
    d1[1] = (3 * u2 - 4 * u) / 2;
    d1[2] = (-3 * u2 + 2 * u + 1) / 2;
    d1[3] = u2 / 2;
  }
  if (d2) {
    d2[0] = v;
    d2[1] = 3 * u - 2;
    d2[2] = -3 * u + 1;
    d2[3] = u;
  }
}

inline int wrap(int i, int m) {
  return ((i % m) + m) % m;
}

// Basis tables for K samples per span (u = i / K), cached per thread.
struct BasisTable {
  int k = 0;
  std::vector<std::array<double, 4>> b, d1, d2;
};
const BasisTable& basis_table(int k) {
  thread_local BasisTable t;
  if (t.k != k) {
    t.k = k;
    t.b.resize(k);
    t.d1.resize(k);
    t.d2.resize(k);
    for (int i = 0; i < k; ++i) basis(double(i) / k, t.b[i].data(), t.d1[i].data(), t.d2[i].data());
  }
  return t;
}

double cross2(Point2 a, Point2 b) {
  return a.x * b.y - a.y * b.x;
}

bool segments_cross(Point2 a, Point2 b, Point2 c, Point2 d) {
  const double d1 = cross2(b - a, c - a), d2 = cross2(b - a, d - a);
  const double d3 = cross2(d - c, a - c), d4 = cross2(d - c, b - c);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
    return true;
  auto on = [](Point2 p, Point2 q, Point2 r, double cr) {  // r on segment pq (collinear)
    return cr == 0 && std::min(p.x, q.x) <= r.x && r.x <= std::max(p.x, q.x) &&
           std::min(p.y, q.y) <= r.y && r.y <= std::max(p.y, q.y);
  };
  return on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4);
}

// Bilinear sample of a cumulative-sum table (w+1 columns, h rows) at pixel coordinates (x, y):
// value, d/dx, d/dy of the interpolant. Outside the image the table is clamped (no intensity).
struct Sample3 {
  double v, dx, dy;
};
inline Sample3 sample_cum(const std::vector<double>& t, int w, int h, double x, double y) {
  double u = x + 0.5;
  bool ux = true, uy = true;
  if (u < 0) u = 0, ux = false;
  if (u > w) u = w, ux = false;
  double v = y;
  if (v < 0) v = 0, uy = false;
  if (v > h - 1) v = h - 1, uy = false;
  int k = std::min(static_cast<int>(u), w - 1);
  int j = std::min(static_cast<int>(v), std::max(h - 2, 0));
  const double fu = u - k, fv = h > 1 ? v - j : 0;
  const int stride = w + 1;
  const double* r0 = &t[static_cast<std::size_t>(j) * stride];
  const double* r1 = h > 1 ? r0 + stride : r0;
  const double a = r0[k] + fu * (r0[k + 1] - r0[k]);
  const double b = r1[k] + fu * (r1[k + 1] - r1[k]);
  Sample3 s;
  s.v = a + fv * (b - a);
  s.dx = ux ? (r0[k + 1] - r0[k]) * (1 - fv) + (r1[k + 1] - r1[k]) * fv : 0;
  s.dy = uy ? b - a : 0;
  return s;
}

inline Sample3 sample_image(const ImageF& im, double x, double y) {
  const int w = im.width, h = im.height;
  bool ux = true, uy = true;
  if (x < 0) x = 0, ux = false;
  if (x > w - 1) x = w - 1, ux = false;
  if (y < 0) y = 0, uy = false;
  if (y > h - 1) y = h - 1, uy = false;
  int i = std::min(static_cast<int>(x), std::max(w - 2, 0));
  int j = std::min(static_cast<int>(y), std::max(h - 2, 0));
  const double fx = x - i, fy = y - j;
  const float* r0 = &im.pixels[static_cast<std::size_t>(j) * w];
  const float* r1 = r0 + w;
  const double a = r0[i] + fx * (r0[i + 1] - r0[i]);
  const double b = r1[i] + fx * (r1[i + 1] - r1[i]);
  Sample3 s;
  s.v = a + fy * (b - a);
  s.dx = ux ? (r0[i + 1] - r0[i]) * (1 - fy) + (r1[i + 1] - r1[i]) * fy : 0;
  s.dy = uy ? b - a : 0;
  return s;
}

}  // namespace

// =============================================================================================
// [SECTION] curve

ClosedBSpline::ClosedBSpline(std::vector<Point2> control_points) : c_(std::move(control_points)) {
  if (c_.size() < 3)
    throw std::invalid_argument("ClosedBSpline: expected at least 3 control points, found " +
                                std::to_string(c_.size()));
}

Point2 ClosedBSpline::eval(double t) const {
  const int m = size();
  const double f = std::floor(t);
  double b[4];
  basis(t - f, b, nullptr, nullptr);
  const int j = wrap(static_cast<int>(f), m);
  Point2 p;
  for (int q = 0; q < 4; ++q) p = p + c_[wrap(j - 1 + q, m)] * b[q];
  return p;
}

Point2 ClosedBSpline::derivative(double t) const {
  const int m = size();
  const double f = std::floor(t);
  double b[4], d[4];
  basis(t - f, b, d, nullptr);
  const int j = wrap(static_cast<int>(f), m);
  Point2 p;
  for (int q = 0; q < 4; ++q) p = p + c_[wrap(j - 1 + q, m)] * d[q];
  return p;
}

Point2 ClosedBSpline::second_derivative(double t) const {
  const int m = size();
  const double f = std::floor(t);
  double b[4], d[4], d2[4];
  basis(t - f, b, d, d2);
  const int j = wrap(static_cast<int>(f), m);
  Point2 p;
  for (int q = 0; q < 4; ++q) p = p + c_[wrap(j - 1 + q, m)] * d2[q];
  return p;
}

std::vector<Point2> ClosedBSpline::sample(int per_span) const {
  const int m = size();
  const BasisTable& bt = basis_table(per_span);
  std::vector<Point2> out(static_cast<std::size_t>(m) * per_span);
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < per_span; ++i) {
      Point2 p;
      for (int q = 0; q < 4; ++q) p = p + c_[wrap(j - 1 + q, m)] * bt.b[i][q];
      out[static_cast<std::size_t>(j) * per_span + i] = p;
    }
  return out;
}

ClosedBSpline ClosedBSpline::fit(const std::vector<Point2>& polygon, int m) {
  if (m < 3)
    throw std::invalid_argument("ClosedBSpline::fit: expected M >= 3, found " + std::to_string(m));
  if (polygon.size() < 3)
    throw std::invalid_argument(
        "ClosedBSpline::fit: expected a polygon of at least 3 points, found " +
        std::to_string(polygon.size()));
  std::vector<Point2> poly = polygon;
  if (signed_area(poly) < 0) std::reverse(poly.begin(), poly.end());
  const int n = std::max(10 * m, 100);
  const std::vector<Point2> pts = resample_closed(poly, n);
  // Normal equations of the least-squares fit, M x M, symmetric positive definite.
  std::vector<double> ata(static_cast<std::size_t>(m) * m, 0.0);
  std::vector<Point2> atb(m);
  for (int i = 0; i < n; ++i) {
    const double t = double(i) * m / n;
    const double f = std::floor(t);
    double b[4];
    basis(t - f, b, nullptr, nullptr);
    int idx[4];
    for (int q = 0; q < 4; ++q) idx[q] = wrap(static_cast<int>(f) - 1 + q, m);
    for (int q = 0; q < 4; ++q) {
      atb[idx[q]] = atb[idx[q]] + pts[i] * b[q];
      for (int r = 0; r < 4; ++r) ata[static_cast<std::size_t>(idx[q]) * m + idx[r]] += b[q] * b[r];
    }
  }
  // Cholesky.
  std::vector<double> l(static_cast<std::size_t>(m) * m, 0.0);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = ata[static_cast<std::size_t>(i) * m + j];
      for (int k = 0; k < j; ++k)
        s -= l[static_cast<std::size_t>(i) * m + k] * l[static_cast<std::size_t>(j) * m + k];
      if (i == j) {
        if (s <= 0) throw std::runtime_error("ClosedBSpline::fit: singular fit");
        l[static_cast<std::size_t>(i) * m + i] = std::sqrt(s);
      } else {
        l[static_cast<std::size_t>(i) * m + j] = s / l[static_cast<std::size_t>(j) * m + j];
      }
    }
  std::vector<Point2> y(m), c(m);
  for (int i = 0; i < m; ++i) {
    Point2 s = atb[i];
    for (int k = 0; k < i; ++k) s = s - y[k] * l[static_cast<std::size_t>(i) * m + k];
    y[i] = s * (1.0 / l[static_cast<std::size_t>(i) * m + i]);
  }
  for (int i = m - 1; i >= 0; --i) {
    Point2 s = y[i];
    for (int k = i + 1; k < m; ++k) s = s - c[k] * l[static_cast<std::size_t>(k) * m + i];
    c[i] = s * (1.0 / l[static_cast<std::size_t>(i) * m + i]);
  }
  return ClosedBSpline(std::move(c));
}

double signed_area(const std::vector<Point2>& p) {
  double a = 0;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) a += cross2(p[i], p[(i + 1) % n]);
  return a / 2;
}

double perimeter(const std::vector<Point2>& p) {
  double l = 0;
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 d = p[(i + 1) % n] - p[i];
    l += std::hypot(d.x, d.y);
  }
  return l;
}

Point2 centroid(const std::vector<Point2>& p) {
  const double a = signed_area(p);
  const std::size_t n = p.size();
  if (n == 0) return {};
  if (std::abs(a) < 1e-12) {
    Point2 s;
    for (const auto& q : p) s = s + q;
    return s * (1.0 / n);
  }
  double cx = 0, cy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 &u = p[i], &v = p[(i + 1) % n];
    const double c = cross2(u, v);
    cx += (u.x + v.x) * c;
    cy += (u.y + v.y) * c;
  }
  return {cx / (6 * a), cy / (6 * a)};
}

bool self_intersects(const std::vector<Point2>& p) {
  const std::size_t n = p.size();
  if (n < 4) return false;
  // Bounding boxes first: most pairs are rejected without the orientation tests.
  for (std::size_t i = 0; i < n; ++i) {
    const Point2 a = p[i], b = p[(i + 1) % n];
    const double ax0 = std::min(a.x, b.x), ax1 = std::max(a.x, b.x);
    const double ay0 = std::min(a.y, b.y), ay1 = std::max(a.y, b.y);
    for (std::size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // adjacent through the closing edge
      const Point2 c = p[j], d = p[(j + 1) % n];
      if (std::max(c.x, d.x) < ax0 || std::min(c.x, d.x) > ax1 || std::max(c.y, d.y) < ay0 ||
          std::min(c.y, d.y) > ay1)
        continue;
      if (segments_cross(a, b, c, d)) return true;
    }
  }
  return false;
}

bool inside_polygon(const std::vector<Point2>& p, Point2 q) {
  bool in = false;
  const std::size_t n = p.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    if ((p[i].y > q.y) != (p[j].y > q.y) &&
        q.x < (p[j].x - p[i].x) * (q.y - p[i].y) / (p[j].y - p[i].y) + p[i].x)
      in = !in;
  }
  return in;
}

std::vector<Point2> resample_closed(const std::vector<Point2>& p, int n) {
  const std::size_t m = p.size();
  std::vector<double> cum(m + 1, 0.0);
  for (std::size_t i = 0; i < m; ++i) {
    const Point2 d = p[(i + 1) % m] - p[i];
    cum[i + 1] = cum[i] + std::hypot(d.x, d.y);
  }
  const double total = cum[m];
  std::vector<Point2> out;
  out.reserve(n);
  if (total <= 0) {
    out.assign(n, p.empty() ? Point2{} : p[0]);
    return out;
  }
  std::size_t seg = 0;
  for (int k = 0; k < n; ++k) {
    const double s = total * k / n;
    while (seg + 1 < m && cum[seg + 1] <= s) ++seg;
    const double len = cum[seg + 1] - cum[seg];
    const double f = len > 0 ? (s - cum[seg]) / len : 0;
    out.push_back(p[seg] + (p[(seg + 1) % m] - p[seg]) * f);
  }
  return out;
}

std::vector<Point2> scale_about_centroid(const std::vector<Point2>& p, double factor) {
  const Point2 c = centroid(p);
  std::vector<Point2> out;
  out.reserve(p.size());
  for (const auto& q : p) out.push_back(c + (q - c) * factor);
  return out;
}

// =============================================================================================
// [SECTION] image

SnakeImage SnakeImage::build(const ImageF& raw, const SnakeImageOptions& o) {
  if (raw.width < 2 || raw.height < 2 ||
      raw.pixels.size() != static_cast<std::size_t>(raw.width) * raw.height)
    throw std::invalid_argument(
        "SnakeImage: expected an image of at least 2x2 pixels with width*height values, found " +
        std::to_string(raw.width) + "x" + std::to_string(raw.height) + " with " +
        std::to_string(raw.pixels.size()) + " values");
  SnakeImage s;
  s.width_ = raw.width;
  s.height_ = raw.height;
  // Percentile normalisation, so that weights mean the same on every scanner.
  std::vector<float> sorted = raw.pixels;
  const auto pct = [&](double q) {
    const std::size_t k = std::min(sorted.size() - 1,
                                   static_cast<std::size_t>(q / 100.0 * (sorted.size() - 1) + 0.5));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    return static_cast<double>(sorted[k]);
  };
  const double lo = pct(o.low_percentile), hi = pct(o.high_percentile);
  s.offset_ = lo;
  s.gain_ = hi > lo ? 1.0 / (hi - lo) : 1.0;
  cv::Mat src(raw.height, raw.width, CV_32F, const_cast<float*>(raw.pixels.data()));
  cv::Mat norm;
  src.convertTo(norm, CV_32F, s.gain_, -lo * s.gain_);
  const int levels = std::max(1, o.levels);
  s.levels_.resize(levels);
  for (int l = 0; l < levels; ++l) {
    Level& lv = s.levels_[l];
    lv.sigma_px = o.sigma_px * std::pow(2.0, l);
    cv::Mat sm, lap;
    if (lv.sigma_px > 0.05)
      cv::GaussianBlur(norm, sm, cv::Size(0, 0), lv.sigma_px, lv.sigma_px, cv::BORDER_REPLICATE);
    else
      sm = norm.clone();
    cv::Laplacian(sm, lap, CV_32F, 1, 1.0, 0.0, cv::BORDER_REPLICATE);
    const int w = raw.width, h = raw.height;
    lv.image.width = lv.laplacian.width = w;
    lv.image.height = lv.laplacian.height = h;
    lv.image.pixels.assign(sm.begin<float>(), sm.end<float>());
    lv.laplacian.pixels.assign(lap.begin<float>(), lap.end<float>());
    lv.cum_image.assign(static_cast<std::size_t>(w + 1) * h, 0.0);
    lv.cum_laplacian.assign(static_cast<std::size_t>(w + 1) * h, 0.0);
    for (int j = 0; j < h; ++j) {
      double a = 0, b = 0;
      double* ci = &lv.cum_image[static_cast<std::size_t>(j) * (w + 1)];
      double* cl = &lv.cum_laplacian[static_cast<std::size_t>(j) * (w + 1)];
      for (int i = 0; i < w; ++i) {
        a += lv.image.at(i, j);
        b += lv.laplacian.at(i, j);
        ci[i + 1] = a;
        cl[i + 1] = b;
      }
    }
  }
  return s;
}

ImageF signed_distance_map(const std::vector<Point2>& polygon, int width, int height) {
  cv::Mat mask = cv::Mat::zeros(height, width, CV_8U);
  constexpr int kShift = 4;
  std::vector<cv::Point> pts;
  pts.reserve(polygon.size());
  for (const auto& p : polygon)
    pts.emplace_back(static_cast<int>(std::lround(p.x * (1 << kShift))),
                     static_cast<int>(std::lround(p.y * (1 << kShift))));
  const cv::Point* pp = pts.data();
  const int np = static_cast<int>(pts.size());
  cv::fillPoly(mask, &pp, &np, 1, cv::Scalar(255), cv::LINE_8, kShift);
  cv::Mat outside, inside, d_out, d_in;
  cv::compare(mask, 0, outside, cv::CMP_EQ);  // 255 outside
  // distanceTransform measures to the nearest zero pixel.
  cv::distanceTransform(outside, d_out, cv::DIST_L2, cv::DIST_MASK_PRECISE);  // outside: to inside
  cv::distanceTransform(mask, d_in, cv::DIST_L2, cv::DIST_MASK_PRECISE);      // inside: to outside
  ImageF out;
  out.width = width;
  out.height = height;
  out.pixels.resize(static_cast<std::size_t>(width) * height);
  for (int j = 0; j < height; ++j)
    for (int i = 0; i < width; ++i) {
      const float o = d_out.at<float>(j, i), n = d_in.at<float>(j, i);
      out.pixels[static_cast<std::size_t>(j) * width + i] = o > 0 ? o - 0.5f : -(n - 0.5f);
    }
  return out;
}

// =============================================================================================
// [SECTION] energy

namespace {
constexpr int kMaxMaps = 6;  // constraint partners per snake
struct SampleState {
  double x, y, px, py, ax, ay;  // r, r', r''
  double s;                     // |r'|
  double qx, qy, qpy;           // offset point and d/dt of its y
  Sample3 fr, fq, hr;           // cum image at r, at q; cum Laplacian at r
  Sample3 sd[kMaxMaps];         // constraint maps at r
};

// Shared by snake_energy and region_integrals: fills the states and the totals.
struct Totals {
  double a_in = 0, i_in = 0, a_out = 0, i_out = 0, phi = 0, len = 0, v1 = 0, v2 = 0, pen = 0;
};
}  // namespace

EnergyTerms snake_energy(const SnakeImage::Level& level, int width, int height,
                         const std::vector<Point2>& c, double sign, const SnakeWeights& wt, int k,
                         const std::vector<ConstraintMap>& maps, double inner_intensity,
                         double inner_area, std::vector<Point2>* grad) {
  const int m = static_cast<int>(c.size());
  const int n = m * k;
  const double dt = 1.0 / k;
  const double d = wt.band_width_px;
  const BasisTable& bt = basis_table(k);
  thread_local std::vector<SampleState> st;
  st.resize(n);
  Totals tot;
  EnergyTerms e;
  const int nmaps = std::min<int>(static_cast<int>(maps.size()), kMaxMaps);
  for (int j = 0; j < m; ++j) {
    const Point2& c0 = c[wrap(j - 1, m)];
    const Point2& c1 = c[j];
    const Point2& c2 = c[wrap(j + 1, m)];
    const Point2& c3 = c[wrap(j + 2, m)];
    for (int i = 0; i < k; ++i) {
      SampleState& q = st[static_cast<std::size_t>(j) * k + i];
      const auto& b = bt.b[i];
      const auto& d1 = bt.d1[i];
      const auto& d2 = bt.d2[i];
      q.x = c0.x * b[0] + c1.x * b[1] + c2.x * b[2] + c3.x * b[3];
      q.y = c0.y * b[0] + c1.y * b[1] + c2.y * b[2] + c3.y * b[3];
      q.px = c0.x * d1[0] + c1.x * d1[1] + c2.x * d1[2] + c3.x * d1[3];
      q.py = c0.y * d1[0] + c1.y * d1[1] + c2.y * d1[2] + c3.y * d1[3];
      q.ax = c0.x * d2[0] + c1.x * d2[1] + c2.x * d2[2] + c3.x * d2[3];
      q.ay = c0.y * d2[0] + c1.y * d2[1] + c2.y * d2[2] + c3.y * d2[3];
      q.s = std::hypot(q.px, q.py);
      if (q.s < 1e-9) {
        e.total = std::numeric_limits<double>::infinity();
        return e;
      }
      const double s3 = q.s * q.s * q.s;
      const double pa = q.px * q.ax + q.py * q.ay;
      const double g = q.ax / q.s - q.px * pa / s3;
      q.qx = q.x + d * q.py / q.s;
      q.qy = q.y - d * q.px / q.s;
      q.qpy = q.py - d * g;
      q.fr = sample_cum(level.cum_image, width, height, q.x, q.y);
      q.fq = sample_cum(level.cum_image, width, height, q.qx, q.qy);
      q.hr = sample_cum(level.cum_laplacian, width, height, q.x, q.y);
      tot.a_in += q.x * q.py * dt;
      tot.i_in += q.fr.v * q.py * dt;
      tot.a_out += q.qx * q.qpy * dt;
      tot.i_out += q.fq.v * q.qpy * dt;
      tot.phi += q.hr.v * q.py * dt;
      tot.len += q.s * dt;
      const double v = q.s * q.s;
      tot.v1 += v;
      tot.v2 += v * v;
      for (int mi = 0; mi < nmaps; ++mi) {
        q.sd[mi] = sample_image(*maps[mi].signed_distance, q.x, q.y);
        const double viol = maps[mi].direction > 0 ? q.sd[mi].v + wt.constraint_margin_px
                                                   : wt.constraint_margin_px - q.sd[mi].v;
        if (viol > 0) tot.pen += viol * viol / n;
      }
    }
  }
  const double ai = tot.a_in - inner_area, ii = tot.i_in - inner_intensity;
  const double bb = tot.a_out - tot.a_in, ib = tot.i_out - tot.i_in;
  e.area = tot.a_in;
  e.length = tot.len;
  // A band much thinner than d * L means the offset curve folds over itself (curvature radius
  // below the band width): refuse such curves rather than trust a meaningless band mean.
  if (ai < 0.5 || tot.len <= 0 || bb < std::max(0.5, 0.5 * d * tot.len)) {
    e.total = std::numeric_limits<double>::infinity();
    return e;
  }
  e.mu_in = ii / ai;
  e.mu_band = ib / bb;
  const double mv = tot.v1 / n, s2 = tot.v2 / n;
  e.region = -sign * (e.mu_in - e.mu_band);
  e.flux = sign * tot.phi / tot.len;
  e.regularity = s2 / (mv * mv) - 1;
  e.constraint = tot.pen;
  e.total = wt.region * e.region + wt.flux * e.flux + wt.regularity * e.regularity +
            wt.constraint * e.constraint;
  if (!grad) return e;

  // d E / d (totals)
  const double dIin = wt.region * (-sign / ai - sign / bb);
  const double dAin = wt.region * (sign * ii / (ai * ai) + sign * ib / (bb * bb));
  const double dIout = wt.region * (sign / bb);
  const double dAout = wt.region * (-sign * ib / (bb * bb));
  const double dPhi = wt.flux * (sign / tot.len);
  const double dLen = wt.flux * (-sign * tot.phi / (tot.len * tot.len));
  const double reg_a = wt.regularity * 2.0 / (n * mv * mv),
               reg_b = wt.regularity * 2.0 * s2 / (n * mv * mv * mv);

  grad->assign(m, Point2{});
  for (int j = 0; j < m; ++j) {
    const int idx[4] = {wrap(j - 1, m), j, wrap(j + 1, m), wrap(j + 2, m)};
    for (int i = 0; i < k; ++i) {
      const SampleState& q = st[static_cast<std::size_t>(j) * k + i];
      const double s = q.s, s3 = s * s * s, s5 = s3 * s * s;
      const double px = q.px, py = q.py, ax = q.ax, ay = q.ay;
      const double pa = px * ax + py * ay;
      // Derivatives of n = (py, -px)/s and g = (P a)_x / s.
      const double nx_px = -py * px / s3, nx_py = px * px / s3;
      const double ny_px = -py * py / s3, ny_py = px * py / s3;
      const double g_px = -2 * ax * px / s3 - pa / s3 + 3 * px * px * pa / s5;
      const double g_py = -ax * py / s3 - px * ay / s3 + 3 * px * py * pa / s5;
      const double g_ax = py * py / s3, g_ay = -px * py / s3;
      double gr_x = 0, gr_y = 0, gp_x = 0, gp_y = 0, ga_x = 0, ga_y = 0;
      // Inside: A_in = sum x py dt, I_in = sum F(r) py dt, Phi = sum H(r) py dt.
      gr_x += (dAin * 1.0 + dIin * q.fr.dx + dPhi * q.hr.dx) * py * dt;
      gr_y += (dIin * q.fr.dy + dPhi * q.hr.dy) * py * dt;
      gp_y += (dAin * q.x + dIin * q.fr.v + dPhi * q.hr.v) * dt;
      // Offset curve: A_out with F = x, I_out with the image table; Phi_q(q) * q'_y.
      {
        const double cx = dAout * 1.0 + dIout * q.fq.dx;  // d/dq of the combined Phi_q
        const double cy = dIout * q.fq.dy;
        const double cv = dAout * q.qx + dIout * q.fq.v;
        gr_x += cx * q.qpy * dt;
        gr_y += cy * q.qpy * dt;
        gp_x += (d * (nx_px * cx + ny_px * cy) * q.qpy + cv * (-d * g_px)) * dt;
        gp_y += (d * (nx_py * cx + ny_py * cy) * q.qpy + cv * (1 - d * g_py)) * dt;
        ga_x += -cv * d * g_ax * dt;
        ga_y += -cv * d * g_ay * dt;
      }
      // Length.
      gp_x += dLen * px / s * dt;
      gp_y += dLen * py / s * dt;
      // Regularity: dE/dv = reg_a v - reg_b, dv/dp = 2p.
      {
        const double dv = reg_a * s * s - reg_b;
        gp_x += dv * 2 * px;
        gp_y += dv * 2 * py;
      }
      // Constraints.
      for (int mi = 0; mi < nmaps; ++mi) {
        const double dir = maps[mi].direction;
        const double viol =
            dir > 0 ? q.sd[mi].v + wt.constraint_margin_px : wt.constraint_margin_px - q.sd[mi].v;
        if (viol > 0) {
          const double f = wt.constraint * 2 * viol / n * dir;
          gr_x += f * q.sd[mi].dx;
          gr_y += f * q.sd[mi].dy;
        }
      }
      const auto& b = bt.b[i];
      const auto& d1 = bt.d1[i];
      const auto& d2 = bt.d2[i];
      for (int t = 0; t < 4; ++t) {
        Point2& gg = (*grad)[idx[t]];
        gg.x += b[t] * gr_x + d1[t] * gp_x + d2[t] * ga_x;
        gg.y += b[t] * gr_y + d1[t] * gp_y + d2[t] * ga_y;
      }
    }
  }
  return e;
}

namespace {
// Inside intensity and area of a curve at a level (for the ring of a containing snake and for
// the polarity of the initial curve).
struct Region {
  double intensity = 0, area = 0, contrast_raw = 0;
};
Region region_of(const SnakeImage::Level& level, int w, int h, const std::vector<Point2>& c,
                 const SnakeWeights& wt, int k, double inner_i, double inner_a) {
  SnakeWeights only = wt;
  only.flux = only.regularity = only.constraint = 0;
  only.region = 1;
  const EnergyTerms e = snake_energy(level, w, h, c, 1.0, only, k, {}, inner_i, inner_a, nullptr);
  Region r;
  r.area = e.area;
  r.intensity = e.mu_in * (e.area - inner_a) + inner_i;
  r.contrast_raw = std::isfinite(e.total) ? e.mu_in - e.mu_band : 0;
  return r;
}

// =============================================================================================
// [SECTION] optimiser

struct OptResult {
  int iterations = 0;
  bool converged = false;
  double energy = 0;
  double moved = 0;  // largest control point displacement over the whole run
};

template <class Eval>
OptResult minimise(std::vector<Point2>& x, const Eval& eval, const SnakeOptions& o) {
  const int m = static_cast<int>(x.size());
  const int nv = 2 * m;
  auto flat = [&](const std::vector<Point2>& v, std::vector<double>& f) {
    f.resize(nv);
    for (int i = 0; i < m; ++i) f[2 * i] = v[i].x, f[2 * i + 1] = v[i].y;
  };
  std::vector<Point2> g, g_new, x_new(m);
  double e = eval(x, &g);
  OptResult r;
  r.energy = e;
  if (!std::isfinite(e)) return r;
  std::deque<std::vector<double>> S, Y;
  std::deque<double> rho;
  std::vector<double> gf, dir(nv), q(nv), alpha(o.lbfgs_memory + 1);
  std::vector<Point2> x0 = x;
  int small_decrease = 0;
  for (int it = 0; it < o.max_iterations; ++it) {
    flat(g, gf);
    // Two-loop recursion.
    q = gf;
    for (int i = static_cast<int>(S.size()) - 1; i >= 0; --i) {
      double a = 0;
      for (int v = 0; v < nv; ++v) a += S[i][v] * q[v];
      a *= rho[i];
      alpha[i] = a;
      for (int v = 0; v < nv; ++v) q[v] -= a * Y[i][v];
    }
    if (!S.empty()) {
      double sy = 0, yy = 0;
      for (int v = 0; v < nv; ++v) sy += S.back()[v] * Y.back()[v], yy += Y.back()[v] * Y.back()[v];
      const double gamma = sy / yy;
      for (auto& v : q) v *= gamma;
    }
    for (int i = 0; i < static_cast<int>(S.size()); ++i) {
      double b = 0;
      for (int v = 0; v < nv; ++v) b += Y[i][v] * q[v];
      b *= rho[i];
      for (int v = 0; v < nv; ++v) q[v] += S[i][v] * (alpha[i] - b);
    }
    double slope = 0;
    for (int v = 0; v < nv; ++v) dir[v] = -q[v], slope += dir[v] * gf[v];
    bool steepest = S.empty();
    if (!(slope < 0)) {
      S.clear(), Y.clear(), rho.clear();
      slope = 0;
      for (int v = 0; v < nv; ++v) dir[v] = -gf[v], slope += dir[v] * gf[v];
      steepest = true;
    }
    double maxmove = 0;
    for (int i = 0; i < m; ++i) maxmove = std::max(maxmove, std::hypot(dir[2 * i], dir[2 * i + 1]));
    if (maxmove <= 0 || !(slope < 0)) {
      r.converged = true;
      break;
    }
    double step = steepest ? std::min(1.0, o.max_step_px) / maxmove : 1.0;
    step = std::min(step, o.max_step_px / maxmove);
    double e_new = e;
    bool accepted = false;
    while (step * maxmove > o.tolerance_px * 0.1) {
      for (int i = 0; i < m; ++i)
        x_new[i] = {x[i].x + step * dir[2 * i], x[i].y + step * dir[2 * i + 1]};
      e_new = eval(x_new, &g_new);
      if (std::isfinite(e_new) && e_new <= e + 1e-4 * step * slope) {
        accepted = true;
        break;
      }
      step *= 0.5;
    }
    r.iterations = it + 1;
    if (!accepted) {
      if (!steepest) {  // retry once from steepest descent
        S.clear(), Y.clear(), rho.clear();
        continue;
      }
      r.converged = true;  // no descent at the resolution of the tolerance: a local minimum
      break;
    }
    std::vector<double> sv(nv), yv(nv), gn;
    flat(g_new, gn);
    double sy = 0;
    for (int i = 0; i < m; ++i) {
      sv[2 * i] = x_new[i].x - x[i].x;
      sv[2 * i + 1] = x_new[i].y - x[i].y;
    }
    for (int v = 0; v < nv; ++v) yv[v] = gn[v] - gf[v], sy += sv[v] * yv[v];
    if (sy > 1e-14) {
      S.push_back(std::move(sv));
      Y.push_back(std::move(yv));
      rho.push_back(1.0 / sy);
      if (static_cast<int>(S.size()) > o.lbfgs_memory)
        S.pop_front(), Y.pop_front(), rho.pop_front();
    }
    const double decrease = e - e_new;
    x.swap(x_new);
    g.swap(g_new);
    e = e_new;
    const double moved = step * maxmove;
    if (decrease <= o.energy_tolerance * std::max(std::abs(e), 1e-3))
      ++small_decrease;
    else
      small_decrease = 0;
    if (moved < o.tolerance_px || small_decrease >= 3) {
      r.converged = true;
      break;
    }
  }
  r.energy = e;
  for (int i = 0; i < m; ++i)
    r.moved = std::max(r.moved, std::hypot(x[i].x - x0[i].x, x[i].y - x0[i].y));
  return r;
}
}  // namespace

// =============================================================================================
// [SECTION] driver

std::vector<SnakeResult> evolve_snakes(const SnakeImage& image, const std::vector<SnakeSpec>& specs,
                                       const SnakeOptions& o) {
  const int ns = static_cast<int>(specs.size());
  const int w = image.width(), h = image.height();
  if (image.levels() == 0) throw std::invalid_argument("evolve_snakes: the snake image is empty");
  if (o.samples_per_span < 2)
    throw std::invalid_argument("evolve_snakes: samples_per_span must be at least 2, found " +
                                std::to_string(o.samples_per_span));
  for (int i = 0; i < ns; ++i) {
    const SnakeSpec& s = specs[i];
    const std::string who =
        "snake " + std::to_string(i) + (s.label.empty() ? "" : " ('" + s.label + "')");
    if (s.control_points.size() < 3)
      throw std::invalid_argument("evolve_snakes: " + who +
                                  ": expected at least 3 control points, found " +
                                  std::to_string(s.control_points.size()));
    if (s.inside_of >= ns || s.inside_of == i || s.inside_of < -1)
      throw std::invalid_argument(
          "evolve_snakes: " + who + ": inside_of must name another snake (0.." +
          std::to_string(ns - 1) + "), found " + std::to_string(s.inside_of));
    for (int j : s.outside_of)
      if (j < 0 || j >= ns || j == i)
        throw std::invalid_argument("evolve_snakes: " + who +
                                    ": outside_of must name other snakes (0.." +
                                    std::to_string(ns - 1) + "), found " + std::to_string(j));
  }
  std::vector<std::vector<Point2>> cur(ns);
  std::vector<SnakeResult> res(ns);
  std::vector<double> sign(ns, 1.0);
  // Orientation: counter-clockwise (positive area) for every snake.
  for (int i = 0; i < ns; ++i) {
    cur[i] = specs[i].control_points;
    if (signed_area(ClosedBSpline(cur[i]).sample(o.samples_per_span)) < 0)
      std::reverse(cur[i].begin(), cur[i].end());
    res[i].label = specs[i].label;
  }
  // Who holds whom (ring regions) and the constraint pairs.
  std::vector<std::vector<int>> inner_of(ns);
  bool coupled = false;
  for (int i = 0; i < ns; ++i) {
    if (specs[i].inside_of >= 0) inner_of[specs[i].inside_of].push_back(i), coupled = true;
    if (!specs[i].outside_of.empty()) coupled = true;
  }
  const int k = o.samples_per_span;
  const auto inner_totals = [&](int i, const SnakeImage::Level& lv, double& ii, double& aa) {
    ii = aa = 0;
    for (int j : inner_of[i]) {
      const Region r = region_of(lv, w, h, cur[j], o.weights, k, 0, 0);
      ii += r.intensity;
      aa += r.area;
    }
  };
  // Polarity from the initial curves at the finest level.
  for (int i = 0; i < ns; ++i) {
    if (specs[i].polarity == Polarity::Bright)
      sign[i] = 1;
    else if (specs[i].polarity == Polarity::Dark)
      sign[i] = -1;
    else {
      double ii, aa;
      inner_totals(i, image.level(0), ii, aa);
      const Region r = region_of(image.level(0), w, h, cur[i], o.weights, k, ii, aa);
      sign[i] = r.contrast_raw >= 0 ? 1 : -1;
    }
    res[i].sign = sign[i];
  }
  std::vector<ImageF> sdf(ns);
  std::vector<bool> sdf_dirty(ns, true);
  std::vector<bool> converged(ns, false);
  for (int l = image.levels() - 1; l >= 0; --l) {
    const SnakeImage::Level& lv = image.level(l);
    const int rounds = coupled ? std::max(1, o.max_rounds) : 1;
    for (int round = 0; round < rounds; ++round) {
      double round_moved = 0;
      for (int i = 0; i < ns; ++i) {
        std::vector<ConstraintMap> maps;
        std::vector<int> partners;
        if (specs[i].inside_of >= 0) partners.push_back(specs[i].inside_of);
        for (int j : specs[i].outside_of) partners.push_back(j);
        for (int j = 0; j < ns; ++j)  // a snake that must stay inside i pushes i outwards
          if (specs[j].inside_of == i) partners.push_back(j);
        for (std::size_t pi = 0; pi < partners.size() && pi < static_cast<std::size_t>(kMaxMaps);
             ++pi) {
          const int j = partners[pi];
          if (sdf_dirty[j]) {
            sdf[j] = signed_distance_map(ClosedBSpline(cur[j]).sample(k), w, h);
            sdf_dirty[j] = false;
          }
          ConstraintMap cm;
          cm.signed_distance = &sdf[j];
          // i inside j: +1; i must contain j, or not overlap j: -1 (stay outside j).
          cm.direction = (specs[i].inside_of == j) ? 1.0 : -1.0;
          maps.push_back(cm);
        }
        double ii, aa;
        inner_totals(i, lv, ii, aa);
        const double sg = sign[i];
        const auto eval = [&](const std::vector<Point2>& x, std::vector<Point2>* g) {
          return snake_energy(lv, w, h, x, sg, o.weights, k, maps, ii, aa, g).total;
        };
        const OptResult r = minimise(cur[i], eval, o);
        res[i].iterations += r.iterations;
        if (l == 0) converged[i] = r.converged;
        round_moved = std::max(round_moved, r.moved);
        if (r.moved > 0) sdf_dirty[i] = true;
      }
      if (round_moved < o.tolerance_px) break;
    }
  }
  // Results and flags at the finest level.
  for (int i = 0; i < ns; ++i) {
    SnakeResult& r = res[i];
    r.control_points = cur[i];
    r.samples = ClosedBSpline(cur[i]).sample(k);
    r.converged = converged[i];
    double ii, aa;
    inner_totals(i, image.level(0), ii, aa);
    const EnergyTerms e =
        snake_energy(image.level(0), w, h, cur[i], sign[i], o.weights, k, {}, ii, aa, nullptr);
    r.energy = e.total;
    r.contrast = std::isfinite(e.total) ? sign[i] * (e.mu_in - e.mu_band) : 0;
    if (std::isfinite(e.total) && image.gain() != 0) {
      r.mean_inside = e.mu_in / image.gain() + image.offset();
      r.mean_band = e.mu_band / image.gain() + image.offset();
    }
    r.area_px = signed_area(r.samples);
    for (const auto& p : r.samples)
      if (p.x < -0.5 || p.y < -0.5 || p.x > w - 0.5 || p.y > h - 0.5) {
        r.left_image = true;
        break;
      }
    r.collapsed = !(r.area_px >= o.min_area_px);
    r.self_intersecting = self_intersects(r.samples);
    std::string note;
    auto add = [&](const std::string& s) { note += (note.empty() ? "" : "; ") + s; };
    if (r.left_image) add("left the image");
    if (r.collapsed) add("collapsed (area " + std::to_string(r.area_px) + " px^2)");
    if (r.self_intersecting) add("self-intersects");
    if (!r.converged)
      add("not converged within " + std::to_string(o.max_iterations) + " iterations");
    r.note = note;
  }
  return res;
}

}  // namespace cathflow::snake
