// nodes/meshing/serial_sections_cgal.cpp — the CGAL translation unit behind
// serial_sections.hpp: per-slice constrained (conforming Gabriel) Delaunay triangulations with
// nesting parity, per-pair Delaunay tetrahedrisations classified by Boissonnat's rule, medial
// points for non-corresponding contours, extruded and capped ends. See the header for the method.
//
// Sections: [slices] CDT per slice · [pairs] tetrahedra of two slices · [ends] extrusion and caps
// · [driver] serial_section_surface.
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_conformer_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <list>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include "nodes/meshing/contour_filter.hpp"
#include "nodes/meshing/serial_sections.hpp"

namespace cathflow::meshing {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using P2 = K::Point_2;
using P3 = K::Point_3;

struct FaceInfo {
  int nesting = -1;
  bool inside() const { return nesting % 2 == 1; }
};
using Vb2 = CGAL::Triangulation_vertex_base_with_info_2<int, K>;
using Fbi = CGAL::Triangulation_face_base_with_info_2<FaceInfo, K>;
using Fb2 = CGAL::Constrained_triangulation_face_base_2<K, Fbi>;
using Tds2 = CGAL::Triangulation_data_structure_2<Vb2, Fb2>;
using CDT = CGAL::Constrained_Delaunay_triangulation_2<K, Tds2, CGAL::Exact_predicates_tag>;
using FaceH = CDT::Face_handle;

using Vb3 = CGAL::Triangulation_vertex_base_with_info_3<int, K>;
using Cb3 = CGAL::Delaunay_triangulation_cell_base_3<K>;
using Cbi = CGAL::Triangulation_cell_base_with_info_3<signed char, K, Cb3>;
using Tds3 = CGAL::Triangulation_data_structure_3<Vb3, Cbi>;
using DT3 = CGAL::Delaunay_triangulation_3<K, Tds3>;

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t(a) << 32) | b;
}

// ---------------------------------------------------------------------------------------------
// [slices]

struct Polygon2 {
  std::vector<P2> pts;
  int depth = 0;  // contours of the slice containing it: even = outer boundary, odd = hole
  std::string label;
  std::vector<P2> skeleton;  // medial points, computed on demand
  bool skeleton_done = false;
};

bool in_polygon(const std::vector<P2>& poly, double x, double y) {
  bool in = false;
  const std::size_t n = poly.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const double xi = poly[i].x(), yi = poly[i].y(), xj = poly[j].x(), yj = poly[j].y();
    if ((yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi) in = !in;
  }
  return in;
}

struct Slice {
  int slice_index = 0;
  double h = 0;
  CDT cdt;
  std::vector<P2> pts;                            // local index -> point (the CDT's vertices)
  std::vector<int> vpoly;                         // local index -> the polygon it lies on
  std::uint32_t gid0 = 0;                         // global vertex id of local point 0
  std::unordered_set<std::uint64_t> constrained;  // global ids of contour sub-edges
  struct Seg {
    P2 a, b;
  };
  std::vector<Seg> segs;                                          // contour sub-edges
  std::vector<std::array<std::uint32_t, 3>> inside_faces;         // local ids, counter-clockwise
  std::vector<std::pair<std::uint32_t, std::uint32_t>> boundary;  // local, region on the left
  std::vector<Polygon2> polys;
  std::size_t input_points = 0;
  mutable FaceH hint;

  bool inside(const P2& p) const {
    CDT::Locate_type lt;
    int li;
    const FaceH f = cdt.locate(p, lt, li, hint);
    if (f == FaceH() || cdt.is_infinite(f)) return false;
    hint = f;
    return f->info().inside();
  }
  bool is_constrained(std::uint32_t g1, std::uint32_t g2) const {
    return constrained.count(edge_key(g1, g2)) > 0;
  }
  /// Whether p lies strictly inside the diametral circle of a contour sub-edge, or on a point.
  bool breaks_gabriel(const P2& p) const {
    for (const Seg& s : segs) {
      const double mx = 0.5 * (s.a.x() + s.b.x()), my = 0.5 * (s.a.y() + s.b.y());
      const double r2 = 0.25 * CGAL::squared_distance(s.a, s.b);
      const double d2 = (p.x() - mx) * (p.x() - mx) + (p.y() - my) * (p.y() - my);
      if (d2 <= r2 * (1 + 1e-9)) return true;
    }
    return false;
  }
};

void mark_region(CDT& cdt, FaceH start, int level, std::list<CDT::Edge>& border) {
  if (start->info().nesting != -1) return;
  std::list<FaceH> queue{start};
  while (!queue.empty()) {
    FaceH f = queue.front();
    queue.pop_front();
    if (f->info().nesting != -1) continue;
    f->info().nesting = level;
    for (int i = 0; i < 3; ++i) {
      const CDT::Edge e(f, i);
      FaceH n = f->neighbor(i);
      if (n->info().nesting != -1) continue;
      if (cdt.is_constrained(e))
        border.push_back(e);
      else
        queue.push_back(n);
    }
  }
}

/// Nesting levels of all faces: 0 outside everything, +1 for each contour crossed.
void mark_nesting(CDT& cdt) {
  for (FaceH f : cdt.all_face_handles()) f->info().nesting = -1;
  std::list<CDT::Edge> border;
  mark_region(cdt, cdt.infinite_face(), 0, border);
  while (!border.empty()) {
    const CDT::Edge e = border.front();
    border.pop_front();
    FaceH n = e.first->neighbor(e.second);
    if (n->info().nesting == -1) mark_region(cdt, n, e.first->info().nesting + 1, border);
  }
}

/// The slice's contours as 2-D polygons (duplicate consecutive points removed).
std::vector<Polygon2> slice_polygons(const ContourSlice& s, const PlaneFrame& f,
                                     const SerialSectionOptions& opt, SerialSectionReport& rep) {
  std::vector<Polygon2> polys;
  const double h = f.height(s.origin);
  for (std::size_t c = 0; c < s.contours.size(); ++c) {
    const Contour& ct = s.contours[c];
    const std::string where = "slice " + std::to_string(s.slice_index) + " contour " +
                              std::to_string(c) + " ('" + ct.label + "')";
    if (opt.skip_flagged && ct.flagged) {
      ++rep.skipped_contours;
      rep.notes.push_back(where + ": flagged by the segmentation, skipped");
      continue;
    }
    Polygon2 p;
    p.label = ct.label;
    const auto& src = contour_points(ct);
    for (std::size_t i = 0; i < src.size(); ++i) {
      const double off = f.height(src[i]) - h;
      if (!std::isfinite(off) || !std::isfinite(src[i].x) || !std::isfinite(src[i].y))
        throw std::invalid_argument(where + ": point " + std::to_string(i) + " is not finite");
      if (std::abs(off) > 1e-3)
        throw std::invalid_argument(where + ": point " + std::to_string(i) + " lies " +
                                    std::to_string(off) +
                                    " mm off the slice plane; expected points on the plane of "
                                    "the slice's origin and normal");
      const P2 q(f.x(src[i]), f.y(src[i]));
      if (!p.pts.empty() && p.pts.back() == q) continue;
      p.pts.push_back(q);
    }
    while (p.pts.size() > 1 && p.pts.front() == p.pts.back()) p.pts.pop_back();
    if (p.pts.size() < 3) {
      ++rep.skipped_contours;
      rep.notes.push_back(where + ": fewer than 3 distinct points, skipped");
      continue;
    }
    polys.push_back(std::move(p));
  }
  for (std::size_t i = 0; i < polys.size(); ++i)
    for (std::size_t j = 0; j < polys.size(); ++j)
      if (i != j && in_polygon(polys[j].pts, polys[i].pts[0].x(), polys[i].pts[0].y()))
        ++polys[i].depth;
  return polys;
}

void build_slice(Slice& s, std::vector<Polygon2> polys, std::uint32_t gid0,
                 SerialSectionReport& rep) {
  s.polys = std::move(polys);
  s.gid0 = gid0;
  for (const auto& p : s.polys) {
    s.cdt.insert_constraint(p.pts.begin(), p.pts.end(), true);
    s.input_points += p.pts.size();
  }
  CGAL::make_conforming_Gabriel_2(s.cdt);
  mark_nesting(s.cdt);
  std::uint32_t n = 0;
  for (auto v = s.cdt.finite_vertices_begin(); v != s.cdt.finite_vertices_end(); ++v) {
    v->info() = static_cast<int>(n++);
    s.pts.push_back(v->point());
    // The polygon whose boundary it lies on (input points and points added on edges alike).
    int best = 0;
    double bd = std::numeric_limits<double>::infinity();
    for (std::size_t pi = 0; pi < s.polys.size() && bd > 0; ++pi) {
      const auto& q = s.polys[pi].pts;
      for (std::size_t i = 0; i < q.size(); ++i) {
        const double d =
            CGAL::squared_distance(v->point(), K::Segment_2(q[i], q[(i + 1) % q.size()]));
        if (d < bd) bd = d, best = static_cast<int>(pi);
      }
    }
    s.vpoly.push_back(best);
  }
  if (s.pts.size() > s.input_points) rep.conforming_points += s.pts.size() - s.input_points;
  for (auto e = s.cdt.finite_edges_begin(); e != s.cdt.finite_edges_end(); ++e) {
    if (!s.cdt.is_constrained(*e)) continue;
    const auto va = e->first->vertex(CDT::cw(e->second));
    const auto vb = e->first->vertex(CDT::ccw(e->second));
    s.constrained.insert(edge_key(gid0 + va->info(), gid0 + vb->info()));
    s.segs.push_back({va->point(), vb->point()});
  }
  for (auto f = s.cdt.finite_faces_begin(); f != s.cdt.finite_faces_end(); ++f) {
    if (!f->info().inside()) continue;
    s.inside_faces.push_back({std::uint32_t(f->vertex(0)->info()),
                              std::uint32_t(f->vertex(1)->info()),
                              std::uint32_t(f->vertex(2)->info())});
    for (int i = 0; i < 3; ++i) {
      const FaceH nb = f->neighbor(i);
      if (!s.cdt.is_constrained(CDT::Edge(f, i))) continue;
      if (!s.cdt.is_infinite(nb) && nb->info().inside()) continue;
      // The edge opposite vertex i runs ccw(i) -> cw(i) with this face on its left.
      s.boundary.push_back({std::uint32_t(f->vertex(CDT::ccw(i))->info()),
                            std::uint32_t(f->vertex(CDT::cw(i))->info())});
    }
  }
  s.hint = s.cdt.finite_faces_begin();
}

/// Points of the medial axis of polygon `pi`'s region on slice s: the circumcentres of the CDT
/// faces directly inside it that fall inside it too (centres of empty circles touching the
/// boundary in three points: Voronoi vertices), those of radius >= 30 % of the largest, thinned
/// to one per 30 % of the largest radius; else the centroid of its largest face.
std::vector<P2> skeleton_points(const Slice& s, std::size_t pi) {
  const Polygon2& poly = s.polys[pi];
  const int level = poly.depth + 1;
  double best_area = -1, rmax2 = 0;
  std::optional<P2> fallback;
  std::vector<std::pair<double, P2>> cand;
  for (auto f = s.cdt.finite_faces_begin(); f != s.cdt.finite_faces_end(); ++f) {
    if (f->info().nesting != level) continue;
    const P2 &a = f->vertex(0)->point(), &b = f->vertex(1)->point(), &c = f->vertex(2)->point();
    const P2 g = CGAL::centroid(a, b, c);
    if (!in_polygon(poly.pts, g.x(), g.y())) continue;
    const double area = std::abs(CGAL::area(a, b, c));
    if (area > best_area) best_area = area, fallback = g;
    const P2 cc = CGAL::circumcenter(a, b, c);
    if (!in_polygon(poly.pts, cc.x(), cc.y())) continue;
    CDT::Locate_type lt;
    int li;
    const FaceH at = s.cdt.locate(cc, lt, li, f);
    if (at == FaceH() || s.cdt.is_infinite(at) || at->info().nesting != level) continue;
    const double r2 = CGAL::squared_distance(cc, a);
    cand.push_back({r2, cc});
    rmax2 = std::max(rmax2, r2);
  }
  std::vector<P2> out;
  std::sort(cand.begin(), cand.end(),
            [](const auto& x, const auto& y) { return x.first > y.first; });
  const double keep2 = 0.09 * rmax2;
  for (const auto& [r2, p] : cand) {
    if (r2 < keep2) break;
    bool near = false;
    for (const P2& q : out) near = near || CGAL::squared_distance(p, q) < keep2;
    if (!near) out.push_back(p);
  }
  if (out.empty() && fallback) out.push_back(*fallback);
  return out;
}

/// Whether the regions of two polygons (of consecutive slices) overlap: a vertex of one lies
/// inside the other.
bool overlap(const Polygon2& p, const Polygon2& q) {
  for (const P2& v : p.pts)
    if (in_polygon(q.pts, v.x(), v.y())) return true;
  for (const P2& v : q.pts)
    if (in_polygon(p.pts, v.x(), v.y())) return true;
  return false;
}

// ---------------------------------------------------------------------------------------------
// [pairs]

struct Output {
  std::vector<Vec3> verts;
  std::vector<std::array<std::uint32_t, 3>> tris;
};

enum class EdgeClass { Inside, Boundary, Outside };

struct Extra {
  P2 p;
  int from_poly;  // the polygon of the other slice it stands for
};

/// Adds the medial points of slice `from`'s contours that do not correspond to slice `to`.
void add_medial_points(Slice& from, const Slice& to, std::vector<Extra>& extra,
                       SerialSectionReport& rep) {
  for (std::size_t i = 0; i < from.polys.size(); ++i) {
    Polygon2& p = from.polys[i];
    const bool want = p.depth % 2 == 0;  // outer: some of its region inside `to`'s region
    bool corresponds = false;
    for (const P2& q : p.pts)
      if (to.inside(q) == want) {
        corresponds = true;
        break;
      }
    for (std::size_t j = 0; j < to.polys.size() && !corresponds; ++j)
      for (const P2& q : to.polys[j].pts)
        if (in_polygon(p.pts, q.x(), q.y())) {
          corresponds = true;
          break;
        }
    if (corresponds) continue;
    if (!p.skeleton_done) p.skeleton = skeleton_points(from, i), p.skeleton_done = true;
    const std::string what = "slice " + std::to_string(from.slice_index) + " contour '" + p.label +
                             "' (" + (want ? "outer" : "hole") + ")";
    std::size_t added = 0, refused = 0;
    for (const P2& m : p.skeleton) {
      if (to.inside(m) == want) continue;  // that part does correspond
      if (to.breaks_gabriel(m)) {
        ++refused;
        continue;
      }
      extra.push_back({m, static_cast<int>(i)});
      ++added;
    }
    rep.medial_points += added;
    rep.notes.push_back(
        what + ": no counterpart on slice " + std::to_string(to.slice_index) + ", " +
        std::to_string(added) + " medial point(s) added there" +
        (refused ? " (" + std::to_string(refused) + " too close to a contour there, not added)"
                 : std::string()));
  }
}

/// Makes the surface 2-manifold around every edge of a pair's tetrahedrisation by flipping as
/// few free (2+2) tetrahedra as possible: around an edge the solid/non-solid pattern may change
/// at most twice (once for a contour edge in a slice plane, where the fan runs from the outside
/// triangle to the inside one; slice-plane facets are not surface). Degenerate (cospherical)
/// point sets can otherwise leave fans that alternate. A few sweeps until nothing changes.
template <class IsContour>
void repair_fans(DT3& dt, const std::vector<signed char>& side, IsContour is_contour,
                 SerialSectionReport& rep) {
  using Cell = DT3::Cell_handle;
  for (int sweep = 0; sweep < 8; ++sweep) {
    std::size_t flips = 0;
    for (auto e = dt.finite_edges_begin(); e != dt.finite_edges_end(); ++e) {
      const int u = e->first->vertex(e->second)->info(), v = e->first->vertex(e->third)->info();
      const bool in_plane = side[u] == side[v];
      std::vector<Cell> ring;
      auto cc = dt.incident_cells(*e), done = cc;
      do ring.push_back(cc);
      while (++cc != done);
      // The sequence to fix: in-plane edges, the finite cells between the hull's two sides
      // (rotated to start after an infinite cell); others, the whole cycle (infinite = outside).
      std::vector<Cell> seq;
      if (in_plane) {
        std::size_t start = 0;
        while (start < ring.size() && !dt.is_infinite(ring[start])) ++start;
        if (start == ring.size()) continue;  // not on the hull: cannot happen for plane edges
        for (std::size_t k = 1; k <= ring.size(); ++k) {
          const Cell c = ring[(start + k) % ring.size()];
          if (!dt.is_infinite(c)) seq.push_back(c);
        }
      } else {
        seq = ring;
      }
      const std::size_t n = seq.size();
      if (n < 2) continue;
      auto solid = [&](std::size_t k) { return !dt.is_infinite(seq[k]) && (seq[k]->info() & 1); };
      auto is_free = [&](std::size_t k) { return !dt.is_infinite(seq[k]) && (seq[k]->info() & 2); };
      std::size_t changes = 0;
      const std::size_t lim = in_plane ? n - 1 : n;
      for (std::size_t k = 0; k < lim; ++k) changes += solid(k) != solid((k + 1) % n);
      const bool contour = in_plane && is_contour(u, v);
      if (changes <= (contour ? 1u : 2u)) continue;
      // Best pattern: solid exactly on the arc [s, t) (cyclic for lateral edges; for in-plane
      // edges, a contour edge needs one end solid and the other not, a chord its ends equal).
      const double inf = 1e18;
      double best = inf;
      std::size_t bs = 0, bt = 0;
      for (std::size_t s0 = 0; s0 < n; ++s0)
        for (std::size_t len = 0; len <= n; ++len) {
          if (in_plane && s0 + len > n) break;
          double cost = 0;
          for (std::size_t k = 0; k < n && cost < inf; ++k) {
            const std::size_t off = (k + n - s0) % n;
            const bool want = in_plane ? (k >= s0 && k < s0 + len) : off < len;
            if (want == solid(k)) continue;
            cost += is_free(k) ? 1 : inf;
          }
          if (cost < best) best = cost, bs = s0, bt = len;
        }
      if (best >= inf || best == 0) continue;
      for (std::size_t k = 0; k < n; ++k) {
        const std::size_t off = (k + n - bs) % n;
        const bool want = in_plane ? (k >= bs && k < bs + bt) : off < bt;
        if (want != solid(k) && is_free(k)) {
          seq[k]->info() = static_cast<signed char>(seq[k]->info() ^ 1);
          ++flips;
        }
      }
    }
    rep.repair_flips += flips;
    if (!flips) break;
  }
}

/// Makes the surface 2-manifold at every vertex: within the pair, the solid and the non-solid
/// tetrahedra around a vertex must each be connected (through facets at the vertex; the
/// outside beyond the slice planes does not count), else the surface pinches there. The
/// smallest component made only of free (2+2) tetrahedra is flipped until that holds. Returns
/// the number of flips.
std::size_t repair_vertices(DT3& dt, const std::vector<signed char>& side,
                            const std::vector<int>& poly) {
  using Cell = DT3::Cell_handle;
  std::size_t flips = 0;
  auto in_plane_hull = [&](Cell c) {  // an infinite cell beyond a slice plane
    const int inf = c->index(dt.infinite_vertex());
    int sd[3], k = 0;
    for (int j = 0; j < 4; ++j)
      if (j != inf) sd[k++] = side[c->vertex(j)->info()];
    return sd[0] == sd[1] && sd[1] == sd[2];
  };
  for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) {
    const DT3::Vertex_handle vh = v;
    for (int attempt = 0; attempt < 8; ++attempt) {
      std::vector<Cell> star;
      dt.incident_cells(vh, std::back_inserter(star));
      std::vector<Cell> cells;
      for (Cell c : star)
        if (!dt.is_infinite(c) || !in_plane_hull(c)) cells.push_back(c);
      auto index_of = [&](Cell c) -> int {
        for (std::size_t k = 0; k < cells.size(); ++k)
          if (cells[k] == c) return static_cast<int>(k);
        return -1;
      };
      auto solid = [&](Cell c) { return !dt.is_infinite(c) && (c->info() & 1); };
      // Tetrahedra standing on a slice-plane triangle at v meet, beyond the plane, the
      // neighbour pair's, which match them (inside: solid, outside: not): they are connected.
      std::vector<int> on_plane;
      for (std::size_t k = 0; k < cells.size(); ++k) {
        const Cell c = cells[k];
        if (dt.is_infinite(c)) continue;
        int cnt[2] = {0, 0};
        for (int j = 0; j < 4; ++j) ++cnt[side[c->vertex(j)->info()]];
        if (cnt[side[vh->info()]] == 3) on_plane.push_back(static_cast<int>(k));
      }
      std::vector<int> comp(cells.size(), -1);
      std::vector<std::vector<int>> comps;
      std::vector<char> comp_solid;
      for (std::size_t k = 0; k < cells.size(); ++k) {
        if (comp[k] >= 0) continue;
        const int id = static_cast<int>(comps.size());
        comps.emplace_back();
        comp_solid.push_back(solid(cells[k]));
        std::vector<int> stack{static_cast<int>(k)};
        comp[k] = id;
        while (!stack.empty()) {
          const int q = stack.back();
          stack.pop_back();
          comps[id].push_back(q);
          const Cell c = cells[q];
          for (int i = 0; i < 4; ++i) {
            if (c->vertex(i) == vh) continue;  // facet i does not hold v
            const int n = index_of(c->neighbor(i));
            if (n < 0 || comp[n] >= 0 || solid(cells[n]) != solid(c)) continue;
            comp[n] = id;
            stack.push_back(n);
          }
          if (std::find(on_plane.begin(), on_plane.end(), q) != on_plane.end())
            for (int n : on_plane)
              if (comp[n] < 0 && solid(cells[n]) == solid(c)) {
                comp[n] = id;
                stack.push_back(n);
              }
        }
      }
      int ns = 0, nn = 0;
      for (char sd : comp_solid) (sd ? ns : nn)++;
      if (ns <= 1 && nn <= 1) break;
      // Flip the smallest component of a kind that has several, if all of it is free.
      int best = -1;
      for (std::size_t id = 0; id < comps.size(); ++id) {
        if ((comp_solid[id] ? ns : nn) <= 1) continue;
        bool all_free = true;
        for (int q : comps[id])
          all_free = all_free && !dt.is_infinite(cells[q]) && (cells[q]->info() & 2);
        if (all_free && (best < 0 || comps[id].size() < comps[best].size()))
          best = static_cast<int>(id);
      }
      if (best >= 0) {
        for (int q : comps[best]) cells[q]->info() = static_cast<signed char>(cells[q]->info() ^ 1);
        flips += comps[best].size();
        continue;
      }
      // Every such component holds a forced tetrahedron (e.g. a sliver triangle of a nearly
      // straight contour with its apex here): grow the smallest one instead, flipping the free
      // tetrahedra next to it, so it joins the rest of its kind. (Not at medial points, whose
      // cones and roofs meet the plane as they should.)
      if (poly[vh->info()] < 0) break;
      int small = -1;
      for (std::size_t id = 0; id < comps.size(); ++id)
        if ((comp_solid[id] ? ns : nn) > 1 && (small < 0 || comps[id].size() < comps[small].size()))
          small = static_cast<int>(id);
      std::vector<int> grow;
      for (int q : comps[small])
        for (int i = 0; i < 4; ++i) {
          if (cells[q]->vertex(i) == vh) continue;
          const int n = index_of(cells[q]->neighbor(i));
          if (n >= 0 && comp[n] != small && !dt.is_infinite(cells[n]) && (cells[n]->info() & 2))
            grow.push_back(n);
        }
      std::sort(grow.begin(), grow.end());
      grow.erase(std::unique(grow.begin(), grow.end()), grow.end());
      if (grow.empty()) break;
      for (int q : grow) cells[q]->info() = static_cast<signed char>(cells[q]->info() ^ 1);
      flips += grow.size();
    }
  }
  return flips;
}

void reconstruct_pair(Slice& a, Slice& b, const PlaneFrame& f, bool medial, Output& out,
                      SerialSectionReport& rep) {
  std::vector<Extra> extra_a, extra_b;  // medial points added on slice a / slice b
  if (medial) {
    add_medial_points(b, a, extra_a, rep);
    add_medial_points(a, b, extra_b, rep);
  }
  // Which polygons of a and b overlap (correspond).
  std::vector<std::vector<char>> corr(a.polys.size(), std::vector<char>(b.polys.size(), 0));
  for (std::size_t i = 0; i < a.polys.size(); ++i)
    for (std::size_t j = 0; j < b.polys.size(); ++j) corr[i][j] = overlap(a.polys[i], b.polys[j]);
  // Pair-local vertices: side (0 = a, 1 = b), global id, in-plane point, polygon (medial points:
  // -1 - the other slice's polygon they stand for).
  std::vector<std::pair<P3, int>> pts;
  std::vector<signed char> side;
  std::vector<std::uint32_t> gid;
  std::vector<P2> xy;
  std::vector<int> poly;
  auto add = [&](const P2& q, int sd, std::uint32_t g, int pl) {
    pts.push_back({P3(q.x(), q.y(), sd ? b.h : a.h), int(side.size())});
    side.push_back(static_cast<signed char>(sd));
    gid.push_back(g);
    xy.push_back(q);
    poly.push_back(pl);
  };
  for (std::uint32_t i = 0; i < a.pts.size(); ++i) add(a.pts[i], 0, a.gid0 + i, a.vpoly[i]);
  for (std::uint32_t i = 0; i < b.pts.size(); ++i) add(b.pts[i], 1, b.gid0 + i, b.vpoly[i]);
  auto add_extra = [&](const std::vector<Extra>& ex, int sd) {
    for (const Extra& e : ex) {
      const auto g = static_cast<std::uint32_t>(out.verts.size());
      out.verts.push_back(f.point(e.p.x(), e.p.y(), sd ? b.h : a.h));
      add(e.p, sd, g, -1 - e.from_poly);
    }
  };
  add_extra(extra_a, 0);
  add_extra(extra_b, 1);
  // u on slice a, v on slice b: do their contours correspond?
  auto corresponds = [&](int u, int v) {
    const int pu = poly[u], pv = poly[v];
    if (pu >= 0 && pv >= 0) return corr[pu][pv] != 0;
    if (pu >= 0) return -1 - pv == pu;  // v stands for a's polygon -1 - pv
    if (pv >= 0) return -1 - pu == pv;
    return false;
  };

  DT3 dt(pts.begin(), pts.end());
  if (dt.dimension() != 3)
    throw std::runtime_error("slices " + std::to_string(a.slice_index) + " and " +
                             std::to_string(b.slice_index) +
                             ": the Delaunay tetrahedrisation is flat");
  auto edge_class = [&](const Slice& s, int u, int v) {
    if (s.is_constrained(gid[u], gid[v])) return EdgeClass::Boundary;
    // Between two medial points of one polygon: along its skeleton, part of its solid.
    if (poly[u] < 0 && poly[u] == poly[v]) return EdgeClass::Inside;
    const P2 m = CGAL::midpoint(xy[u], xy[v]);
    return s.inside(m) ? EdgeClass::Inside : EdgeClass::Outside;
  };
  auto dist2_to_contours = [](const Slice& s, const P2& q) {
    double d = std::numeric_limits<double>::infinity();
    for (const auto& sg : s.segs)
      d = std::min(d, CGAL::squared_distance(q, K::Segment_2(sg.a, sg.b)));
    return d;
  };
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c) {
    std::array<int, 4> id{};
    int nb = 0;
    for (int j = 0; j < 4; ++j) {
      id[j] = c->vertex(j)->info();
      nb += side[id[j]];
    }
    bool solid = false;
    if (nb == 1 || nb == 3) {
      // Forced: the solid must meet each slice plane exactly in the slice's region.
      const int tri_side = nb == 1 ? 0 : 1;
      std::array<int, 3> t{};
      int k = 0;
      for (int j = 0; j < 4; ++j)
        if (side[id[j]] == tri_side) t[k++] = id[j];
      const P2 g = CGAL::centroid(xy[t[0]], xy[t[1]], xy[t[2]]);
      solid = (tri_side ? b : a).inside(g);
    } else if (nb == 2) {
      // Free: Boissonnat's rule (neither edge outside its slice's region), between contours
      // that correspond, and not spanning a gap of both slices: centroid outside both regions
      // by more than a tenth of its longer edge (the mouth of a C, the fork of a Y, or a sliver
      // across a concave rim), more than a chord's sagitta.
      std::array<int, 2> ea{}, eb{};
      int ka = 0, kb = 0;
      for (int j = 0; j < 4; ++j) (side[id[j]] ? eb[kb++] : ea[ka++]) = id[j];
      solid = edge_class(a, ea[0], ea[1]) != EdgeClass::Outside &&
              edge_class(b, eb[0], eb[1]) != EdgeClass::Outside;
      if (solid)
        solid = corresponds(ea[0], eb[0]) || corresponds(ea[0], eb[1]) ||
                corresponds(ea[1], eb[0]) || corresponds(ea[1], eb[1]);
      if (solid) {
        const P2 ma = CGAL::midpoint(xy[ea[0]], xy[ea[1]]);
        const P2 mb = CGAL::midpoint(xy[eb[0]], xy[eb[1]]);
        const P2 g = CGAL::midpoint(ma, mb);
        if (!a.inside(g) && !b.inside(g)) {
          const double lim2 = 0.01 * std::max(CGAL::squared_distance(xy[ea[0]], xy[ea[1]]),
                                              CGAL::squared_distance(xy[eb[0]], xy[eb[1]]));
          solid = dist2_to_contours(a, g) <= lim2 || dist2_to_contours(b, g) <= lim2;
        }
      }
    }
    // Bit 0: solid; bit 1: free (a 2+2 tetrahedron, which the repair below may flip).
    c->info() = static_cast<signed char>((solid ? 1 : 0) | (nb == 2 ? 2 : 0));
    ++rep.tetrahedra;
  }
  auto is_contour = [&](int u, int v) {
    return side[u] == side[v] && (side[u] ? b : a).is_constrained(gid[u], gid[v]);
  };
  repair_fans(dt, side, is_contour, rep);
  for (int round = 0; round < 3; ++round) {
    const std::size_t f = repair_vertices(dt, side, poly);
    rep.repair_flips += f;
    if (!f) break;
    repair_fans(dt, side, is_contour, rep);
  }
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c)
    if (c->info() & 1) ++rep.solid_tetrahedra;
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c) {
    if (!(c->info() & 1)) continue;
    for (int i = 0; i < 4; ++i) {
      const auto n = c->neighbor(i);
      if (!dt.is_infinite(n) && (n->info() & 1)) continue;
      std::array<int, 3> t{};
      for (int j = 0, k = 0; j < 4; ++j)
        if (j != i) t[k++] = c->vertex(j)->info();
      if (side[t[0]] == side[t[1]] && side[t[1]] == side[t[2]]) continue;  // in a slice plane
      const P3& p0 = pts[t[0]].first;
      const P3& p1 = pts[t[1]].first;
      const P3& p2 = pts[t[2]].first;
      const P3& opp = c->vertex(i)->point();
      // Outward: the solid cell's fourth vertex must be on the negative side.
      if (CGAL::orientation(p0, p1, p2, opp) == CGAL::POSITIVE) std::swap(t[1], t[2]);
      out.tris.push_back({gid[t[0]], gid[t[1]], gid[t[2]]});
    }
  }
}

// ---------------------------------------------------------------------------------------------
// [ends]

/// Extrudes slice s by `dz` (negative: downward) and caps it. The slice's own plane gets no
/// facet: it is joined to its neighbour pair (or, for one slice, to the other extrusion).
void extrude_and_cap(const Slice& s, double dz, const PlaneFrame& f, Output& out) {
  const auto g0 = static_cast<std::uint32_t>(out.verts.size());
  for (const P2& q : s.pts) out.verts.push_back(f.point(q.x(), q.y(), s.h + dz));
  for (const auto& [u, v] : s.boundary) {
    const std::uint32_t a = s.gid0 + u, b = s.gid0 + v, a2 = g0 + u, b2 = g0 + v;
    if (dz < 0) {
      out.tris.push_back({a, a2, b2});
      out.tris.push_back({a, b2, b});
    } else {
      out.tris.push_back({a, b, b2});
      out.tris.push_back({a, b2, a2});
    }
  }
  for (const auto& t : s.inside_faces) {
    if (dz < 0)
      out.tris.push_back({g0 + t[0], g0 + t[2], g0 + t[1]});
    else
      out.tris.push_back({g0 + t[0], g0 + t[1], g0 + t[2]});
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// [driver]

Mesh serial_section_surface(const ContourStack& stack, const SerialSectionOptions& opt,
                            SerialSectionReport* report) {
  SerialSectionReport rep;
  const PlaneFrame f = stack_frame(stack);
  struct Item {
    double h;
    const ContourSlice* s;
    std::vector<Polygon2> polys;
  };
  std::vector<Item> items;
  for (const auto& sl : stack.slices) {
    auto polys = slice_polygons(sl, f, opt, rep);
    if (polys.empty()) continue;
    items.push_back({f.height(sl.origin), &sl, std::move(polys)});
  }
  if (items.empty()) throw std::invalid_argument("the contour stack has no usable contour");
  std::sort(items.begin(), items.end(), [](const Item& x, const Item& y) { return x.h < y.h; });
  std::vector<double> gaps;
  for (std::size_t i = 1; i < items.size(); ++i) {
    const double g = items[i].h - items[i - 1].h;
    if (!(g > 1e-6))
      throw std::invalid_argument("slices " + std::to_string(items[i - 1].s->slice_index) +
                                  " and " + std::to_string(items[i].s->slice_index) +
                                  " lie in the same plane (" + std::to_string(g) +
                                  " mm apart); expected one slice per plane");
    gaps.push_back(g);
  }
  double t = opt.end_thickness_mm;
  if (!(t > 0)) {
    if (gaps.empty())
      throw std::invalid_argument(
          "a one-slice stack needs param 'end_thickness' > 0 (there is no slice spacing to take "
          "half of)");
    std::vector<double> g = gaps;
    std::nth_element(g.begin(), g.begin() + g.size() / 2, g.end());
    t = 0.5 * g[g.size() / 2];
  }

  // End caps from the contours' partial-volume estimates (see the header, step 4).
  double t_lo = t, t_hi = t;
  if (opt.end_caps == EndCaps::PartialVolume && !gaps.empty()) {
    std::vector<double> g = gaps;
    std::nth_element(g.begin(), g.begin() + g.size() / 2, g.end());
    const double spacing = g[g.size() / 2];
    auto cap = [&](const Item& it, bool low, double& out_t) {
      double a_sum = 0, v_sum = 0;
      for (const auto& ct : it.s->contours) {
        if (opt.skip_flagged && ct.flagged) continue;
        if (!(ct.fill_fraction >= 0)) return;  // not measured: the fixed thickness
        std::vector<P2> pts;
        for (const auto& q : contour_points(ct)) pts.push_back(P2(f.x(q), f.y(q)));
        double a = 0;
        for (std::size_t i = 0; i < pts.size(); ++i) {
          const P2& u = pts[i];
          const P2& v = pts[(i + 1) % pts.size()];
          a += u.x() * v.y() - v.x() * u.y();
        }
        a = 0.5 * std::abs(a);
        int depth = 0;  // holes (odd nesting) take their area away
        for (const auto& o : it.s->contours)
          if (&o != &ct && !(opt.skip_flagged && o.flagged) && contour_points(o).size() >= 3 &&
              !pts.empty()) {
            std::vector<P2> op;
            for (const auto& q : contour_points(o)) op.push_back(P2(f.x(q), f.y(q)));
            if (in_polygon(op, pts[0].x(), pts[0].y())) ++depth;
          }
        const double sgn = depth % 2 ? -1 : 1;
        // Which stored side lies beyond this end: the contour's slice normal against the frame's.
        const bool along = dot(normalized(it.s->normal), f.n) > 0;
        const double beyond =
            (low == along) ? ct.partial_volume_below_mm3 : ct.partial_volume_above_mm3;
        a_sum += sgn * a;
        v_sum +=
            sgn * (a * (std::min(1.0, ct.fill_fraction) - 0.5) * spacing + std::max(0.0, beyond));
      }
      if (!(a_sum > 0)) return;
      const double want = v_sum / a_sum, least = opt.min_end_fraction * spacing;
      out_t = std::max(want, least);
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "%s end (slice %d): partial-volume cap %.2f mm (fill and beyond-volume "
                    "estimate %.2f mm)",
                    low ? "first" : "last", it.s->slice_index, out_t, want);
      rep.notes.push_back(buf);
    };
    cap(items.front(), true, t_lo);
    cap(items.back(), false, t_hi);
  }
  rep.end_thickness_mm[0] = t_lo;
  rep.end_thickness_mm[1] = t_hi;

  Output out;
  std::vector<std::unique_ptr<Slice>> slices;
  for (auto& it : items) {
    auto s = std::make_unique<Slice>();
    s->slice_index = it.s->slice_index;
    s->h = it.h;
    rep.contours += it.polys.size();
    build_slice(*s, std::move(it.polys), static_cast<std::uint32_t>(out.verts.size()), rep);
    rep.input_points += s->input_points;
    for (const P2& q : s->pts) out.verts.push_back(f.point(q.x(), q.y(), s->h));
    slices.push_back(std::move(s));
  }
  rep.slices = slices.size();
  for (std::size_t i = 0; i + 1 < slices.size(); ++i)
    reconstruct_pair(*slices[i], *slices[i + 1], f, opt.add_medial_points, out, rep);
  extrude_and_cap(*slices.front(), -t_lo, f, out);
  extrude_and_cap(*slices.back(), +t_hi, f, out);

  // Drop unused vertices (e.g. medial points no tetrahedron kept).
  std::vector<std::uint32_t> remap(out.verts.size(), UINT32_MAX);
  Mesh m;
  for (auto& tri : out.tris)
    for (auto& v : tri) {
      if (remap[v] == UINT32_MAX) {
        remap[v] = static_cast<std::uint32_t>(m.vertices.size());
        m.vertices.push_back(out.verts[v]);
      }
      v = remap[v];
    }
  m.triangles = std::move(out.tris);
  m.phase_index = stack.phase_index;
  m.phase_count = stack.phase_count;
  m.trigger_time_ms = stack.trigger_time_ms;
  m.nominal_interval_ms = stack.nominal_interval_ms;
  if (report) *report = std::move(rep);
  return m;
}

}  // namespace cathflow::meshing
