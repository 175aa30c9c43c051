// nodes/segmentation/slice_align_node.cpp — `segmentation.SliceAlign`: corrects the per-slice
// in-plane shifts (different breath-holds) of a cine stack before segmentation. Collects the
// phase set, estimates one shift per slice (slice_align.hpp) and re-emits the corrected phases as
// the same set, plus the estimated shifts as JSON.
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/slice_align.hpp"

namespace cathflow::segmentation {
namespace {

class SliceAlign final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "segmentation.SliceAlign",
               "Slice-misalignment correction of a cine short-axis stack (each slice from its "
               "own breath-hold): registers every slice to its neighbours by normalised "
               "cross-correlation of the slices' temporal standard-deviation images (the beating "
               "heart) in a region centred on the moving part, sub-pixel by a parabolic peak "
               "fit, pairs k/k+1 and k/k+2 solved by least squares with the anchor slice fixed; "
               "then resamples each slice (bilinear) so that it lines up with the anchor. "
               "Re-emits the phases as the same set.")
        .collect_input("volume", "Volume", "one volume per cardiac phase, as a set")
        .output("volume", "Volume", "the corrected phases, as the same set")
        .output("shifts", "String",
                "JSON (format cathflow-slice-shifts): per slice the estimated shift [along +i, "
                "along +j] in mm relative to the anchor, and each pair's measurement")
        .param(ParamDecl::real("max_shift_mm", 10, "search range between neighbouring slices")
                   .range(0.5, 50)
                   .with_unit("mm"))
        .param(ParamDecl::real("region_mm", 60,
                               "half-width of the square region the correlation uses, centred "
                               "on the moving part of the stack")
                   .range(5, 500)
                   .with_unit("mm"))
        .param(ParamDecl::integer("anchor", -1, "slice held fixed; -1 = the middle slice")
                   .range(-1, 1024))
        .param(ParamDecl::real("smooth_px", 1.0, "Gaussian smoothing of the feature images")
                   .range(0, 10))
        .param(ParamDecl::boolean("apply", true,
                                  "resample the slices; false: only estimate (volumes pass "
                                  "through unchanged)"));
  }

  void configure(const Params& p) override {
    o_.max_shift_mm = p.get_float("max_shift_mm");
    o_.region_mm = p.get_float("region_mm");
    o_.anchor = static_cast<int>(p.get_int("anchor"));
    o_.smooth_px = p.get_float("smooth_px");
    apply_ = p.get_bool("apply");
  }

  void process(Context& ctx) override {
    const auto set = ctx.input_set("volume");
    if (set.empty()) throw std::invalid_argument("input 'volume': an empty set");
    std::vector<std::shared_ptr<const Volume>> keep;
    std::vector<const Volume*> phases;
    for (const auto& m : set) {
      keep.push_back(m.as<Volume>());
      phases.push_back(keep.back().get());
    }
    SliceShifts s;
    try {
      s = estimate_slice_shifts(phases, o_);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("input 'volume': ") + e.what());
    }
    double worst = 0;
    for (const auto& v : s.shift_mm) worst = std::max({worst, std::abs(v[0]), std::abs(v[1])});
    ctx.info(std::to_string(s.shift_mm.size()) + " slices, anchor " + std::to_string(s.anchor) +
             ", largest shift component " + num(worst) + " mm");
    const int n = static_cast<int>(set.size());
    for (int p = 0; p < n; ++p) {
      EmitMeta meta;
      meta.timestamp_ns = set[static_cast<std::size_t>(p)].timestamp_ns;
      meta.seq = set[static_cast<std::size_t>(p)].seq;
      meta.set = set[static_cast<std::size_t>(p)].set;
      auto out = apply_ ? std::make_shared<const Volume>(apply_slice_shifts(*phases[p], s))
                        : keep[static_cast<std::size_t>(p)];
      ctx.emit<Volume>("volume", std::move(out), meta);
    }
    EmitMeta m0;
    m0.timestamp_ns = set[0].timestamp_ns;
    m0.seq = set[0].seq;
    ctx.emit<std::string>("shifts", std::make_shared<const std::string>(s.to_json().dump(2)), m0);
  }

 private:
  SliceAlignOptions o_;
  bool apply_ = true;
};
CATHFLOW_REGISTER_NODE(SliceAlign);

}  // namespace
}  // namespace cathflow::segmentation
