// nodes/meshing/contour_filter_node.cpp — meshing.ContourGaussianFilter: the paper's
// volume-preserving 1-D Gaussian contour filter across slices (Algorithm 1), one ContourStack
// per phase in, one out. The algorithm is in contour_filter.hpp.
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/contour.hpp"
#include "nodes/meshing/contour_filter.hpp"

namespace cathflow::meshing {
namespace {

class ContourGaussianFilter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "meshing.ContourGaussianFilter",
               "The paper's 1-D Gaussian contour filter (section 4, Algorithm 1): each contour "
               "point P_c moves, in its slice plane, to 0.25 P_u + 0.5 P_c + 0.25 P_l, where P_u "
               "and P_l are the nearest points on the contours of the slices above and below "
               "(slice_index + 1 and - 1). A point whose slice has no neighbour on one side "
               "(first and last slice, a missing slice, a slice without a matching contour) "
               "stays where it is, as in Algorithm 1. After each iteration the volume is "
               "restored: every contour is scaled about its own area centroid by "
               "beta = (V0/Vn)^(1/2) (in-plane scaling multiplies areas, hence the stack volume "
               "by beta^2), or each contour by its own area ratio. Samples and control points "
               "are filtered alike; flagged contours are left as they are and are not "
               "neighbours.")
        .input("contours", "ContourStack", "the contours of one phase (e.g. from snakes)")
        .output("contours", "ContourStack",
                "the smoothed contours, same slices, labels and diagnostics")
        .param(ParamDecl::integer("iterations", 2,
                                  "filter passes; the paper uses 2-4 (0 passes the stack through)")
                   .range(0, 100))
        .param(ParamDecl::boolean("preserve_volume", true,
                                  "rescale the contours after each pass (see mode); off shows "
                                  "the filter's shrinkage"))
        .param(ParamDecl::choice("mode", "stack", {"stack", "per_contour"},
                                 "volume preservation. stack: one factor for all contours keeps "
                                 "the stack volume (method of disks, mm^3), as in the paper; "
                                 "per_contour: each contour keeps its own area"))
        .param(ParamDecl::boolean("match_labels", true,
                                  "look for the nearest points only on neighbour contours of the "
                                  "same label (lv_endo with lv_endo ...); off: on all contours"))
        .parallel();
  }

  void configure(const Params& p) override {
    opt_.iterations = static_cast<int>(p.get_int("iterations"));
    const bool keep = p.get_bool("preserve_volume");
    const std::string mode = p.get_enum("mode");
    opt_.volume = !keep ? VolumeMode::None
                        : (mode == "per_contour" ? VolumeMode::PerContour : VolumeMode::Stack);
    opt_.match_labels = p.get_bool("match_labels");
  }

  void process(Context& ctx) override {
    const auto in = ctx.in<ContourStack>("contours");
    const std::string phase =
        "phase " + std::to_string(in->phase_index) + " of " + std::to_string(in->phase_count);
    ContourFilterReport rep;
    ContourStack out;
    try {
      out = gaussian_contour_filter(*in, opt_, &rep);
    } catch (const std::exception& e) {
      throw std::runtime_error("input 'contours', " + phase + ": " + e.what());
    }
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "%s: %d pass(es), volume %.1f -> %.1f ml, %zu point moves, %zu kept (no "
                  "neighbour slice)",
                  phase.c_str(), opt_.iterations, rep.volume_before_mm3 / 1000,
                  rep.volume_after_mm3 / 1000, rep.moved_points, rep.fixed_points);
    ctx.info(buf);
    ctx.emit<ContourStack>("contours", std::make_shared<const ContourStack>(std::move(out)));
  }

 private:
  ContourFilterOptions opt_;
};
CATHFLOW_REGISTER_NODE(ContourGaussianFilter);

}  // namespace
}  // namespace cathflow::meshing
