// nodes/io/mesh_files_cgal.cpp — the one CGAL translation unit of nodes/io: PLY, OBJ, STL and OFF
// through CGAL's polygon-soup readers and writers (format chosen by the file extension).
#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Simple_cartesian.h>

#include <array>
#include <vector>

#include "nodes/io/mesh_files.hpp"

namespace cathflow::io::detail {

using K = CGAL::Simple_cartesian<double>;

bool cgal_write(const std::string& file, const Mesh& mesh, bool binary) {
  std::vector<K::Point_3> pts;
  pts.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) pts.emplace_back(v.x, v.y, v.z);
  std::vector<std::array<std::size_t, 3>> tris;
  tris.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) tris.push_back({t[0], t[1], t[2]});
  return CGAL::IO::write_polygon_soup(
      file, pts, tris, CGAL::parameters::use_binary_mode(binary).stream_precision(17));
}

bool cgal_read(const std::string& file, Mesh& mesh, std::string& why) {
  std::vector<K::Point_3> pts;
  std::vector<std::vector<std::size_t>> polys;
  if (!CGAL::IO::read_polygon_soup(file, pts, polys, CGAL::parameters::verbose(false))) {
    why = "CGAL could not parse it";
    return false;
  }
  mesh.vertices.clear();
  mesh.triangles.clear();
  for (const auto& p : pts) mesh.vertices.push_back({p.x(), p.y(), p.z()});
  for (std::size_t f = 0; f < polys.size(); ++f) {
    const auto& poly = polys[f];
    if (poly.size() < 3) {
      why = "face " + std::to_string(f) + " has " + std::to_string(poly.size()) + " corners";
      return false;
    }
    for (std::size_t c : poly)
      if (c >= pts.size()) {
        why = "face " + std::to_string(f) + " refers to vertex " + std::to_string(c) + " of " +
              std::to_string(pts.size());
        return false;
      }
    for (std::size_t k = 1; k + 1 < poly.size(); ++k)
      mesh.triangles.push_back({static_cast<std::uint32_t>(poly[0]),
                                static_cast<std::uint32_t>(poly[k]),
                                static_cast<std::uint32_t>(poly[k + 1])});
  }
  return true;
}

}  // namespace cathflow::io::detail
