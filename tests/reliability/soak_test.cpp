// tests/reliability/soak_test.cpp — the short version of bench/soak: a few simulated minutes of
// the procedure (30 frames/s, 1 kHz ECG, 60 Hz poses) on the simulated clock. Every frame is
// accounted for (joined + dropped = emitted), R-peaks and poses reach the join, one sample per
// simulated minute, open descriptors constant and memory bounded. The hour-long run is
// bench/soak; latency flatness is judged there (no timing assertions in tests).
#include <catch2/catch.hpp>

#include "bench/soak/soak_graph.hpp"

using namespace cathflow;

TEST_CASE("soak (short): 4 simulated minutes, every frame accounted for, fds and memory flat",
          "[reliability][soak]") {
  const soak::SoakResult r = soak::run(4 * 60, 64);
  INFO(r.run.message);
  REQUIRE(r.run.status == RunStatus::Ok);
  REQUIRE(r.minutes.size() == 4);
  const std::uint64_t joined = r.minutes.back().frames;
  CHECK(r.frames_emitted == 4 * 60 * 30);
  CHECK(joined + r.frame_drops == r.frames_emitted);
  CHECK(r.poses_emitted == 4 * 60 * 60);
  // The newest pose at the last frame (poses come twice per frame interval).
  CHECK(r.minutes.back().poses + 2 >= r.poses_emitted);
  // ~70 bpm for 4 minutes, minus the detector's learning phase.
  CHECK(r.minutes.back().rpeaks > 200);
  CHECK(r.minutes.back().rpeaks < 330);
  for (const auto& m : r.minutes) {
    INFO("minute " << m.minute << ": rss " << m.rss_mb << " MB, fds " << m.open_fds);
    CHECK(m.open_fds == r.minutes.front().open_fds);
    CHECK(m.rss_mb - r.minutes.front().rss_mb < 64);  // generous: bounded, not growing per frame
  }
}
