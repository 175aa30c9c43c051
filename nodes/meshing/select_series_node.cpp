// meshing.SelectSeries — picks which mesh path feeds what follows (the overlay, a viewer): the
// adaptive Delaunay surfaces of the contrast-enhanced path, the serial-section surfaces of the
// unenhanced (snake) path, or marching cubes. The choice is a param, so one saved procedure graph
// serves both kinds of MRI (`--set select.path=serial_sections`).
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/mesh.hpp"

namespace cathflow {
namespace {

class SelectSeries final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("meshing.SelectSeries",
                    "Forwards the mesh series of the chosen path (param `path`) and ignores the "
                    "others, so a graph can compute several mesh paths (for comparison) and feed "
                    "one to the overlay. The chosen input must be linked.")
        .optional_input("delaunay", "MeshSeries",
                        "series of the adaptive Delaunay path (contrast-enhanced MRI)")
        .optional_input("serial_sections", "MeshSeries",
                        "series of the snakes + serial-section path (unenhanced MRI)")
        .optional_input("marching_cubes", "MeshSeries", "series of marching cubes + decimation")
        .output("series", "MeshSeries", "the chosen series, unchanged (same payload)")
        .param(ParamDecl::choice("path", "delaunay",
                                 {"delaunay", "serial_sections", "marching_cubes"},
                                 "which input to forward"));
  }

  void configure(const Params& p) override { path_ = p.get_enum("path"); }

  void process(Context& ctx) override {
    if (!checked_) {
      checked_ = true;
      if (!ctx.is_connected(path_))
        throw std::runtime_error("param 'path' is '" + path_ + "' but input '" + path_ +
                                 "' has no link; link it or choose a linked path");
    }
    const Message& m = ctx.input(path_);
    if (m.empty() || m.payload == last_) return;
    last_ = m.payload;
    EmitMeta meta;
    meta.timestamp_ns = m.timestamp_ns;
    meta.seq = m.seq;
    meta.set = m.set;
    ctx.emit("series", m, meta);
  }

 private:
  std::string path_ = "delaunay";
  bool checked_ = false;
  std::shared_ptr<const void> last_;
};
CATHFLOW_REGISTER_NODE(SelectSeries);

}  // namespace
}  // namespace cathflow
