// nodes/meshing/cgal_ops.hpp — the CGAL-backed algorithms of nodes/meshing as plain functions
// on core's Mesh and LabelVolume. No CGAL header is included here: CGAL lives only in
// cgal_surface.cpp (Mesh_3 Delaunay refinement) and cgal_mesh_ops.cpp (simplification, PMP),
// because each CGAL translation unit takes about a minute to compile.
#pragma once

#include <cstdint>
#include <vector>

#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"

namespace cathflow::meshing {

struct DelaunayOptions {
  double facet_angle_deg = 30;     // lower bound on facet angles (CGAL guarantees up to 30)
  double facet_size_mm = 3;        // upper bound on the radius of facets' surface Delaunay balls
  double facet_distance_mm = 0.3;  // upper bound on facet centre to surface distance
  std::uint64_t seed = 1;          // random generator seed (initial points): same seed, same mesh
};

/// Delaunay refinement (CGAL Mesh_3, surface facets only, manifold criterion) of the surface
/// {field = iso} (see make_surface_field in marching_cubes.hpp), the field trilinearly
/// interpolated between voxel centres (beyond the grid: outside). Vertices in patient mm,
/// closed, outward-oriented. Throws std::runtime_error when nothing is inside or CGAL fails.
Mesh delaunay_surface(const std::vector<float>& field, const VolumeGeometry& geom, float iso,
                      const DelaunayOptions& options);

enum class QuadricPolicy { Plane, ProbabilisticPlane, Triangle, ProbabilisticTriangle };

/// Garland–Heckbert quadric edge collapse (CGAL Surface_mesh_simplification) until at most
/// `target_triangles` remain (closed meshes: the edge budget is 3/2 of it). The mesh must be a
/// manifold polygon mesh. Keeps frame and phase fields.
Mesh decimate(const Mesh& mesh, std::size_t target_triangles,
              QuadricPolicy policy = QuadricPolicy::Plane);

/// Whether any two non-adjacent triangles intersect (CGAL PMP on the triangle soup, so it also
/// answers for non-manifold input).
bool self_intersects(const Mesh& mesh);

/// Unsigned distance of each point to the reference mesh's triangles (CGAL AABB tree).
std::vector<double> distances_to_mesh(const std::vector<Vec3>& points, const Mesh& reference);

/// CGAL's approximate Hausdorff distance from `a` to `b` (one-sided, sampled at
/// `points_per_mm2`), in mm; the symmetric value is the max of both directions.
double approximate_hausdorff(const Mesh& a, const Mesh& b, double points_per_mm2);

}  // namespace cathflow::meshing
