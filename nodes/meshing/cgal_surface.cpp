// nodes/meshing/cgal_surface.cpp — Delaunay-based adaptive surface extraction with CGAL Mesh_3
// (the paper's section 3). The only CGAL Mesh_3 translation unit: keep it that way, it takes
// about a minute to compile.
//
// The binary volume becomes an implicit function: 0.5 minus the (optionally Gaussian-smoothed,
// see label_indicator) indicator, trilinearly interpolated in a frame that is the voxel grid
// scaled to millimetres, so CGAL's size and distance criteria are in mm along every axis. Only
// facet criteria are given: Mesh_3 then refines the restricted Delaunay triangulation of the
// surface (no tetrahedra quality work, no perturbation, no exudation), with the manifold
// option so that the result is a closed 2-manifold. The mesh is then mapped to patient
// coordinates. CGAL's random generator is seeded per call, so a seed gives the same mesh on
// every run and thread.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/facets_in_complex_3_to_triangle_mesh.h>
#include <CGAL/make_mesh_3.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/marching_cubes.hpp"  // linear_determinant

namespace cathflow::meshing {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Function = std::function<K::FT(const Point&)>;
using Domain = CGAL::Labeled_mesh_domain_3<K>;
using Tr = CGAL::Mesh_triangulation_3<Domain, CGAL::Default, CGAL::Sequential_tag>::type;
using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr>;
using Criteria = CGAL::Mesh_criteria_3<Tr>;

// Trilinear interpolation of a voxel field in the mm-scaled grid frame. Beyond the grid a sample
// is the nearest border sample reflected below the iso value (min(v, 2 iso - v)): outside, and a
// border voxel that is inside gets its surface half a voxel out — as marching_cubes pads.
struct Trilinear {
  const float* f;
  int nx, ny, nz;
  double sx, sy, sz;
  double iso;
  double operator()(double x, double y, double z) const {
    const double u = x / sx, v = y / sy, w = z / sz;
    const int i = static_cast<int>(std::floor(u)), j = static_cast<int>(std::floor(v)),
              k = static_cast<int>(std::floor(w));
    const double a = u - i, b = v - j, c = w - k;
    auto at = [&](int ii, int jj, int kk) -> double {
      if (ii < 0 || jj < 0 || kk < 0 || ii >= nx || jj >= ny || kk >= nz) {
        const double v = f[(static_cast<std::size_t>(std::clamp(kk, 0, nz - 1)) * ny +
                            std::clamp(jj, 0, ny - 1)) *
                               nx +
                           std::clamp(ii, 0, nx - 1)];
        return std::min(v, 2 * iso - v);
      }
      return f[(static_cast<std::size_t>(kk) * ny + jj) * nx + ii];
    };
    const double c00 = at(i, j, k) * (1 - a) + at(i + 1, j, k) * a;
    const double c10 = at(i, j + 1, k) * (1 - a) + at(i + 1, j + 1, k) * a;
    const double c01 = at(i, j, k + 1) * (1 - a) + at(i + 1, j, k + 1) * a;
    const double c11 = at(i, j + 1, k + 1) * (1 - a) + at(i + 1, j + 1, k + 1) * a;
    return (c00 * (1 - b) + c10 * b) * (1 - c) + (c01 * (1 - b) + c11 * b) * c;
  }
};

}  // namespace

Mesh delaunay_surface(const std::vector<float>& field, const VolumeGeometry& g, float iso,
                      const DelaunayOptions& o) {
  const int nx = g.size[0], ny = g.size[1], nz = g.size[2];
  if (field.size() != g.voxel_count() || field.empty())
    throw std::invalid_argument("Delaunay surface: the field holds " +
                                std::to_string(field.size()) + " samples, the geometry says " +
                                std::to_string(g.voxel_count()));
  if (!(o.facet_size_mm > 0) || !(o.facet_distance_mm > 0))
    throw std::invalid_argument("Delaunay surface: facet size and distance must be > 0 mm");
  if (!(o.facet_angle_deg > 0) || o.facet_angle_deg > 30)
    throw std::invalid_argument(
        "Delaunay surface: facet angle must be in (0, 30] degrees "
        "(Mesh_3 does not terminate above 30)");
  // Bounding box of the inside samples, widened by two voxels (the iso-surface lies within one
  // voxel of an inside sample; the margin keeps the box's boundary outside everywhere).
  int lo[3] = {nx, ny, nz}, hi[3] = {-1, -1, -1};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (field[g.index(i, j, k)] > iso) {
          lo[0] = std::min(lo[0], i), hi[0] = std::max(hi[0], i);
          lo[1] = std::min(lo[1], j), hi[1] = std::max(hi[1], j);
          lo[2] = std::min(lo[2], k), hi[2] = std::max(hi[2], k);
        }
  if (hi[0] < 0)
    throw std::runtime_error(
        "Delaunay surface: no sample is inside (above the iso "
        "value): nothing to mesh");
  const double s[3] = {g.spacing[0], g.spacing[1], g.spacing[2]};
  const Trilinear tri{field.data(), nx, ny, nz, s[0], s[1], s[2], double(iso)};
  const double isod = iso;
  Function fn = [tri, isod](const Point& p) { return isod - tri(p.x(), p.y(), p.z()); };
  const K::Iso_cuboid_3 box(Point((lo[0] - 2) * s[0], (lo[1] - 2) * s[1], (lo[2] - 2) * s[2]),
                            Point((hi[0] + 2) * s[0], (hi[1] + 2) * s[1], (hi[2] + 2) * s[2]));
  CGAL::Random rng(static_cast<unsigned int>(o.seed));
  namespace p = CGAL::parameters;
  Domain domain =
      Domain::create_implicit_mesh_domain(fn, box, p::relative_error_bound = 1e-6, p::p_rng = &rng);
  Criteria criteria(p::facet_angle = o.facet_angle_deg, p::facet_size = o.facet_size_mm,
                    p::facet_distance = o.facet_distance_mm);
  // Mesh_3 also draws from CGAL's (thread-local) default generator: seed it for determinism.
  CGAL::get_default_random() = CGAL::Random(static_cast<unsigned int>(o.seed));
  C3t3 c3t3;
  try {
    c3t3 = CGAL::make_mesh_3<C3t3>(domain, criteria, p::no_perturb(), p::no_exude(), p::manifold());
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("Delaunay surface: CGAL Mesh_3 failed: ") + e.what());
  }
  std::vector<Point> pts;
  std::vector<std::array<std::size_t, 3>> faces;
  // All facets of the complex, oriented with normals out of the higher subdomain index (the
  // inside, 1) — i.e. outward.
  CGAL::Mesh_3::internal::facets_in_complex_3_to_triangle_soup(c3t3, pts, faces);
  if (faces.empty())
    throw std::runtime_error(
        "Delaunay surface: CGAL Mesh_3 produced no surface facet (the "
        "inside region may be smaller than the facet criteria resolve)");
  Mesh m;
  m.vertices.reserve(pts.size());
  Mat4 scale = Mat4::identity();
  scale(0, 0) = 1 / s[0];
  scale(1, 1) = 1 / s[1];
  scale(2, 2) = 1 / s[2];
  const Mat4 to_patient = g.index_to_patient * scale;
  for (const auto& q : pts) m.vertices.push_back(to_patient.transform_point({q.x(), q.y(), q.z()}));
  m.triangles.reserve(faces.size());
  for (const auto& f : faces)
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
  if (linear_determinant(g.index_to_patient) < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

}  // namespace cathflow::meshing
