// tests/reliability/ecg_unplugged_gl_test.cpp — the ECG unplugged for 5 s mid-procedure, then
// back, in a live graph on the simulated clock: synthetic ECG (70 bpm) -> an unplug window ->
// R-peak detector -> cardiac phase of each synthetic X-ray frame (30 frames/s) -> render.Overlay.
// Checked against the data's own timestamps and the frame's TRUE phase (devices.XraySynthetic
// runs the same heart model):
// - before: the right phases, no warning on the image;
// - unplugged: no later than the phase timeout after the last R-peak, every frame shows the
//   fallback phase, marked stale, with "NO ECG SYNC: FALLBACK PHASE" in the overlay's status and
//   red warning text in the image's warning band;
// - back: from two beats after the ECG's return, no warning, and the right phases again (the
//   R-peak detector resumes with its learned thresholds instead of a 2 s learning phase).
#include <algorithm>
#include <catch2/catch.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "reliability/overlay_faults_support.hpp"

using namespace cathflow;
using namespace cathflow::test;

namespace {

constexpr double kUnplugS = 6.0, kGapS = 5.0, kEndS = 16.0, kTimeoutS = 2.0;

Graph ecg_graph() {
  Graph g;
  g.add_node("ecg", "devices.EcgSynthetic",
             json{{"duration_s", kEndS}, {"heart_rate_bpm", 70}, {"hrv_std_s", 0}, {"seed", 5}});
  g.add_node("unplug", "reliability.Unplug", json{{"from_s", kUnplugS}, {"for_s", kGapS}});
  g.add_node("det", "devices.RPeakDetector");
  g.add_node("peaks", "reliability.PeakLog");
  g.add_node("series", "reliability.MovingSeries", json{{"heart_rate_bpm", 70}});
  g.add_node("clock", "devices.FrameClock",
             json{{"rate_hz", 30}, {"count", static_cast<int>(kEndS * 30)}});
  g.add_node("carm", "registration.CArmProjection",
             json{{"frame", "patient"},
                  {"width", 160},
                  {"height", 120},
                  {"pixel_spacing_u", 2.0},
                  {"pixel_spacing_v", 2.0}});
  g.add_node("xray", "devices.XraySynthetic",
             json{{"ecg_heart_rate_bpm", 70},
                  {"ecg_hrv_std_s", 0},
                  {"ecg_seed", 5},
                  {"noise", false},
                  {"catheter", false}});
  g.add_node("phase", "devices.CardiacPhase", json{{"timeout_s", kTimeoutS}});
  g.add_node("overlay", "render.Overlay",
             json{{"mode", "outline"}, {"color", "#00ff00"}, {"ecg_max_age_s", 1.0}});
  g.add_node("log", "reliability.FrameTruthLog");
  g.add_link("ecg.ecg", "unplug.in");
  g.add_link("unplug.out", "det.ecg");
  g.add_link("det.rpeaks", "peaks.in");
  g.add_link("det.rpeaks", "phase.rpeaks");
  g.add_link("series.series", "phase.series");
  g.add_link("clock.tick", "xray.clock");
  g.add_link("carm.projection", "xray.projection");
  g.add_link("xray.frame", "phase.frames");
  g.add_link("xray.frame", "overlay.frame");
  g.add_link("phase.phase", "overlay.phase");
  g.add_link("series.series", "overlay.series");
  g.add_link("carm.projection", "overlay.projection");
  g.add_link("unplug.out", "overlay.ecg");
  g.add_link("det.rpeaks", "overlay.rpeaks");
  g.add_link("overlay.status", "log.status");
  g.add_link("overlay.image", "log.image");
  g.add_link("xray.true_phase", "log.truth");
  return g;
}

}  // namespace

TEST_CASE(
    "ECG unplugged for 5 s: fallback phase marked within the timeout, right phases "
    "within two beats of its return",
    "[reliability][ecg][gl]") {
  fault_log().clear();
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = 2;
  Executor ex(ecg_graph(), o);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  // The detector says it bridged the gap instead of learning again.
  CHECK_THAT(r.node("det")->message,
             Catch::Contains("ECG gap") && Catch::Contains("resumes with its learned thresholds"));

  auto& log = fault_log();
  std::lock_guard l(log.m);
  REQUIRE(log.frames.size() == static_cast<std::size_t>(kEndS * 30));
  std::sort(log.frames.begin(), log.frames.end(),
            [](const FrameRecord& a, const FrameRecord& b) { return a.t_ns < b.t_ns; });
  std::sort(log.rpeaks.begin(), log.rpeaks.end());
  const auto s = [](double sec) { return static_cast<std::int64_t>(sec * 1e9); };
  std::int64_t last_r = -1, first_r_back = -1;
  for (auto t : log.rpeaks) {
    if (t < s(kUnplugS)) last_r = t;
    if (t >= s(kUnplugS + kGapS) && first_r_back < 0) first_r_back = t;
  }
  REQUIRE(last_r > s(kUnplugS - 1.0));
  REQUIRE(first_r_back > 0);
  const double rr = 60.0 / 70.0, frame_s = 1.0 / 30;
  const std::int64_t back = s(kUnplugS + kGapS), resumed_by = back + s(2 * rr);

  std::size_t before = 0, before_right = 0, lost = 0, after = 0, after_right = 0;
  std::int64_t first_stale = -1, first_good_after = -1;
  for (const auto& f : log.frames) {
    const auto& st = f.status;
    const bool stale = st.at("phase_stale").get<bool>();
    const int est = st.at("phase").get<int>(), truth = f.truth.phase_index;
    const int off = std::min(std::abs(est - truth), 20 - std::abs(est - truth));
    INFO("frame at " << f.t_ns * 1e-9 << " s: " << st.dump());
    if (f.t_ns >= s(3.0) && f.t_ns < s(kUnplugS)) {  // after the detector's learning phase
      ++before;
      before_right += est == truth;
      CHECK_FALSE(stale);
      CHECK(off <= 1);
      CHECK(st.at("warnings").empty());
      CHECK(f.warning_px == 0);
    }
    if (f.t_ns >= s(kUnplugS) && f.t_ns < back) {
      if (stale && first_stale < 0) first_stale = f.t_ns;
      if (f.t_ns > last_r + s(kTimeoutS)) {  // past the timeout: fallback, marked, on the image
        ++lost;
        CHECK(stale);
        CHECK(est == 0);
        CHECK(st.at("drawn_phase") == 0);
        CHECK(has_warning(st, "NO ECG SYNC: FALLBACK PHASE"));
        CHECK(f.warning_px > 100);
      }
    }
    if (f.t_ns >= back) {
      if (!stale && first_good_after < 0) first_good_after = f.t_ns;
      if (f.t_ns >= resumed_by) {
        ++after;
        after_right += est == truth;
        CHECK_FALSE(stale);
        CHECK(off <= 1);
        CHECK(st.at("warnings").empty());
        CHECK(f.warning_px == 0);
      }
    }
  }
  REQUIRE(first_stale > 0);
  REQUIRE(first_good_after > 0);
  const double mark_s = (first_stale - last_r) * 1e-9;
  const double resume_s = (first_good_after - back) * 1e-9;
  WARN("ECG unplugged at " << kUnplugS << " s: last R-peak " << last_r * 1e-9
                           << " s, fallback marked " << mark_s << " s after it (timeout "
                           << kTimeoutS << " s); ECG back at " << back * 1e-9 << " s, first R-peak "
                           << first_r_back * 1e-9 << " s, phases resumed " << resume_s
                           << " s after the return (two beats = " << 2 * rr
                           << " s); right phases: " << before_right << "/" << before << " before, "
                           << after_right << "/" << after << " after");
  CHECK(mark_s <= kTimeoutS + frame_s + 1e-6);
  CHECK(lost > 60);
  CHECK(resume_s <= 2 * rr);
  CHECK(before > 60);
  CHECK(after > 90);
  CHECK(static_cast<double>(before_right) >= 0.95 * before);
  CHECK(static_cast<double>(after_right) >= 0.95 * after);
}
