// nodes/meshing/delaunay_surface_node.cpp — meshing.DelaunaySurface: the paper's adaptive
// Delaunay-based surface extraction (section 3) with CGAL Mesh_3; one mesh per phase with about
// a tenth of marching cubes' triangles. The CGAL work is in cgal_surface.cpp.
#include <cstdio>
#include <memory>

#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/surface_common.hpp"

namespace cathflow::meshing {
namespace {

class DelaunaySurface final : public Node {
 public:
  static NodeDecl declare() {
    return with_surface_inputs(
               NodeDecl("meshing.DelaunaySurface",
                        "Adaptive Delaunay surface extraction (CGAL Mesh_3 restricted Delaunay "
                        "refinement of the field's iso-surface, surface facets only, manifold "
                        "option): triangles no smaller than the detail needs, every angle at "
                        "least `facet_angle`. Closed, outward-oriented mesh in patient mm. "
                        "Deterministic for a seed."))
        .param(ParamDecl::real("facet_angle", 30, "lower bound on every facet angle")
                   .range(1, 30)
                   .with_unit("deg"))
        .param(ParamDecl::real("facet_size", 6,
                               "upper bound on the radius of each facet's surface Delaunay ball "
                               "(about the triangle circumradius)")
                   .range(0.1, 100)
                   .with_unit("mm"))
        .param(ParamDecl::real("facet_distance", 0.2,
                               "upper bound on the distance between a facet's circumcentre and "
                               "the surface (how closely the mesh follows curvature)")
                   .range(0.01, 20)
                   .with_unit("mm"))
        .param(ParamDecl::integer("seed", 1, "random seed of the refinement (initial points)")
                   .range(0, 4294967295.0))
        .parallel();
  }
  void configure(const Params& p) override {
    sp_ = read_surface_params(p);
    o_.facet_angle_deg = p.get_float("facet_angle");
    o_.facet_size_mm = p.get_float("facet_size");
    o_.facet_distance_mm = p.get_float("facet_distance");
    o_.seed = static_cast<std::uint64_t>(p.get_int("seed"));
  }
  void process(Context& ctx) override {
    const auto labels = ctx.in<LabelVolume>("labels");
    std::string how;
    const SurfaceField f = surface_field_for(ctx, sp_, *labels, how);
    std::shared_ptr<Mesh> mesh;
    try {
      mesh = std::make_shared<Mesh>(delaunay_surface(f.values, f.geom, f.iso, o_));
    } catch (const std::exception& e) {
      throw std::runtime_error(phase_text(labels->cine) + ": " + e.what());
    }
    stamp_phase(*mesh, labels->cine);
    ctx.info(phase_text(labels->cine) + ": " + how + ", " + std::to_string(mesh->triangles.size()) +
             " triangles, " + std::to_string(mesh->vertices.size()) + " vertices");
    ctx.emit<Mesh>("mesh", std::move(mesh));
  }

 private:
  SurfaceParams sp_;
  DelaunayOptions o_;
};
CATHFLOW_REGISTER_NODE(DelaunaySurface);

}  // namespace
}  // namespace cathflow::meshing
