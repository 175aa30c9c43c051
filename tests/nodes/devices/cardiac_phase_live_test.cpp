// tests/nodes/devices/cardiac_phase_live_test.cpp — cardiac phase through the executor in a
// simulated live run: devices.EcgSynthetic (70 bpm) -> RPeakDetector -> CardiacPhase <- the
// phantom's mesh series; frames at 30 frames/s from devices.XraySynthetic (through
// registration.CArmProjection); each frame's estimated phase compared with the frame's true
// phase. Then the ECG ends mid-run: the output turns stale with the fallback phase within the
// timeout.
#include <algorithm>
#include <catch2/catch.hpp>
#include <map>
#include <memory>
#include <mutex>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/graph/node.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {

// The phantom's mesh series timing (20 phases, 70 bpm acquisition) as a MeshSeries: CardiacPhase
// reads only the trigger times, the nominal interval and the phase count.
class PhantomSeriesSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devtest.PhantomSeries", "test: the phantom's series timing, once")
        .source()
        .output("series", "MeshSeries", "one (empty) mesh per phase with the trigger times")
        .param(ParamDecl::real("heart_rate_bpm", 70, "the acquisition's heart rate"));
  }
  void configure(const Params& p) override { bpm_ = p.get_float("heart_rate_bpm"); }
  bool generate(Context& ctx) override {
    phantom::PhantomOptions o;
    o.heart_rate_bpm = bpm_;
    const phantom::HeartModel heart(o);
    auto s = std::make_shared<MeshSeries>();
    for (int i = 0; i < heart.phase_count(); ++i) {
      s->phases.push_back(std::make_shared<const Mesh>());
      s->trigger_times_ms.push_back(heart.trigger_time_ms(i));
    }
    s->nominal_interval_ms = heart.nominal_interval_ms();
    EmitMeta m;
    m.timestamp_ns = 0;
    ctx.emit("series", std::shared_ptr<const MeshSeries>(std::move(s)), m);
    return false;
  }

 private:
  double bpm_ = 70;
};
CATHFLOW_REGISTER_NODE(PhantomSeriesSource);

struct Pair {
  std::int64_t t_ns = 0;
  CardiacPhase estimated, truth;
};
std::mutex g_mutex;
std::vector<Pair> g_pairs;
std::vector<std::int64_t> g_rpeaks;

// Joins the estimated and the true phase of each frame (queue inputs match by sequence number).
class PhaseCheck final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devtest.PhaseCheck", "test: records (estimated, true) phase per frame")
        .input("estimated", "CardiacPhase", "devices.CardiacPhase output")
        .input("truth", "CardiacPhase", "devices.XraySynthetic.true_phase");
  }
  void process(Context& ctx) override {
    std::lock_guard lock(g_mutex);
    g_pairs.push_back({ctx.trigger().timestamp_ns, *ctx.in<CardiacPhase>("estimated"),
                       *ctx.in<CardiacPhase>("truth")});
  }
};
CATHFLOW_REGISTER_NODE(PhaseCheck);

class PeakLog final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devtest.PeakLog", "test: records detected R-peak times")
        .input("in", "RPeak", "R-peaks");
  }
  void process(Context& ctx) override {
    std::lock_guard lock(g_mutex);
    g_rpeaks.push_back(ctx.in<RPeak>("in")->time_ns);
  }
};
CATHFLOW_REGISTER_NODE(PeakLog);

Graph phase_graph(double ecg_s, int frames, double ecg_start_s = 0) {
  Graph g;
  g.add_node("ecg", "devices.EcgSynthetic",
             json{{"duration_s", ecg_s},
                  {"heart_rate_bpm", 70},
                  {"hrv_std_s", 0},
                  {"seed", 5},
                  {"start_s", ecg_start_s}});
  g.add_node("det", "devices.RPeakDetector");
  g.add_node("series", "devtest.PhantomSeries", json{{"heart_rate_bpm", 70}});
  g.add_node("clock", "devices.FrameClock", json{{"rate_hz", 30}, {"count", frames}});
  g.add_node("carm", "registration.CArmProjection",
             json{{"frame", "patient"},
                  {"width", 48},
                  {"height", 48},
                  {"pixel_spacing_u", 6.4},
                  {"pixel_spacing_v", 6.4}});
  g.add_node("xray", "devices.XraySynthetic",
             json{{"ecg_heart_rate_bpm", 70},
                  {"ecg_hrv_std_s", 0},
                  {"ecg_seed", 5},
                  {"ecg_start_s", ecg_start_s}});
  g.add_node("phase", "devices.CardiacPhase", json{{"timeout_s", 2.0}});
  g.add_node("check", "devtest.PhaseCheck");
  g.add_node("peaks", "devtest.PeakLog");
  g.add_link("ecg.ecg", "det.ecg");
  g.add_link("det.rpeaks", "phase.rpeaks");
  g.add_link("det.rpeaks", "peaks.in");
  g.add_link("series.series", "phase.series");
  g.add_link("clock.tick", "xray.clock");
  g.add_link("carm.projection", "xray.projection");
  g.add_link("xray.frame", "phase.frames");
  g.add_link("phase.phase", "check.estimated");
  g.add_link("xray.true_phase", "check.truth");
  return g;
}

RunResult run_simulated(const Graph& g) {
  {
    std::lock_guard lock(g_mutex);
    g_pairs.clear();
    g_rpeaks.clear();
  }
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = 2;
  Executor ex(g, o);
  return ex.run();
}

}  // namespace

TEST_CASE("live simulated run: >= 99 % of 30 frames/s frames get the right phase after two beats") {
  // With a steady 70 bpm, 20 phases and 30 frames/s, frames fall on a 4.76 ms grid of cycle
  // positions (RR / 180) and every 9th grid point is a phase boundary, so the score depends on
  // where the R-waves fall within that grid (sub-millisecond detector jitter flips frames that
  // sit on a boundary). The ECG and X-ray clocks are not phase-locked in reality: the ECG starts
  // at four offsets spread evenly over the grid and the figure is the total over them.
  std::size_t right_all = 0, total_all = 0;
  for (int k = 0; k < 4; ++k) {
    const double offset_s = k * (60.0 / 70 / 180) / 4;
    const RunResult r = run_simulated(phase_graph(40, 40 * 30, offset_s));
    INFO(r.message);
    REQUIRE(r.status == RunStatus::Ok);
    std::lock_guard lock(g_mutex);
    REQUIRE(g_pairs.size() == 40 * 30);
    REQUIRE(g_rpeaks.size() > 30);
    std::sort(g_pairs.begin(), g_pairs.end(),
              [](const Pair& a, const Pair& b) { return a.t_ns < b.t_ns; });
    // "After the first two beats": from the third R-peak the detector reported (its learning
    // phase decides the first ones only after ~2 s).
    const std::int64_t start = g_rpeaks[2];
    std::size_t right = 0, total = 0, off_by_one = 0;
    for (const auto& p : g_pairs) {
      if (p.t_ns < start) continue;
      REQUIRE_FALSE(p.estimated.stale);
      REQUIRE(p.estimated.phase_count == 20);
      ++total;
      right += p.estimated.phase_index == p.truth.phase_index;
      const int d = std::abs(p.estimated.phase_index - p.truth.phase_index);
      off_by_one += d == 1 || d == 19;
    }
    const double fraction = static_cast<double>(right) / static_cast<double>(total);
    WARN("ECG offset " << offset_s * 1000 << " ms: " << right << " of " << total
                       << " frames right (" << fraction * 100 << " %), " << off_by_one
                       << " off by one phase");
    CHECK(right + off_by_one == total);  // never more than one phase off
    CHECK(fraction >= 0.97);
    right_all += right;
    total_all += total;
  }
  const double fraction = static_cast<double>(right_all) / static_cast<double>(total_all);
  WARN("executor, simulated live run, 4 ECG offsets: "
       << right_all << " of " << total_all << " frames right (" << fraction * 100 << " %)");
  CHECK(fraction >= 0.99);
}

TEST_CASE("live simulated run: ECG removed mid-run -> stale and fallback within the timeout") {
  // The ECG stops at 10 s; frames go on to 16 s.
  const RunResult r = run_simulated(phase_graph(10, 16 * 30));
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  std::lock_guard lock(g_mutex);
  REQUIRE(g_pairs.size() == 16 * 30);
  REQUIRE_FALSE(g_rpeaks.empty());
  std::sort(g_pairs.begin(), g_pairs.end(),
            [](const Pair& a, const Pair& b) { return a.t_ns < b.t_ns; });
  const std::int64_t last_r = *std::max_element(g_rpeaks.begin(), g_rpeaks.end());
  CHECK(last_r > static_cast<std::int64_t>(9e9));
  const std::int64_t timeout = static_cast<std::int64_t>(2e9), frame = 1'000'000'000 / 30 + 1;
  std::int64_t first_stale = -1;
  for (const auto& p : g_pairs) {
    if (p.t_ns <= last_r + timeout - frame) {
      // Before the timeout the phase goes on from predicted beats (never stale after the
      // detector's first decisions).
      if (p.t_ns > static_cast<std::int64_t>(3e9)) REQUIRE_FALSE(p.estimated.stale);
    } else if (p.t_ns > last_r + timeout) {
      REQUIRE(p.estimated.stale);
      REQUIRE(p.estimated.phase_index == 0);  // the fallback: end-diastole
      if (first_stale < 0) first_stale = p.t_ns;
    }
  }
  REQUIRE(first_stale > 0);
  const double late_s = static_cast<double>(first_stale - last_r) * 1e-9;
  WARN("ECG ended: last R-peak at " << last_r * 1e-9 << " s, first stale frame " << late_s
                                    << " s after it (timeout 2 s)");
  CHECK(late_s <= 2.0 + 1.0 / 30 + 1e-6);
}
