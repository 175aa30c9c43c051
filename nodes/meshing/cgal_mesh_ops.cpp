// nodes/meshing/cgal_mesh_ops.cpp — CGAL surface-mesh operations used by meshing.Decimate and
// meshing.MeshMetrics: Garland–Heckbert edge collapse, PMP self-intersection test, AABB-tree
// point-to-mesh distances and PMP's approximate Hausdorff distance. The only translation unit
// with CGAL's Surface_mesh / PMP headers (slow to compile: keep them here).
#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Count_stop_predicate.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_probabilistic_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_probabilistic_triangle_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_triangle_policies.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>

#include <stdexcept>
#include <string>

#include "nodes/meshing/cgal_ops.hpp"

namespace cathflow::meshing {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using SM = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;
namespace SMS = CGAL::Surface_mesh_simplification;

void soup(const Mesh& m, std::vector<Point>& pts, std::vector<std::array<std::size_t, 3>>& faces) {
  pts.reserve(m.vertices.size());
  for (const auto& v : m.vertices) pts.emplace_back(v.x, v.y, v.z);
  faces.reserve(m.triangles.size());
  for (const auto& t : m.triangles) {
    for (auto i : t)
      if (i >= m.vertices.size())
        throw std::invalid_argument("mesh triangle refers to vertex " + std::to_string(i) + " of " +
                                    std::to_string(m.vertices.size()));
    faces.push_back({t[0], t[1], t[2]});
  }
}

// A Surface_mesh of the mesh; false when the triangles do not form a manifold polygon mesh
// (unless `repair`, which lets CGAL duplicate non-manifold vertices and re-orient).
bool to_surface_mesh(const Mesh& m, SM& out, bool repair) {
  std::vector<Point> pts;
  std::vector<std::array<std::size_t, 3>> faces;
  soup(m, pts, faces);
  if (!PMP::is_polygon_soup_a_polygon_mesh(faces)) {
    if (!repair) return false;
    PMP::orient_polygon_soup(pts, faces);
  }
  PMP::polygon_soup_to_polygon_mesh(pts, faces, out);
  return true;
}

Mesh from_surface_mesh(const SM& sm, const Mesh& like) {
  Mesh m;
  m.frame = like.frame;
  m.phase_index = like.phase_index;
  m.phase_count = like.phase_count;
  m.trigger_time_ms = like.trigger_time_ms;
  m.nominal_interval_ms = like.nominal_interval_ms;
  std::vector<std::uint32_t> id(sm.number_of_vertices() + sm.number_of_removed_vertices(), 0);
  for (auto v : sm.vertices()) {
    id[v.idx()] = static_cast<std::uint32_t>(m.vertices.size());
    const Point& p = sm.point(v);
    m.vertices.push_back({p.x(), p.y(), p.z()});
  }
  for (auto f : sm.faces()) {
    std::array<std::uint32_t, 3> t{};
    int n = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (n < 3) t[n] = id[v.idx()];
      ++n;
    }
    if (n == 3) m.triangles.push_back(t);
  }
  return m;
}

template <class Policies>
void collapse(SM& sm, std::size_t target_edges) {
  Policies policies(sm);
  SMS::Count_stop_predicate<SM> stop(target_edges);
  SMS::edge_collapse(
      sm, stop,
      CGAL::parameters::get_cost(policies.get_cost()).get_placement(policies.get_placement()));
}

}  // namespace

Mesh decimate(const Mesh& mesh, std::size_t target_triangles, QuadricPolicy policy) {
  SM sm;
  if (!to_surface_mesh(mesh, sm, false))
    throw std::invalid_argument(
        "decimate: the triangles do not form a manifold polygon mesh "
        "(an edge is shared by more than two triangles or orientations "
        "disagree)");
  if (target_triangles >= sm.number_of_faces()) return from_surface_mesh(sm, mesh);
  const std::size_t target_edges = std::max<std::size_t>(6, target_triangles * 3 / 2);
  try {
    switch (policy) {
      case QuadricPolicy::Plane:
        collapse<SMS::GarlandHeckbert_plane_policies<SM, K>>(sm, target_edges);
        break;
      case QuadricPolicy::ProbabilisticPlane:
        collapse<SMS::GarlandHeckbert_probabilistic_plane_policies<SM, K>>(sm, target_edges);
        break;
      case QuadricPolicy::Triangle:
        collapse<SMS::GarlandHeckbert_triangle_policies<SM, K>>(sm, target_edges);
        break;
      case QuadricPolicy::ProbabilisticTriangle:
        collapse<SMS::GarlandHeckbert_probabilistic_triangle_policies<SM, K>>(sm, target_edges);
        break;
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("decimate: CGAL edge collapse failed: ") + e.what());
  }
  sm.collect_garbage();
  return from_surface_mesh(sm, mesh);
}

bool self_intersects(const Mesh& mesh) {
  std::vector<Point> pts;
  std::vector<std::array<std::size_t, 3>> faces;
  soup(mesh, pts, faces);
  if (PMP::is_polygon_soup_a_polygon_mesh(faces)) {
    SM sm;
    PMP::polygon_soup_to_polygon_mesh(pts, faces, sm);
    return PMP::does_self_intersect(sm);
  }
  SM sm;
  to_surface_mesh(mesh, sm, true);
  return PMP::does_self_intersect(sm);
}

std::vector<double> distances_to_mesh(const std::vector<Vec3>& points, const Mesh& reference) {
  SM sm;
  to_surface_mesh(reference, sm, true);
  if (sm.number_of_faces() == 0) throw std::invalid_argument("reference mesh has no triangle");
  using Primitive = CGAL::AABB_face_graph_triangle_primitive<SM>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;
  Tree tree(faces(sm).first, faces(sm).second, sm);
  tree.accelerate_distance_queries();
  std::vector<double> d;
  d.reserve(points.size());
  for (const auto& p : points) d.push_back(std::sqrt(tree.squared_distance(Point(p.x, p.y, p.z))));
  return d;
}

double approximate_hausdorff(const Mesh& a, const Mesh& b, double points_per_mm2) {
  SM sa, sb;
  to_surface_mesh(a, sa, true);
  to_surface_mesh(b, sb, true);
  return PMP::approximate_Hausdorff_distance<CGAL::Sequential_tag>(
      sa, sb, CGAL::parameters::number_of_points_per_area_unit(points_per_mm2),
      CGAL::parameters::all_default());
}

}  // namespace cathflow::meshing
