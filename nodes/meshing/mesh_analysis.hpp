// nodes/meshing/mesh_analysis.hpp — plain C++ mesh measurements used by meshing.MeshMetrics,
// the tests and bench/surface_extraction: edge-based topology (closed, manifold, connected
// components), triangle angle statistics, and deterministic area-weighted surface sampling for
// distances to a reference surface (another mesh via cgal_ops.hpp, or an analytic surface).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "core/types/mesh.hpp"

namespace cathflow::meshing {

struct Topology {
  std::size_t boundary_edges = 0;        // edges used by one triangle
  std::size_t nonmanifold_edges = 0;     // edges used by more than two triangles
  std::size_t misoriented_edges = 0;     // edges whose two triangles traverse it the same way
  std::size_t nonmanifold_vertices = 0;  // vertices whose triangle fan is not one disk/cycle
  std::size_t degenerate_triangles = 0;  // repeated vertex index
  std::size_t components = 0;            // connected components (triangles sharing an edge)
  std::size_t unused_vertices = 0;
  bool closed() const { return boundary_edges == 0 && nonmanifold_edges == 0; }
  bool manifold() const {
    return nonmanifold_edges == 0 && nonmanifold_vertices == 0 && degenerate_triangles == 0;
  }
  bool oriented() const { return misoriented_edges == 0; }
};
Topology analyse_topology(const Mesh& m);

struct AngleStats {
  double min_deg = 0, max_deg = 0, mean_min_deg = 0;  // mean of each triangle's smallest angle
  /// Triangles whose smallest angle falls in [0,10), [10,20), ... [50,60] degrees.
  std::array<std::size_t, 6> min_angle_histogram{};
  std::size_t below_25 = 0;  // triangles with an angle under 25 degrees
};
AngleStats angle_stats(const Mesh& m);

/// Points on the surface: every vertex, plus area-weighted random points (fixed seed) at about
/// `per_mm2` points per mm^2 (at least one per triangle centroid when `per_mm2` <= 0). Each
/// point carries the area it stands for, so means are area-weighted.
struct SurfaceSamples {
  std::vector<Vec3> points;
  std::vector<double> weights;
};
SurfaceSamples sample_surface(const Mesh& m, double per_mm2, std::uint64_t seed = 1);

struct DistanceSummary {
  double mean = 0, rms = 0, max = 0;
  std::size_t samples = 0;
};
DistanceSummary summarise(const std::vector<double>& d, const std::vector<double>& weights);
/// Distances of the samples to an analytic surface (unsigned distance function).
DistanceSummary distance_to_function(const SurfaceSamples& s,
                                     const std::function<double(const Vec3&)>& distance);

/// A mesh transformed by a 4x4 map; winding flipped when the map mirrors.
Mesh transformed(const Mesh& m, const Mat4& map);

}  // namespace cathflow::meshing
