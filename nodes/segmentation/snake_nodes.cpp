// nodes/segmentation/snake_nodes.cpp — segmentation.BSplineSnake (snakes evolved on the slices of
// one volume from given contours) and segmentation.SnakePropagation (from one start contour set,
// over the slices and through the cardiac cycle). The algorithms are in bspline_snake.hpp and
// snake_propagation.hpp.
#include <memory>
#include <sstream>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/contour.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/binary_ops.hpp"
#include "nodes/segmentation/snake_propagation.hpp"

namespace cathflow::snake {
namespace {

class BSplineSnake final : public Node {
 public:
  static NodeDecl declare() {
    return declare_snake_params(
        NodeDecl(
            "segmentation.BSplineSnake",
            "Closed cubic B-spline snakes (Jacob, Blu & Unser 2004) evolved on the slices of one "
            "volume: every slice of `initial` that holds contours gets them converged together "
            "(region contrast, gradient flux and regularity energies, evaluated as line "
            "integrals; L-BFGS, coarse to fine). Labels couple them: X_endo stays inside X_epi, "
            "different chambers do not overlap. Snakes that leave the image, collapse or "
            "self-intersect are flagged on their contour and reported as a warning.")
            .input("volume", "Volume", "the image volume (one phase)")
            .input("initial", "ContourStack",
                   "initial contours (patient mm) on some slices of that volume")
            .output("contours", "ContourStack",
                    "the converged contours, same slices and labels, with "
                    "control points, dense samples and diagnostics"));
  }
  void configure(const Params& p) override { sp_ = read_snake_params(p); }
  void process(Context& ctx) override {
    const auto v = ctx.in<Volume>("volume");
    const auto init = ctx.in<ContourStack>("initial");
    auto out = std::make_shared<ContourStack>();
    out->phase_index = v->cine.phase_index;
    out->phase_count = v->cine.phase_count;
    out->trigger_time_ms = v->cine.trigger_time_ms;
    out->nominal_interval_ms = v->cine.nominal_interval_ms;
    int flagged = 0;
    std::ostringstream warn;
    for (const auto& sl : init->slices) {
      if (sl.contours.empty()) continue;
      const int k = sl.slice_index;
      if (k < 0 || k >= v->geom.size[2])
        throw std::invalid_argument("input 'initial': slice " + std::to_string(k) +
                                    " is out of range: the volume has slices 0.." +
                                    std::to_string(v->geom.size[2] - 1) + "; " +
                                    segmentation::volume_bounds_text(v->geom));
      std::vector<SliceSnake> snakes;
      for (const auto& c : sl.contours) {
        SliceSnake s;
        s.label = c.label;
        s.polarity = polarity_for(c.label, sp_.polarity);
        s.control_points = control_points_from_contour(v->geom, k, c, sp_.control_points);
        snakes.push_back(std::move(s));
      }
      const auto res = run_slice(*v, k, snakes, sp_);
      ContourSlice cs = empty_contour_slice(v->geom, k);
      for (const auto& r : res) {
        cs.contours.push_back(to_contour(v->geom, k, r, v->geom.spacing[0] * v->geom.spacing[1]));
        if (r.flagged()) {
          ++flagged;
          warn << (flagged > 1 ? "; " : "") << "slice " << k << " '" << r.label << "': " << r.note;
        }
      }
      out->slices.push_back(std::move(cs));
    }
    if (flagged) ctx.warn(std::to_string(flagged) + " snake(s) flagged: " + warn.str());
    ctx.emit<ContourStack>("contours", std::move(out));
  }

 private:
  SnakeParams sp_;
};
CATHFLOW_REGISTER_NODE(BSplineSnake);

class SnakePropagation final : public Node {
 public:
  static NodeDecl declare() {
    return declare_snake_params(
               NodeDecl(
                   "segmentation.SnakePropagation",
                   "The unenhanced path of the paper: from initial contours on one slice of one "
                   "phase (e.g. segmentation.ManualContour), B-spline snakes converge there, are "
                   "propagated slice by slice up and down (each slice starts from its converged "
                   "neighbour) until the structure ends, then phase by phase through the cycle "
                   "on every slice reached. Stopping rule: a label ends at the first slice "
                   "where its snake is flagged, its contrast falls below end_contrast_fraction "
                   "of the start slice's, its area below end_area_fraction of the start "
                   "slice's or min_area_mm2, or its area grows more than max_area_growth times "
                   "over the neighbour's; in time, a slice/phase whose contrast falls below "
                   "end_phase_contrast_fraction of that slice's start-phase contrast has no "
                   "contour (the structure left the slab). Flagged snakes (left the image, "
                   "collapsed, self-intersecting) are kept with flagged = true, never silently "
                   "accepted; every slice/phase/label is in the diagnostics. Partial volume "
                   "(param partial_volume): a slab that the structure fills over a fraction f "
                   "of its depth shows f times the full inside-to-band contrast, whatever lies "
                   "beyond its end; so each accepted contour carries its slab's fill fraction "
                   "(its raw contrast over the highest of its label within two slices, at most "
                   "1), and the outermost contours of each structure carry the volume it still "
                   "has in the first slab beyond (the snake converged there, ended or a probe: "
                   "its fill, at most the end slab's, x min(its area, the end contour's) x "
                   "slice spacing: a structure tapers towards its ends), for "
                   "meshing.SerialSectionSurface's end caps.")
                   .collect_input("volumes", "Volume",
                                  "the phase volumes of the cine series (a complete set)")
                   .collect_input(
                       "initial", "ContourStack",
                       "initial contours, one stack per phase (a set); exactly one slice of one "
                       "phase may hold contours")
                   .output("contours", "ContourStack",
                           "one stack per phase, as a set in phase order")
                   .output(
                       "diagnostics", "String",
                       "JSON (cathflow-snake-diagnostics): per phase, slice and label: status ok | "
                       "flagged | ended, converged, iterations, energy, contrast, area_mm2, "
                       "mean_inside and mean_band (raw image units), note; for accepted "
                       "contours fill_fraction and the partial_volume_below/above_mm3 beyond "
                       "the structure's ends"))
        .param(ParamDecl::boolean("propagate_slices", true, "propagate to the neighbouring slices"))
        .param(ParamDecl::boolean("propagate_phases", true, "propagate through the phases"))
        .param(ParamDecl::real(
                   "end_area_fraction", 0.15,
                   "a structure ends where its area falls below this fraction of the start "
                   "slice's (slices) or of the slice's start-phase area (phases)")
                   .range(0, 1))
        .param(ParamDecl::real("end_contrast_fraction", 0.5,
                               "a structure ends at the slice where its contrast falls below this "
                               "fraction of the start slice's contrast")
                   .range(0, 1))
        .param(ParamDecl::real(
                   "end_phase_contrast_fraction", 0.7,
                   "at a phase, a slice has no contour when the contrast falls below this "
                   "fraction of that slice's start-phase contrast (structure left the slab)")
                   .range(0, 1))
        .param(ParamDecl::real(
                   "max_area_growth", 1.6,
                   "a structure ends at the slice where its area grows more than this factor "
                   "over the neighbouring slice's (a leak)")
                   .range(1, 100))
        .param(ParamDecl::real(
                   "init_shrink", 0.8,
                   "bright (blood-pool) snakes start on the next slice or phase from the "
                   "neighbour's contour scaled by this factor about its centroid (they expand "
                   "into a bright pool reliably, but may stay stuck outside one that shrank); "
                   "dark snakes start unscaled")
                   .range(0.3, 1.0))
        .param(ParamDecl::boolean(
            "partial_volume", true,
            "estimate each accepted contour's slab fill fraction and the structure's partial "
            "volume in the slab beyond each of its ends (one probe snake per end where the "
            "propagation did not run one), carried in the contours for the surface's end caps"));
  }
  void configure(const Params& p) override {
    sp_ = read_snake_params(p);
    pp_.propagate_slices = p.get_bool("propagate_slices");
    pp_.propagate_phases = p.get_bool("propagate_phases");
    pp_.end_area_fraction = p.get_float("end_area_fraction");
    pp_.end_contrast_fraction = p.get_float("end_contrast_fraction");
    pp_.end_phase_contrast_fraction = p.get_float("end_phase_contrast_fraction");
    pp_.max_area_growth = p.get_float("max_area_growth");
    pp_.init_shrink = p.get_float("init_shrink");
    pp_.partial_volume = p.get_bool("partial_volume");
  }
  void process(Context& ctx) override {
    const auto vset = ctx.input_set("volumes");
    const auto iset = ctx.input_set("initial");
    std::vector<std::shared_ptr<const Volume>> vols;
    for (const auto& m : vset) vols.push_back(m.as<Volume>());
    for (std::size_t i = 0; i < vols.size(); ++i)
      if (vols[i]->cine.phase_index != static_cast<int>(i))
        throw std::invalid_argument(
            "input 'volumes': message " + std::to_string(i) + " of the set is phase " +
            std::to_string(vols[i]->cine.phase_index) + ", expected phase " + std::to_string(i));
    std::vector<std::shared_ptr<const ContourStack>> init;
    for (const auto& m : iset) init.push_back(m.as<ContourStack>());
    PropagationResult r = propagate_snakes(
        vols, init, sp_, pp_, [&](double f) { ctx.progress(f); },
        [&] { return ctx.stop_requested(); });
    if (ctx.stop_requested()) return;
    if (r.flagged || r.not_converged)
      ctx.warn(std::to_string(r.flagged) + " flagged and " + std::to_string(r.not_converged) +
               " unconverged snake(s); see the diagnostics output");
    const int np = static_cast<int>(r.stacks.size());
    for (int p = 0; p < np; ++p) {
      EmitMeta meta;
      meta.timestamp_ns = vset[p].timestamp_ns;
      meta.seq = vset[p].seq;
      meta.set = SetInfo{vset[p].set.id, p, np};
      ctx.emit<ContourStack>("contours",
                             std::make_shared<const ContourStack>(std::move(r.stacks[p])), meta);
    }
    EmitMeta dm;
    dm.timestamp_ns = vset.empty() ? 0 : vset[0].timestamp_ns;
    dm.seq = vset.empty() ? 0 : vset[0].seq;
    ctx.emit<std::string>("diagnostics", std::make_shared<const std::string>(r.diagnostics.dump(2)),
                          dm);
  }

 private:
  SnakeParams sp_;
  PropagationParams pp_;
};
CATHFLOW_REGISTER_NODE(SnakePropagation);

}  // namespace
}  // namespace cathflow::snake
