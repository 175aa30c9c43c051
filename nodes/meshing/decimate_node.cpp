// nodes/meshing/decimate_node.cpp — meshing.Decimate: Garland–Heckbert quadric edge collapse
// (CGAL Surface_mesh_simplification; the work is in cgal_mesh_ops.cpp), the classic way to
// thin a marching-cubes mesh.
#include <cmath>
#include <memory>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "nodes/meshing/cgal_ops.hpp"

namespace cathflow::meshing {
namespace {

class Decimate final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("meshing.Decimate",
                    "Quadric edge collapse (Garland & Heckbert, CGAL) of each mesh to a ratio of "
                    "its triangles or to a triangle count. The input must be a manifold "
                    "triangle mesh; closed stays closed.")
        .input("mesh", "Mesh", "mesh to simplify (e.g. from meshing.MarchingCubes)")
        .output("mesh", "Mesh", "the simplified mesh, same frame and phase")
        .param(ParamDecl::choice("target", "ratio", {"ratio", "count"},
                                 "ratio: keep `ratio` of the triangles; count: keep `count`"))
        .param(ParamDecl::real("ratio", 0.1, "fraction of triangles to keep").range(0.001, 1))
        .param(ParamDecl::integer("count", 5000, "number of triangles to keep").range(4, 1e9))
        .param(ParamDecl::choice(
            "policy", "plane",
            {"plane", "probabilistic_plane", "triangle", "probabilistic_triangle"},
            "CGAL Garland–Heckbert quadric: classic plane quadrics, their "
            "probabilistic variant, or triangle quadrics"))
        .parallel();
  }
  void configure(const Params& p) override {
    by_ratio_ = p.get_enum("target") == "ratio";
    ratio_ = p.get_float("ratio");
    count_ = static_cast<std::size_t>(p.get_int("count"));
    const std::string pol = p.get_enum("policy");
    policy_ = pol == "plane"                 ? QuadricPolicy::Plane
              : pol == "probabilistic_plane" ? QuadricPolicy::ProbabilisticPlane
              : pol == "triangle"            ? QuadricPolicy::Triangle
                                             : QuadricPolicy::ProbabilisticTriangle;
  }
  void process(Context& ctx) override {
    const auto in = ctx.in<Mesh>("mesh");
    const std::size_t target =
        by_ratio_ ? static_cast<std::size_t>(std::llround(ratio_ * in->triangles.size())) : count_;
    const std::string phase =
        "phase " + std::to_string(in->phase_index) + " of " + std::to_string(in->phase_count);
    std::shared_ptr<Mesh> out;
    try {
      out = std::make_shared<Mesh>(decimate(*in, std::max<std::size_t>(4, target), policy_));
    } catch (const std::exception& e) {
      throw std::runtime_error(phase + ": " + e.what());
    }
    ctx.info(phase + ": " + std::to_string(in->triangles.size()) + " -> " +
             std::to_string(out->triangles.size()) + " triangles");
    ctx.emit<Mesh>("mesh", std::move(out));
  }

 private:
  bool by_ratio_ = true;
  double ratio_ = 0.1;
  std::size_t count_ = 5000;
  QuadricPolicy policy_ = QuadricPolicy::Plane;
};
CATHFLOW_REGISTER_NODE(Decimate);

}  // namespace
}  // namespace cathflow::meshing
