// nodes/meshing/mesh_analysis.cpp — topology, angles and surface sampling (mesh_analysis.hpp).
#include "nodes/meshing/mesh_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_map>

#include "nodes/meshing/marching_cubes.hpp"

namespace cathflow::meshing {

Topology analyse_topology(const Mesh& m) {
  Topology t;
  const std::size_t nv = m.vertices.size(), nt = m.triangles.size();
  // Directed edge counts keyed by (min, max) with a direction tally.
  struct EdgeUse {
    std::uint32_t forward = 0, backward = 0;  // traversed min->max, max->min
    std::uint32_t first_tri = 0;
  };
  std::unordered_map<std::uint64_t, EdgeUse> edges;
  edges.reserve(nt * 2);
  std::vector<std::uint32_t> parent(nt);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  std::vector<char> used(nv, 0);
  for (std::uint32_t ti = 0; ti < nt; ++ti) {
    const auto& tr = m.triangles[ti];
    if (tr[0] == tr[1] || tr[1] == tr[2] || tr[0] == tr[2]) ++t.degenerate_triangles;
    for (int a = 0; a < 3; ++a) {
      if (tr[a] < nv) used[tr[a]] = 1;
      const std::uint32_t u = tr[a], v = tr[(a + 1) % 3];
      if (u == v) continue;
      const std::uint64_t key = (std::uint64_t(std::min(u, v)) << 32) | std::max(u, v);
      auto [it, fresh] = edges.try_emplace(key);
      if (fresh)
        it->second.first_tri = ti;
      else {
        const std::uint32_t a_root = find(ti), b_root = find(it->second.first_tri);
        if (a_root != b_root) parent[std::max(a_root, b_root)] = std::min(a_root, b_root);
      }
      (u < v ? it->second.forward : it->second.backward)++;
    }
  }
  for (const auto& [key, e] : edges) {
    const std::uint32_t n = e.forward + e.backward;
    if (n == 1) ++t.boundary_edges;
    if (n > 2) ++t.nonmanifold_edges;
    if (n == 2 && e.forward != 1) ++t.misoriented_edges;
  }
  for (std::uint32_t ti = 0; ti < nt; ++ti)
    if (find(ti) == ti) ++t.components;
  for (std::size_t v = 0; v < nv; ++v)
    if (!used[v]) ++t.unused_vertices;
  // Vertex manifoldness: the link of each vertex (opposite edges of its triangles) must form a
  // single path or cycle. Count link components with a small union-find per vertex.
  std::vector<std::vector<std::uint32_t>> vt(nv);
  for (std::uint32_t ti = 0; ti < nt; ++ti)
    for (auto v : m.triangles[ti])
      if (v < nv) vt[v].push_back(ti);
  std::unordered_map<std::uint32_t, std::uint32_t> lp;
  for (std::size_t v = 0; v < nv; ++v) {
    if (vt[v].size() < 2) continue;
    lp.clear();
    std::function<std::uint32_t(std::uint32_t)> lf = [&](std::uint32_t a) -> std::uint32_t {
      auto it = lp.find(a);
      if (it == lp.end()) {
        lp[a] = a;
        return a;
      }
      if (it->second == a) return a;
      const std::uint32_t r = lf(it->second);
      lp[a] = r;
      return r;
    };
    for (auto ti : vt[v]) {
      const auto& tr = m.triangles[ti];
      std::uint32_t o[2];
      int n = 0;
      for (auto w : tr)
        if (w != v && n < 2) o[n++] = w;
      if (n < 2) continue;
      const std::uint32_t ra = lf(o[0]), rb = lf(o[1]);
      if (ra != rb) lp[ra] = rb;
    }
    std::size_t roots = 0;
    for (const auto& [k, p] : lp)
      if (lf(k) == k) ++roots;
    if (roots > 1) ++t.nonmanifold_vertices;
  }
  return t;
}

AngleStats angle_stats(const Mesh& m) {
  AngleStats s;
  if (m.triangles.empty()) return s;
  s.min_deg = 180;
  double sum_min = 0;
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  for (const auto& t : m.triangles) {
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    auto angle = [&](const Vec3& p, const Vec3& q, const Vec3& r) {
      const Vec3 u = q - p, v = r - p;
      const double nu = norm(u), nv = norm(v);
      if (nu == 0 || nv == 0) return 0.0;
      return std::acos(std::clamp(dot(u, v) / (nu * nv), -1.0, 1.0)) * kDeg;
    };
    const double A = angle(a, b, c), B = angle(b, c, a), C = angle(c, a, b);
    const double lo = std::min({A, B, C}), hi = std::max({A, B, C});
    s.min_deg = std::min(s.min_deg, lo);
    s.max_deg = std::max(s.max_deg, hi);
    sum_min += lo;
    s.min_angle_histogram[std::min<std::size_t>(5, static_cast<std::size_t>(lo / 10))]++;
    if (lo < 25) ++s.below_25;
  }
  s.mean_min_deg = sum_min / m.triangles.size();
  return s;
}

SurfaceSamples sample_surface(const Mesh& m, double per_mm2, std::uint64_t seed) {
  SurfaceSamples s;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  // Vertices stand for a third of the area of their triangles.
  std::vector<double> vertex_area(m.vertices.size(), 0.0);
  double total = 0;
  std::vector<double> tri_area(m.triangles.size());
  for (std::size_t n = 0; n < m.triangles.size(); ++n) {
    const auto& t = m.triangles[n];
    const Vec3& a = m.vertices[t[0]];
    tri_area[n] = 0.5 * norm(cross(m.vertices[t[1]] - a, m.vertices[t[2]] - a));
    total += tri_area[n];
  }
  const bool with_interior = per_mm2 > 0;
  for (std::size_t n = 0; n < m.triangles.size(); ++n) {
    const auto& t = m.triangles[n];
    const double share = with_interior ? 0.25 : 1.0 / 3.0;  // vertices' share of the area
    for (auto v : t) vertex_area[v] += tri_area[n] * share;
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    if (!with_interior) continue;
    // The rest: the centroid plus random points, about per_mm2 per mm^2.
    const double expected = tri_area[n] * per_mm2;
    int k = static_cast<int>(expected);
    if (u01(rng) < expected - k) ++k;
    const double rest = tri_area[n] * (1 - 3 * share);
    s.points.push_back((a + b + c) / 3.0);
    s.weights.push_back(rest / (k + 1));
    for (int q = 0; q < k; ++q) {
      double r1 = u01(rng), r2 = u01(rng);
      if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
      s.points.push_back(a + (b - a) * r1 + (c - a) * r2);
      s.weights.push_back(rest / (k + 1));
    }
  }
  for (std::size_t v = 0; v < m.vertices.size(); ++v)
    if (vertex_area[v] > 0) {
      s.points.push_back(m.vertices[v]);
      s.weights.push_back(vertex_area[v]);
    }
  (void)total;
  return s;
}

DistanceSummary summarise(const std::vector<double>& d, const std::vector<double>& w) {
  DistanceSummary s;
  s.samples = d.size();
  double sw = 0, sum = 0, sum2 = 0;
  for (std::size_t n = 0; n < d.size(); ++n) {
    const double wn = n < w.size() ? w[n] : 1.0;
    sw += wn;
    sum += wn * d[n];
    sum2 += wn * d[n] * d[n];
    s.max = std::max(s.max, d[n]);
  }
  if (sw > 0) {
    s.mean = sum / sw;
    s.rms = std::sqrt(sum2 / sw);
  }
  return s;
}

DistanceSummary distance_to_function(const SurfaceSamples& s,
                                     const std::function<double(const Vec3&)>& distance) {
  std::vector<double> d(s.points.size());
  for (std::size_t n = 0; n < d.size(); ++n) d[n] = distance(s.points[n]);
  return summarise(d, s.weights);
}

Mesh transformed(const Mesh& m, const Mat4& map) {
  Mesh r = m;
  for (auto& v : r.vertices) v = map.transform_point(v);
  if (linear_determinant(map) < 0)
    for (auto& t : r.triangles) std::swap(t[1], t[2]);
  return r;
}

}  // namespace cathflow::meshing
