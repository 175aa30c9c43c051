// nodes/meshing/contour_filter.cpp — slice-plane contour geometry and the volume-preserving 1-D
// Gaussian contour filter (see contour_filter.hpp for the contract).
#include "nodes/meshing/contour_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

namespace cathflow::meshing {

PlaneFrame PlaneFrame::from_normal(const Vec3& normal) {
  PlaneFrame f;
  f.n = normalized(normal);
  // Seed u with the coordinate axis least aligned with n, then Gram-Schmidt.
  const double ax = std::abs(f.n.x), ay = std::abs(f.n.y), az = std::abs(f.n.z);
  Vec3 seed = (ax <= ay && ax <= az) ? Vec3{1, 0, 0} : (ay <= az ? Vec3{0, 1, 0} : Vec3{0, 0, 1});
  f.u = normalized(seed - f.n * dot(seed, f.n));
  f.v = cross(f.n, f.u);
  return f;
}

const std::vector<Vec3>& contour_points(const Contour& c) {
  return c.samples.size() >= 3 ? c.samples : c.control_points;
}

double polygon_area(const std::vector<Vec3>& pts, const PlaneFrame& f) {
  const std::size_t n = pts.size();
  if (n < 3) return 0;
  // Relative to the first point, for accuracy far from the origin.
  const double x0 = f.x(pts[0]), y0 = f.y(pts[0]);
  double a = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& p = pts[i];
    const Vec3& q = pts[(i + 1) % n];
    a += (f.x(p) - x0) * (f.y(q) - y0) - (f.x(q) - x0) * (f.y(p) - y0);
  }
  return 0.5 * a;
}

Vec3 polygon_centroid(const std::vector<Vec3>& pts, const PlaneFrame& f, const Vec3& plane_point) {
  const std::size_t n = pts.size();
  const double h = f.height(plane_point);
  if (n == 0) return plane_point;
  const double x0 = f.x(pts[0]), y0 = f.y(pts[0]);
  double a = 0, cx = 0, cy = 0, mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double px = f.x(pts[i]) - x0, py = f.y(pts[i]) - y0;
    const double qx = f.x(pts[(i + 1) % n]) - x0, qy = f.y(pts[(i + 1) % n]) - y0;
    const double w = px * qy - qx * py;
    a += w;
    cx += (px + qx) * w;
    cy += (py + qy) * w;
    mx += px;
    my += py;
  }
  if (std::abs(a) < 1e-300) return f.point(x0 + mx / n, y0 + my / n, h);
  return f.point(x0 + cx / (3 * a), y0 + cy / (3 * a), h);
}

bool inside_polygon(const std::vector<Vec3>& pts, const PlaneFrame& f, double x, double y) {
  bool in = false;
  const std::size_t n = pts.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const double xi = f.x(pts[i]), yi = f.y(pts[i]);
    const double xj = f.x(pts[j]), yj = f.y(pts[j]);
    if ((yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi) in = !in;
  }
  return in;
}

std::vector<int> nesting_depths(const ContourSlice& s, const PlaneFrame& f) {
  std::vector<int> d(s.contours.size(), 0);
  for (std::size_t i = 0; i < s.contours.size(); ++i) {
    const auto& pi = contour_points(s.contours[i]);
    if (pi.empty()) continue;
    for (std::size_t j = 0; j < s.contours.size(); ++j)
      if (j != i && inside_polygon(contour_points(s.contours[j]), f, f.x(pi[0]), f.y(pi[0])))
        ++d[i];
  }
  return d;
}

double slice_area(const ContourSlice& s, const PlaneFrame& f) {
  const auto depth = nesting_depths(s, f);
  double a = 0;
  for (std::size_t i = 0; i < s.contours.size(); ++i) {
    const double ai = std::abs(polygon_area(contour_points(s.contours[i]), f));
    a += depth[i] % 2 == 0 ? ai : -ai;
  }
  return a;
}

PlaneFrame stack_frame(const ContourStack& s) {
  if (s.slices.empty()) throw std::invalid_argument("the contour stack has no slice");
  const Vec3 n0 = s.slices[0].normal;
  if (!(norm(n0) > 0))
    throw std::invalid_argument("slice " + std::to_string(s.slices[0].slice_index) +
                                ": the slice normal is zero");
  PlaneFrame f = PlaneFrame::from_normal(n0);
  for (const auto& sl : s.slices) {
    if (!(norm(sl.normal) > 0))
      throw std::invalid_argument("slice " + std::to_string(sl.slice_index) +
                                  ": the slice normal is zero");
    const Vec3 n = normalized(sl.normal);
    if (norm(cross(n, f.n)) > 1e-6)
      throw std::invalid_argument("slice " + std::to_string(sl.slice_index) + ": its normal (" +
                                  std::to_string(n.x) + ", " + std::to_string(n.y) + ", " +
                                  std::to_string(n.z) + ") is not parallel to the first slice's (" +
                                  std::to_string(f.n.x) + ", " + std::to_string(f.n.y) + ", " +
                                  std::to_string(f.n.z) + "); expected parallel slices");
  }
  return f;
}

namespace {

std::vector<double> slab_thickness(const ContourStack& s, const PlaneFrame& f) {
  const std::size_t n = s.slices.size();
  std::vector<std::pair<double, std::size_t>> h;
  for (std::size_t i = 0; i < n; ++i) h.push_back({f.height(s.slices[i].origin), i});
  std::sort(h.begin(), h.end());
  std::vector<double> t(n, 1.0);
  if (n < 2) return t;
  for (std::size_t r = 0; r < n; ++r) {
    const double below = r > 0 ? h[r].first - h[r - 1].first : h[1].first - h[0].first;
    const double above = r + 1 < n ? h[r + 1].first - h[r].first : h[n - 1].first - h[n - 2].first;
    t[h[r].second] = 0.5 * (below + above);
  }
  return t;
}

std::string where(const ContourSlice& s, std::size_t c) {
  return "slice " + std::to_string(s.slice_index) + " contour " + std::to_string(c) + " ('" +
         s.contours[c].label + "')";
}

struct Seg2 {
  double ax, ay, bx, by;
};

/// In-plane segments of the neighbour contours that a contour of `label` may snap to.
std::vector<Seg2> neighbour_segments(const ContourSlice* s, const PlaneFrame& f,
                                     const std::string& label, bool match_labels, bool control) {
  std::vector<Seg2> segs;
  if (!s) return segs;
  for (const auto& c : s->contours) {
    if (c.flagged || (match_labels && c.label != label)) continue;
    const auto& p = control ? c.control_points : contour_points(c);
    const std::size_t n = p.size();
    if (n < 2) continue;
    for (std::size_t i = 0; i < n; ++i)
      segs.push_back({f.x(p[i]), f.y(p[i]), f.x(p[(i + 1) % n]), f.y(p[(i + 1) % n])});
  }
  return segs;
}

void nearest_on_segments(const std::vector<Seg2>& segs, double x, double y, double& nx,
                         double& ny) {
  double best = std::numeric_limits<double>::infinity();
  for (const Seg2& s : segs) {
    const double dx = s.bx - s.ax, dy = s.by - s.ay;
    const double l2 = dx * dx + dy * dy;
    double t = l2 > 0 ? ((x - s.ax) * dx + (y - s.ay) * dy) / l2 : 0;
    t = std::clamp(t, 0.0, 1.0);
    const double px = s.ax + t * dx, py = s.ay + t * dy;
    const double d = (px - x) * (px - x) + (py - y) * (py - y);
    if (d < best) best = d, nx = px, ny = py;
  }
}

/// One smoothing pass over one point set of one contour, reading only `prev`.
std::size_t smooth_points(const std::vector<Vec3>& pts, const std::vector<Seg2>& up,
                          const std::vector<Seg2>& lo, const PlaneFrame& f, double h,
                          std::vector<Vec3>& out) {
  out = pts;
  if (up.empty() || lo.empty()) return 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double x = f.x(pts[i]), y = f.y(pts[i]);
    double ux = x, uy = y, lx = x, ly = y;
    nearest_on_segments(up, x, y, ux, uy);
    nearest_on_segments(lo, x, y, lx, ly);
    // 0.25 P_u + 0.5 P_c + 0.25 P_l, in the slice plane (height h).
    out[i] = f.point(0.25 * ux + 0.5 * x + 0.25 * lx, 0.25 * uy + 0.5 * y + 0.25 * ly, h);
  }
  return pts.size();
}

void scale_about(std::vector<Vec3>& pts, const Vec3& c, double s) {
  for (Vec3& p : pts) p = c + (p - c) * s;
}

}  // namespace

double stack_volume_mm3(const ContourStack& s) {
  if (s.slices.empty()) return 0;
  const PlaneFrame f = stack_frame(s);
  const auto t = slab_thickness(s, f);
  double v = 0;
  for (std::size_t i = 0; i < s.slices.size(); ++i) v += slice_area(s.slices[i], f) * t[i];
  return v;
}

ContourStack gaussian_contour_filter(const ContourStack& in, const ContourFilterOptions& opt,
                                     ContourFilterReport* report) {
  if (opt.iterations < 0)
    throw std::invalid_argument("iterations: expected >= 0, found " +
                                std::to_string(opt.iterations));
  ContourStack cur = in;
  ContourFilterReport rep;
  if (cur.slices.empty()) {
    if (report) *report = rep;
    return cur;
  }
  const PlaneFrame f = stack_frame(cur);
  for (const auto& sl : cur.slices)
    for (std::size_t c = 0; c < sl.contours.size(); ++c) {
      const auto& p = contour_points(sl.contours[c]);
      if (p.size() < 3)
        throw std::invalid_argument(where(sl, c) + ": expected at least 3 points, found " +
                                    std::to_string(p.size()));
      if (!(std::abs(polygon_area(p, f)) > 0))
        throw std::invalid_argument(where(sl, c) + ": the contour has zero area");
    }
  std::map<int, std::size_t> by_index;
  for (std::size_t i = 0; i < cur.slices.size(); ++i) {
    if (!by_index.emplace(cur.slices[i].slice_index, i).second)
      throw std::invalid_argument("slice index " + std::to_string(cur.slices[i].slice_index) +
                                  " occurs twice in the stack");
  }
  auto slice_at = [&](int k) -> const ContourSlice* {
    auto it = by_index.find(k);
    return it == by_index.end() ? nullptr : &cur.slices[it->second];
  };
  const double v0 = stack_volume_mm3(cur);
  rep.volume_before_mm3 = v0;
  // Reference areas for the per-contour mode.
  std::vector<std::vector<double>> a0(cur.slices.size());
  for (std::size_t i = 0; i < cur.slices.size(); ++i)
    for (const auto& c : cur.slices[i].contours)
      a0[i].push_back(std::abs(polygon_area(contour_points(c), f)));

  for (int it = 0; it < opt.iterations; ++it) {
    ContourStack next = cur;
    for (std::size_t i = 0; i < cur.slices.size(); ++i) {
      const ContourSlice& sl = cur.slices[i];
      const ContourSlice* above = slice_at(sl.slice_index + 1);
      const ContourSlice* below = slice_at(sl.slice_index - 1);
      const double h = f.height(sl.origin);
      for (std::size_t c = 0; c < sl.contours.size(); ++c) {
        const Contour& ct = sl.contours[c];
        Contour& nc = next.slices[i].contours[c];
        if (ct.flagged) continue;
        const bool geom_is_samples = ct.samples.size() >= 3;
        const auto up = neighbour_segments(above, f, ct.label, opt.match_labels, false);
        const auto lo = neighbour_segments(below, f, ct.label, opt.match_labels, false);
        std::vector<Vec3> moved;
        const std::size_t m = smooth_points(contour_points(ct), up, lo, f, h, moved);
        if (m)
          rep.moved_points += m;
        else
          rep.fixed_points += contour_points(ct).size();
        (geom_is_samples ? nc.samples : nc.control_points) = std::move(moved);
        if (geom_is_samples && !ct.control_points.empty()) {
          const auto cu = neighbour_segments(above, f, ct.label, opt.match_labels, true);
          const auto cl = neighbour_segments(below, f, ct.label, opt.match_labels, true);
          smooth_points(ct.control_points, cu, cl, f, h, nc.control_points);
        }
      }
    }
    double beta = 1;
    if (opt.volume == VolumeMode::Stack) {
      const double vn = stack_volume_mm3(next);
      if (!(vn > 0))
        throw std::runtime_error("iteration " + std::to_string(it + 1) +
                                 ": the stack volume became " + std::to_string(vn) +
                                 " mm^3; cannot preserve the volume");
      beta = std::sqrt(v0 / vn);
    }
    if (opt.volume != VolumeMode::None) {
      for (std::size_t i = 0; i < next.slices.size(); ++i) {
        ContourSlice& sl = next.slices[i];
        for (std::size_t c = 0; c < sl.contours.size(); ++c) {
          Contour& ct = sl.contours[c];
          const bool geom_is_samples = ct.samples.size() >= 3;
          auto& g = geom_is_samples ? ct.samples : ct.control_points;
          double s = beta;
          if (opt.volume == VolumeMode::PerContour) {
            const double an = std::abs(polygon_area(g, f));
            if (!(an > 0))
              throw std::runtime_error(where(sl, c) + ": the contour collapsed at iteration " +
                                       std::to_string(it + 1));
            s = std::sqrt(a0[i][c] / an);
          }
          const Vec3 centre = polygon_centroid(g, f, sl.origin);
          scale_about(g, centre, s);
          if (geom_is_samples) scale_about(ct.control_points, centre, s);
        }
      }
    }
    rep.beta.push_back(beta);
    cur = std::move(next);
  }
  rep.volume_after_mm3 = stack_volume_mm3(cur);
  if (report) *report = rep;
  return cur;
}

}  // namespace cathflow::meshing
