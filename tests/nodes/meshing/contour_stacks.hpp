// tests/nodes/meshing/contour_stacks.hpp — synthetic ContourStacks for the contour filter and
// serial-section tests (ellipses, noisy ellipses, branches, holes, the phantom's exact LV
// sections) and the validity check every reconstructed mesh must pass (closed, 2-manifold,
// oriented, no self-intersection by CGAL PMP, positive volume).
#pragma once

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "core/phantom/phantom_sections.hpp"
#include "core/types/contour.hpp"
#include "core/types/mesh.hpp"
#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/mesh_analysis.hpp"

namespace cathflow::test {

/// Axial slice k at height z (normal +z).
inline ContourSlice axial_slice(int k, double z) {
  ContourSlice s;
  s.slice_index = k;
  s.origin = {0, 0, z};
  s.normal = {0, 0, 1};
  return s;
}

/// An ellipse contour (counter-clockwise seen from +z), optionally with radial noise.
inline Contour ellipse(double cx, double cy, double a, double b, double z, int n,
                       const char* label = "lv_endo", double noise = 0,
                       std::mt19937_64* rng = nullptr, bool clockwise = false) {
  Contour c;
  c.label = label;
  std::normal_distribution<double> nd(0, 1);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * (clockwise ? -i : i) / n;
    const double r = 1 + (noise > 0 && rng ? noise * nd(*rng) : 0);
    c.samples.push_back({cx + a * r * std::cos(t), cy + b * r * std::sin(t), z});
  }
  return c;
}

inline double ellipse_distance(double a, double b, double x, double y) {
  double x0, x1;
  return phantom::closest_point_on_ellipse(a, b, x, y, x0, x1);
}

/// The phantom's exact LV blood-pool section on each image slice of `phase` (n points each), as
/// the snakes would deliver it: one "lv_endo" contour per slice whose plane meets the pool below
/// the base plane.
inline ContourStack phantom_lv_stack(const phantom::HeartModel& m, int phase, int n = 96) {
  const VolumeGeometry g = m.geometry();
  const phantom::PhaseShape& s = m.shape(phase);
  ContourStack st;
  st.phase_index = phase;
  st.phase_count = m.phase_count();
  st.trigger_time_ms = m.trigger_time_ms(phase);
  const Vec3 n_patient = normalized(g.to_patient({0, 0, 1}) - g.to_patient({0, 0, 0}));
  for (int k = 0; k < g.size[2]; ++k) {
    const Vec3 c = g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)});
    const double zh = m.to_heart(c).z;
    if (zh > s.base_z) continue;
    const double w = (zh - s.lv_blood.centre.z) / s.lv_blood.semi_axes.z;
    if (std::abs(w) >= 1) continue;
    const double f = std::sqrt(1 - w * w);
    ContourSlice sl;
    sl.slice_index = k;
    sl.origin = c;
    sl.normal = n_patient;
    Contour ct;
    ct.label = "lv_endo";
    for (int i = 0; i < n; ++i) {
      const double t = 2 * M_PI * i / n;
      ct.samples.push_back(
          m.to_patient({s.lv_blood.centre.x + s.lv_blood.semi_axes.x * f * std::cos(t),
                        s.lv_blood.centre.y + s.lv_blood.semi_axes.y * f * std::sin(t), zh}));
    }
    sl.contours.push_back(std::move(ct));
    st.slices.push_back(std::move(sl));
  }
  return st;
}

/// The phantom's LV cut by `slices` evenly spread short-axis planes (core/phantom).
inline ContourStack phantom_lv_stack_even(const phantom::HeartModel& m, int phase, int slices,
                                          int n = 96) {
  return phantom::lv_sections_even(m, phase, slices, n);
}

/// Closed, 2-manifold, consistently oriented, outward (positive volume), no self-intersection.
inline void check_valid_surface(const Mesh& m, std::size_t components = 1) {
  const meshing::Topology t = meshing::analyse_topology(m);
  INFO("boundary edges " << t.boundary_edges << ", non-manifold edges " << t.nonmanifold_edges
                         << ", non-manifold vertices " << t.nonmanifold_vertices
                         << ", misoriented edges " << t.misoriented_edges << ", degenerate "
                         << t.degenerate_triangles << ", components " << t.components);
  CHECK(!m.triangles.empty());
  CHECK(t.closed());
  CHECK(t.manifold());
  CHECK(t.oriented());
  CHECK(t.unused_vertices == 0);
  CHECK(t.components == components);
  CHECK(enclosed_volume_mm3(m) > 0);
  CHECK_FALSE(meshing::self_intersects(m));
}

/// Whether every contour point of the stack is a vertex of the mesh (to `tol` mm).
inline std::size_t missing_contour_points(const ContourStack& st, const Mesh& m,
                                          double tol = 1e-9) {
  std::size_t missing = 0;
  for (const auto& sl : st.slices)
    for (const auto& c : sl.contours)
      for (const auto& p : c.samples.size() >= 3 ? c.samples : c.control_points) {
        bool found = false;
        for (const auto& v : m.vertices)
          if (norm(v - p) <= tol) {
            found = true;
            break;
          }
        if (!found) ++missing;
      }
  return missing;
}

}  // namespace cathflow::test
