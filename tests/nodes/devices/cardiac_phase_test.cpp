// tests/nodes/devices/cardiac_phase_test.cpp — cardiac phase for X-ray frame times from R-peaks:
// a synthetic 70 bpm ECG through the real detector, frames at 30 frames/s, compared with the
// phase computed from the true R-peaks; missed and ectopic beats; ECG loss -> stale fallback.
#include "nodes/devices/cardiac_phase.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/ecgsyn.hpp"
#include "nodes/devices/qrs_detector.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::devices;

namespace {

// The phase the same rule gives with perfect knowledge: the true last R and the true RR of the
// beat the frame lies in.
int true_phase(const std::vector<double>& r_times, double t, const std::vector<double>& trig,
               double nominal_ms) {
  std::size_t k = 0;
  while (k + 1 < r_times.size() && r_times[k + 1] <= t) ++k;
  const double rr = r_times[k + 1] - r_times[k];
  const double d_ms = (t - r_times[k]) * 1000 * nominal_ms / (rr * 1000);
  int idx = static_cast<int>(trig.size()) - 1;
  for (std::size_t i = 0; i < trig.size(); ++i)
    if (trig[i] <= d_ms) idx = static_cast<int>(i);
  return idx;
}

struct Sim {
  std::vector<double> truth;                          // true R times (s)
  std::vector<std::pair<double, double>> detections;  // (decision time, fiducial time)
};

Sim simulate(double bpm, double seconds, double ectopic, std::uint64_t seed) {
  EcgSynConfig c;
  c.sample_rate_hz = 1000;
  c.heart_rate_bpm = bpm;
  c.hrv_std_s = 0;
  c.noise_mv = 0.005;
  c.wander_mv = 0.05;
  c.ectopic_rate = ectopic;
  c.seed = seed;
  EcgSynthesizer syn(c);
  QrsDetectorConfig qc;
  qc.sample_rate_hz = 1000;
  QrsDetector det(qc);
  Sim s;
  std::vector<float> block;
  std::vector<QrsDetection> found;
  const int per = 40;  // 40 ms blocks
  for (int b = 0; b < seconds * 1000 / per; ++b) {
    block.clear();
    syn.generate(per, block);
    found.clear();
    det.push(block, found);
    const double decided = (b + 1) * per / 1000.0 - 0.001;
    for (const auto& d : found) s.detections.push_back({decided, d.position / 1000.0});
  }
  for (const auto& b : syn.beats()) s.truth.push_back(b.r_time_s);
  return s;
}

}  // namespace

TEST_CASE("70 bpm synthetic ECG, 30 frames/s: >= 99 % of frames get the right phase") {
  const Sim s = simulate(70, 60, 0, 11);
  // A cine series of 20 phases acquired at 60 bpm (nominal RR 1000 ms): RR scaling matters.
  std::vector<double> trig;
  for (int i = 0; i < 20; ++i) trig.push_back(50.0 * i);
  CardiacPhaseEstimator est;
  est.set_series(trig, 1000);
  std::size_t next_det = 0, right = 0, total = 0;
  // After the first two beats: from the moment two R-peaks are known (the detector's learning
  // phase makes its first decisions at 2 s) and the second true beat has passed.
  REQUIRE(s.detections.size() > 2);
  const double start = std::max(s.truth[1], s.detections[1].first);
  for (int f = 0; f < 60 * 30; ++f) {
    const double t = f / 30.0;
    // R-peaks become known at their decision time, in order, as in a live run.
    while (next_det < s.detections.size() && s.detections[next_det].first <= t) {
      est.add_rpeak(std::llround(s.detections[next_det].second * 1e9));
      ++next_det;
    }
    if (t < start || t > s.truth.back()) continue;
    const CardiacPhase p = est.phase_at(std::llround(t * 1e9));
    REQUIRE_FALSE(p.stale);
    ++total;
    right += p.phase_index == true_phase(s.truth, t, trig, 1000);
  }
  const double fraction = static_cast<double>(right) / total;
  WARN("cardiac phase: " << right << " of " << total << " frames right (" << fraction * 100
                         << " %), RR estimate " << est.rr_estimate_s() << " s");
  CHECK(fraction >= 0.99);
  CHECK(est.rr_estimate_s() == Approx(60.0 / 70).margin(0.002));
}

TEST_CASE("missed and ectopic beats do not disturb the RR estimate; predicted beats fill gaps") {
  CardiacPhaseEstimator est;
  std::vector<double> trig;
  for (int i = 0; i < 10; ++i) trig.push_back(80.0 * i);
  est.set_series(trig, 800);
  std::int64_t t = 0;
  const std::int64_t rr = 800'000'000;
  for (int i = 0; i < 10; ++i) est.add_rpeak(t += rr);
  CHECK(est.rr_estimate_s() == Approx(0.8));
  // A missed beat: the next R comes after 2 RR; the gap is predicted, the estimate unchanged.
  const CardiacPhase mid = est.phase_at(t + rr + 170'000'000);  // 170 ms into a predicted beat
  CHECK(mid.phase_index == 2);
  CHECK_FALSE(mid.stale);
  est.add_rpeak(t += 2 * rr);
  CHECK(est.rr_estimate_s() == Approx(0.8));
  // An ectopic beat: short then long interval.
  est.add_rpeak(t += rr * 55 / 100);
  est.add_rpeak(t += rr * 145 / 100);
  CHECK(est.rr_estimate_s() == Approx(0.8));
  CHECK(est.phase_at(t + 400'000'000).phase_index == 5);
}

TEST_CASE(
    "devices.CardiacPhase node: ECG removed mid-run -> stale and fallback within the timeout") {
  auto n = test::make_node("devices.CardiacPhase", json{{"timeout_s", 1.5}, {"fallback_phase", 3}});
  auto series = std::make_shared<MeshSeries>();
  for (int i = 0; i < 10; ++i) {
    series->phases.push_back(std::make_shared<Mesh>());
    series->trigger_times_ms.push_back(85.7 * i);
  }
  series->nominal_interval_ms = 857;
  n.ctx->set_input("series", test::message_of<MeshSeries>(series, 0));
  const std::int64_t rr = 857'000'000;
  std::int64_t last_r = 0;
  std::vector<CardiacPhase> got;
  // 10 s of frames at 30 frames/s; R-peaks (latest input) every RR until 5 s, then none.
  for (int f = 0; f < 300; ++f) {
    const std::int64_t t = f * 1'000'000'000LL / 30;
    const std::int64_t r = (t / rr) * rr;
    if (t < 5'000'000'000 && r > 0 && r != last_r && t - r > 200'000'000) {
      auto rp = std::make_shared<RPeak>();
      rp->time_ns = r;
      rp->decision_time_ns = r + 200'000'000;
      n.ctx->set_input("rpeaks", test::message_of<RPeak>(rp, rp->decision_time_ns, r / rr));
      last_r = r;
    }
    auto fr = std::make_shared<XrayFrame>();
    fr->timestamp_ns = t;
    n.ctx->set_input("frames", test::message_of<XrayFrame>(fr, t, static_cast<std::uint64_t>(f)));
    n.node->process(*n.ctx);
    const auto out = n.ctx->take("phase");
    REQUIRE(out.size() == 1);
    CHECK(out[0].seq == static_cast<std::uint64_t>(f));  // correlation kept
    got.push_back(*out[0].as<CardiacPhase>());
  }
  // Before the first R-peak is known: stale fallback.
  CHECK(got[0].stale);
  CHECK(got[0].phase_index == 3);
  // In the middle: live phases.
  for (int f = 60; f < 150; ++f) CHECK_FALSE(got[f].stale);
  // The last R-peak before the ECG stopped was at 4.285 s; from 4.285 + 1.5 s on, stale.
  const double last_peak_s = (5'000'000'000 / rr) * rr * 1e-9;
  for (int f = 0; f < 300; ++f) {
    const double t = f / 30.0;
    if (t > last_peak_s + 1.5 + 1e-9) {
      CHECK(got[f].stale);
      CHECK(got[f].phase_index == 3);
    } else if (t >= 1.1 && t < last_peak_s + 1.5 - 1e-9) {
      CHECK_FALSE(got[f].stale);
    }
  }
  // The executor's staleness flag on the R-peak input also forces the fallback.
  n.ctx->set_stale("rpeaks", true);
  auto fr = std::make_shared<XrayFrame>();
  fr->timestamp_ns = 4'400'000'000;
  n.ctx->set_input("frames", test::message_of<XrayFrame>(fr, fr->timestamp_ns, 999));
  n.node->process(*n.ctx);
  const auto out = n.ctx->take("phase");
  REQUIRE(out.size() == 1);
  CHECK(out[0].as<CardiacPhase>()->stale);
}

TEST_CASE("cardiac phase: bad series is a clear error") {
  CardiacPhaseEstimator est;
  CHECK_THROWS_WITH(est.set_series({}, 800), Catch::Contains("trigger times"));
  CHECK_THROWS_WITH(est.set_series({0, 50, 40}, 800), Catch::Contains("ascending"));
}
