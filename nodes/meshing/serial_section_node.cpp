// nodes/meshing/serial_section_node.cpp — meshing.SerialSectionSurface: Boissonnat's Delaunay
// reconstruction of one closed surface per phase from its ContourStack. The algorithm is in
// serial_sections.hpp (CGAL in serial_sections_cgal.cpp).
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/contour.hpp"
#include "core/types/mesh.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "nodes/meshing/serial_sections.hpp"

namespace cathflow::meshing {
namespace {

class SerialSectionSurface final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("meshing.SerialSectionSurface",
                    "Surface from serial sections (Boissonnat 1988): per slice a CGAL constrained "
                    "Delaunay triangulation of its contours (made conforming, inside by nesting "
                    "parity, so several contours, holes and islands are allowed); per pair of "
                    "consecutive slices a CGAL 3-D Delaunay tetrahedrisation of both slices' "
                    "points, whose tetrahedra are solid when their triangle (3+1) or both edges "
                    "(2+2) are inside their slice's region; the triangles between solid and "
                    "non-solid tetrahedra form the surface. A contour with no counterpart on the "
                    "next slice (a branch or hole that ends) gets its medial point added there "
                    "(Boissonnat & Geiger 1993) and closes as a cone. The end slices are extruded "
                    "outward and capped. The mesh passes through every contour point.")
        .input("contours", "ContourStack", "the (smoothed) contours of one phase")
        .output("mesh", "Mesh",
                "closed, outward-oriented triangle mesh in patient mm, with the stack's phase "
                "index and trigger time")
        .param(ParamDecl::choice(
            "end_caps", "partial_volume", {"partial_volume", "fixed"},
            "how far the first and last slices are extruded outward before they are capped. "
            "partial_volume: from the partial-volume estimates the snakes carry in the end "
            "contours (segmentation.SnakePropagation: the fill fraction f of the end slab and "
            "the volume V the structure still has in the slab beyond), so the end stands for "
            "what the image shows: extrusion = sum A (f - 1/2) spacing + V over sum A (A the "
            "contour areas), at least 2 % of the spacing; ends without estimates use "
            "end_thickness. fixed: always end_thickness"))
        .param(ParamDecl::real("end_thickness", 0.0,
                               "fixed outward extrusion of the first and last slices before they "
                               "are capped (end_caps fixed, or an end whose contours carry no "
                               "partial-volume estimate); 0 = half the median slice spacing (the "
                               "slab each contour stands for: the volume is then the method of "
                               "disks at the ends). A one-slice stack needs a value > 0")
                   .range(0, 100)
                   .with_unit("mm"))
        .param(ParamDecl::boolean("skip_flagged", true,
                                  "ignore contours the segmentation flagged (left the image, "
                                  "collapsed, self-intersecting)"))
        .param(ParamDecl::boolean("medial_points", true,
                                  "add the medial point of a contour without counterpart on "
                                  "the neighbour slice (off: such branches are bridged to "
                                  "whatever the tetrahedrisation joins them to)"))
        .param(ParamDecl::real("nominal_interval", 0.0,
                               "RR interval stamped on the meshes; 0 = the contours' own (the "
                               "volume's NominalInterval (0018,1062), carried by the snakes)")
                   .range(0, 10000)
                   .with_unit("ms"))
        .parallel();
  }

  void configure(const Params& p) override {
    opt_.end_thickness_mm = p.get_float("end_thickness");
    opt_.end_caps = p.get_enum("end_caps") == "fixed" ? EndCaps::Fixed : EndCaps::PartialVolume;
    opt_.skip_flagged = p.get_bool("skip_flagged");
    opt_.add_medial_points = p.get_bool("medial_points");
    interval_ms_ = p.get_float("nominal_interval");
  }

  void process(Context& ctx) override {
    const auto in = ctx.in<ContourStack>("contours");
    const std::string phase =
        "phase " + std::to_string(in->phase_index) + " of " + std::to_string(in->phase_count);
    SerialSectionReport rep;
    Mesh m;
    try {
      m = serial_section_surface(*in, opt_, &rep);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("input 'contours', " + phase + ": " + e.what());
    } catch (const std::exception& e) {
      throw std::runtime_error("input 'contours', " + phase + ": " + e.what());
    }
    if (interval_ms_ > 0) m.nominal_interval_ms = interval_ms_;
    char buf[300];
    std::snprintf(
        buf, sizeof buf,
        "%s: %zu slices, %zu contours, %zu points (+%zu on contour edges, +%zu "
        "medial), %zu of %zu tetrahedra solid (%zu flipped for manifoldness), %zu triangles, "
        "end caps %.2f / %.2f mm",
        phase.c_str(), rep.slices, rep.contours, rep.input_points, rep.conforming_points,
        rep.medial_points, rep.solid_tetrahedra, rep.tetrahedra, rep.repair_flips,
        m.triangles.size(), rep.end_thickness_mm[0], rep.end_thickness_mm[1]);
    ctx.info(buf);
    if (rep.skipped_contours) {
      std::string w = phase + ": " + std::to_string(rep.skipped_contours) + " contour(s) skipped";
      for (const auto& n : rep.notes)
        if (n.find("skipped") != std::string::npos) w += "; " + n;
      ctx.warn(w);
    }
    for (const auto& n : rep.notes)
      if (n.find("skipped") == std::string::npos) ctx.info(phase + ": " + n);
    const Topology topo = analyse_topology(m);
    if (!topo.closed() || !topo.manifold())
      ctx.warn(phase + ": the surface is not a closed 2-manifold (" +
               std::to_string(topo.boundary_edges) + " boundary edges, " +
               std::to_string(topo.nonmanifold_edges) + " non-manifold edges, " +
               std::to_string(topo.nonmanifold_vertices) +
               " non-manifold vertices): contours too far from corresponding for the repair");
    ctx.emit<Mesh>("mesh", std::make_shared<const Mesh>(std::move(m)));
  }

 private:
  SerialSectionOptions opt_;
  double interval_ms_ = 0;
};
CATHFLOW_REGISTER_NODE(SerialSectionSurface);

}  // namespace
}  // namespace cathflow::meshing
