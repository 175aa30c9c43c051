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
               "own breath-hold). method = centres (default): the LV blood pool's centre in each "
               "slice, found by gradient votes on the first (end-diastolic) phase weighted by the "
               "slice's temporal standard deviation (what beats), the vote peaks chosen as the "
               "best path through the stack (track = path) or slice by slice from the anchor "
               "(greedy); each slice is then moved so that its LV centre lies on the anchor's "
               "(keep_trend: only the jitter about a line through the centres, for an oblique "
               "heart). neighbours / pairs: normalised cross-correlation of the temporal-std "
               "images with the neighbours' average, or of neighbour pairs solved by least "
               "squares (sub-pixel by a parabolic fit). Slices without motion (beyond the apex) "
               "follow their neighbour. Resamples each slice (bilinear) and re-emits the phases "
               "as the same set."
               " On the patient-realism phantom it recovers the shifts to about 0.9 mm RMS; on "
               "real data check the `shifts` output before trusting it.")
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
        .param(ParamDecl::choice("method", "centres", {"centres", "neighbours", "pairs"},
                                 "centres: LV centres; neighbours: NCC with the neighbours' "
                                 "average; pairs: NCC of neighbour pairs, least squares"))
        .param(ParamDecl::choice("track", "path", {"path", "greedy"},
                                 "centres: path = the vote peaks with the best total strength "
                                 "minus smoothness x (jump / max_shift_mm)^2; greedy = the "
                                 "strongest peak near the previous slice's centre"))
        .param(ParamDecl::real("smoothness", 3.0, "centres, path: weight of the jump penalty")
                   .range(0, 100))
        .param(ParamDecl::boolean("keep_trend", false,
                                  "centres: keep a linear trend of the centres across the stack "
                                  "(an oblique heart), correcting only the jitter about it"))
        .param(ParamDecl::real("min_dynamic", 1.6,
                               "a slice is registered when its motion (95th percentile of the "
                               "temporal std in the region) is this many times its noise floor")
                   .range(1, 100))
        .param(ParamDecl::boolean("apply", true,
                                  "resample the slices; false: only estimate (volumes pass "
                                  "through unchanged)"));
  }

  void configure(const Params& p) override {
    o_.max_shift_mm = p.get_float("max_shift_mm");
    o_.region_mm = p.get_float("region_mm");
    o_.anchor = static_cast<int>(p.get_int("anchor"));
    o_.smooth_px = p.get_float("smooth_px");
    o_.method = p.get_enum("method");
    o_.keep_trend = p.get_bool("keep_trend");
    o_.track = p.get_enum("track");
    o_.smoothness = p.get_float("smoothness");
    o_.min_dynamic = p.get_float("min_dynamic");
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
