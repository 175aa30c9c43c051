// nodes/meshing/marching_cubes_node.cpp — meshing.MarchingCubes: the baseline surface of the
// paper's comparison (Lorensen & Cline), one mesh per phase.
#include <memory>

#include "nodes/meshing/marching_cubes.hpp"
#include "nodes/meshing/surface_common.hpp"

namespace cathflow::meshing {
namespace {

class MarchingCubes final : public Node {
 public:
  static NodeDecl declare() {
    return with_surface_inputs(
               NodeDecl("meshing.MarchingCubes",
                        "Marching cubes (Lorensen & Cline) iso-surface of each phase's "
                        "segmentation: a generated case table with one fixed rule for ambiguous "
                        "faces (inside voxels that touch only diagonally stay apart, matching "
                        "6-connected components), vertices welded on shared cube edges, the grid "
                        "padded with outside samples: a closed, crack-free, outward-oriented "
                        "2-manifold. Many small triangles: follow with meshing.Decimate."))
        .parallel();
  }
  void configure(const Params& p) override { sp_ = read_surface_params(p); }
  void process(Context& ctx) override {
    const auto labels = ctx.in<LabelVolume>("labels");
    std::string how;
    const SurfaceField f = surface_field_for(ctx, sp_, *labels, how);
    auto mesh = std::make_shared<Mesh>(marching_cubes(f.values.data(), f.geom, f.iso));
    stamp_phase(*mesh, labels->cine);
    ctx.info(phase_text(labels->cine) + ": " + how + ", " + std::to_string(mesh->triangles.size()) +
             " triangles, " + std::to_string(mesh->vertices.size()) + " vertices");
    ctx.emit<Mesh>("mesh", std::move(mesh));
  }

 private:
  SurfaceParams sp_;
};
CATHFLOW_REGISTER_NODE(MarchingCubes);

}  // namespace
}  // namespace cathflow::meshing
