// nodes/devices/cardiac_phase_node.cpp — devices.CardiacPhase: the mesh-series phase for each
// X-ray frame's time, from the R-peak stream (rule in cardiac_phase.hpp).
#include <limits>
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/cardiac_phase.hpp"

namespace cathflow::devices {
namespace {

class CardiacPhaseNode final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.CardiacPhase",
               "Gives each X-ray frame the phase of the mesh series that matches its moment in "
               "the cardiac cycle. Time since the last R-peak, with beats predicted at the "
               "current RR when the next detection is late or missing (d mod RR); the RR is the "
               "median of the last 8 plausible R-R intervals (70-140 % of the median), so missed "
               "and ectopic beats do not disturb it. RR scaling rule: with a nominal interval in "
               "the series, d is scaled linearly, d' = d x nominal / RR; the phase is the last "
               "one whose trigger time is <= d'. No R-peak within `timeout_s` before the frame: "
               "the fallback phase, marked stale. The output keeps the frame's timestamp and "
               "sequence number, so it joins the frame again downstream.")
        .input("series", "MeshSeries", "the phase meshes with their trigger times",
               InputPolicy::Latest)
        .optional_input("rpeaks", "RPeak", "detected R-peaks (newest held)", InputPolicy::Latest)
        .input("frames", "XrayFrame", "frames whose phase is wanted (their timestamps)")
        .output("phase", "CardiacPhase", "the phase for each frame")
        .param(ParamDecl::real("timeout_s", 2.0,
                               "no R-peak for longer than this: fallback phase, stale")
                   .range(0.3, 60)
                   .with_unit("s"))
        .param(ParamDecl::integer("fallback_phase", 0,
                                  "phase shown without ECG (0 = end-diastole, the R-wave "
                                  "trigger; clamped to the series)")
                   .range(0, 1000));
  }

  void configure(const Params& p) override {
    CardiacPhaseConfig c;
    c.timeout_s = p.get_float("timeout_s");
    c.fallback_phase = static_cast<int>(p.get_int("fallback_phase"));
    est_ = CardiacPhaseEstimator(c);
  }

  void process(Context& ctx) override {
    const Message& sm = ctx.input("series");
    if (sm.payload.get() != series_seen_) {
      const auto s = sm.as<MeshSeries>();
      std::vector<double> trig = s->trigger_times_ms;
      if (trig.empty())  // no timing: spread the phases evenly over the nominal interval
        for (std::size_t i = 0; i < s->phases.size(); ++i)
          trig.push_back(s->nominal_interval_ms * static_cast<double>(i) /
                         static_cast<double>(s->phases.size()));
      try {
        est_.set_series(std::move(trig), s->nominal_interval_ms);
      } catch (const std::exception& e) {
        throw std::runtime_error(std::string("input 'series': ") + e.what());
      }
      series_seen_ = sm.payload.get();
    }
    if (ctx.has_input("rpeaks")) {
      const auto r = ctx.in<RPeak>("rpeaks");
      est_.add_rpeak(r->time_ns, r->rr_s);
    }
    const auto frame = ctx.in<XrayFrame>("frames");
    const std::int64_t t =
        frame->timestamp_ns != 0 ? frame->timestamp_ns : ctx.trigger().timestamp_ns;
    CardiacPhase ph = est_.phase_at(t);
    if (!ph.stale && ctx.has_input("rpeaks") && ctx.is_stale("rpeaks")) {
      ph = est_.phase_at(std::numeric_limits<std::int64_t>::max() / 2);  // forces the fallback
      ph.frame_time_ns = t;
    }
    ctx.emit("phase", std::make_shared<const CardiacPhase>(ph));
  }

 private:
  CardiacPhaseEstimator est_;
  const void* series_seen_ = nullptr;
};
CATHFLOW_REGISTER_NODE(CardiacPhaseNode);

}  // namespace
}  // namespace cathflow::devices
