// tests/reliability/frame_producer_restart_gl_test.cpp — the frame producer killed and
// restarted during a live (realtime) run: cathflow-grabber-sim writes the shared-memory frame
// ring, devices.FrameGrabberShm reads it, frames go through the cardiac phase to render.Overlay.
// The producer is killed with SIGKILL (no clean-up: its segment stays behind), then a new one is
// started under the same segment name. Checked:
// - the stall is shown within 200 ms: the grabber node's diagnostic message names the gone
//   producer in the run's progress snapshots (Executor::reports(), what the editor shows on the
//   node while the run goes on; the state itself turns to warning when the run ends), with the
//   node's own measure (the producer's silence when it reported, on the ring's clock) <= 200 ms
//   (the wall time from the kill to the snapshot is reported too, not asserted: it also counts
//   the scheduling of the test's threads on a loaded machine);
// - frames resume from the new producer in the same run (no restart of cathflow), sequence
//   numbers still increasing, the node saying it resumed;
// - on the image: while no frame comes the grabber holds its last frame (sends it again every
//   hold_ms) and the overlay draws it marked "FRAMES STALLED" (one more red warning), the first
//   such drawing <= 200 ms after the last live frame's acquisition on the run clock; the first
//   frame of the new producer is marked "FRAMES INTERRUPTED", and none after it is held.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <regex>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "reliability/overlay_faults_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;
using Clock = std::chrono::steady_clock;

namespace {

// Four 8-bit 160 x 120 PGM images for the grabber simulator to play.
fs::path write_frames(const fs::path& dir) {
  for (int k = 0; k < 4; ++k) {
    std::ofstream f(dir / ("frame_" + std::to_string(k) + ".pgm"), std::ios::binary);
    f << "P5\n160 120\n255\n";
    for (int y = 0; y < 120; ++y)
      for (int x = 0; x < 160; ++x) f.put(static_cast<char>((x + y + 40 * k) & 0xFF));
  }
  return dir;
}

pid_t start_producer(const fs::path& frames, const std::string& segment) {
  const fs::path sim = binary_dir() / "bin/cathflow-grabber-sim";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl(sim.c_str(), sim.c_str(), "--source", frames.c_str(), "--segment", segment.c_str(),
            "--fps", "30", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

std::size_t frames_logged() {
  std::lock_guard l(fault_log().m);
  return fault_log().frames.size();
}

std::size_t live_frames_logged() {  // not the grabber's last-image hold
  std::lock_guard l(fault_log().m);
  std::size_t n = 0;
  for (const auto& f : fault_log().frames) n += !f.status.at("held").get<bool>();
  return n;
}

bool wait_until(const std::function<bool()>& ok, double timeout_s) {
  const auto end = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < end) {
    if (ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return ok();
}

}  // namespace

TEST_CASE(
    "Frame producer killed and restarted: stall shown within 200 ms, frames resume in "
    "the same run",
    "[reliability][frames][gl]") {
  const fs::path sim = binary_dir() / "bin/cathflow-grabber-sim";
  REQUIRE(fs::exists(sim));  // built with the project (apps/grabber_sim)
  const fs::path frames = write_frames(temp_dir("reliability_producer_frames"));
  const std::string segment = "/cathflow_test_restart_" + std::to_string(::getpid());
  fault_log().clear();

  Graph g;
  g.add_node("grabber", "devices.FrameGrabberShm",
             json{{"segment", segment}, {"open_timeout_s", 10.0}});
  g.add_node("series", "reliability.MovingSeries");
  g.add_node("carm", "registration.CArmProjection",
             json{{"frame", "patient"},
                  {"width", 160},
                  {"height", 120},
                  {"pixel_spacing_u", 2.0},
                  {"pixel_spacing_v", 2.0}});
  g.add_node("phase", "devices.CardiacPhase");
  g.add_node("overlay", "render.Overlay",
             json{{"mode", "outline"}, {"color", "#00ff00"}, {"frame_gap_s", 0.3}});
  g.add_node("log", "reliability.FrameLog");
  g.add_link("grabber.frames", "phase.frames");
  g.add_link("grabber.frames", "overlay.frame");
  g.add_link("series.series", "phase.series");
  g.add_link("phase.phase", "overlay.phase");
  g.add_link("series.series", "overlay.series");
  g.add_link("carm.projection", "overlay.projection");
  g.add_link("overlay.status", "log.status");
  g.add_link("overlay.image", "log.image");

  // The grabber node's state as the editor and the live status see it, with the wall time.
  std::mutex sm;
  std::vector<std::pair<Clock::time_point, NodeReport>> seen;
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Realtime;
  o.threads = 2;
  o.progress_interval = std::chrono::milliseconds(5);
  o.on_progress = [&](const std::vector<NodeReport>& rs) {
    const auto now = Clock::now();
    std::lock_guard l(sm);
    for (const auto& r : rs)
      if (r.id == "grabber") seen.emplace_back(now, r);
  };
  pid_t producer = start_producer(frames, segment);
  REQUIRE(producer > 0);
  Executor ex(g, o);
  RunResult result;
  std::thread run([&] { result = ex.run(); });

  const bool first_frames = wait_until([] { return frames_logged() >= 20; }, 15);
  const auto killed = Clock::now();
  ::kill(producer, SIGKILL);
  ::waitpid(producer, nullptr, 0);
  auto gone_shown = [&]() -> std::optional<std::pair<Clock::time_point, std::string>> {
    std::lock_guard l(sm);
    for (const auto& [t, r] : seen)
      if (t >= killed && r.state != NodeState::Error &&
          r.message.find("has gone") != std::string::npos)
        return std::make_pair(t, r.message);
    return std::nullopt;
  };
  const bool shown = wait_until([&] { return gone_shown().has_value(); }, 3);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::size_t live_before = live_frames_logged();
  producer = start_producer(frames, segment);
  const bool resumed = wait_until([&] { return live_frames_logged() >= live_before + 20; }, 15);
  ex.stop();
  run.join();
  ::kill(producer, SIGTERM);
  ::waitpid(producer, nullptr, 0);

  INFO(result.message);
  REQUIRE(first_frames);
  CHECK((result.status == RunStatus::Stopped || result.status == RunStatus::Ok));
  REQUIRE(shown);
  const auto [t_shown, message] = *gone_shown();
  const double wall_ms = std::chrono::duration<double, std::milli>(t_shown - killed).count();
  std::smatch match;
  REQUIRE(std::regex_search(message, match, std::regex("silent for ([0-9.]+) ms")));
  const double silence_ms = std::stod(match[1]);
  WARN("producer killed: the grabber node showed '" << message << "' " << wall_ms
                                                    << " ms after the kill (wall clock); the "
                                                       "producer had been silent "
                                                    << silence_ms << " ms by the ring's clock");
  // The 200 ms spec is checked on the timestamps of the data (the node's own measure on the
  // ring's clock here, the overlay's drawing time on the run clock below): the wall time from
  // the kill to the progress snapshot also counts the scheduling of the test's threads on a
  // loaded machine, so it is reported (above) rather than asserted.
  CHECK(silence_ms <= 200);
  REQUIRE(resumed);
  const NodeReport* gr = result.node("grabber");
  REQUIRE(gr != nullptr);
  CHECK(gr->state == NodeState::Warning);
  {
    std::lock_guard sl(sm);
    bool said_resumed = false;
    for (const auto& [t, r] : seen)
      said_resumed = said_resumed || (r.message.find("producer resumed") != std::string::npos &&
                                      r.message.find("restarted 1") != std::string::npos);
    CHECK(said_resumed);
  }

  auto& log = fault_log();
  std::lock_guard l(log.m);
  std::sort(log.frames.begin(), log.frames.end(),
            [](const FrameRecord& a, const FrameRecord& b) { return a.seq < b.seq; });
  const auto& fr = log.frames;
  for (std::size_t i = 1; i < fr.size(); ++i) {
    CHECK(fr[i].seq > fr[i - 1].seq);  // no sequence number reused across the restart
    CHECK(fr[i].t_ns >= fr[i - 1].t_ns);
  }
  // Live frames, then the last one held (marked on the image), then the new producer's frames.
  std::size_t k = 0;
  while (k < fr.size() && !fr[k].status.at("held").get<bool>()) ++k;
  REQUIRE(k >= 20);
  REQUIRE(k < fr.size());
  std::size_t m = k;
  while (m < fr.size() && fr[m].status.at("held").get<bool>()) ++m;
  REQUIRE(m < fr.size());
  const FrameRecord& last_live = fr[k - 1];
  for (std::size_t i = 0; i < k; ++i) CHECK_FALSE(has_warning(fr[i].status, "FRAMES"));
  for (std::size_t i = k; i < m; ++i) {
    INFO("held frame " << fr[i].status.dump());
    CHECK(has_warning(fr[i].status, "FRAMES STALLED"));
    CHECK(fr[i].status.at("frame_number") == last_live.status.at("frame_number"));
    CHECK(fr[i].t_ns == last_live.t_ns);
    CHECK(fr[i].warning_px > last_live.warning_px);  // one more red warning than live frames
  }
  const double stall_drawn_ms =
      (fr[k].status.at("drawn_at_s").get<double>() - fr[k].status.at("t_s").get<double>()) * 1e3;
  INFO("first new frame " << fr[m].status.dump());
  CHECK(has_warning(fr[m].status, "FRAMES INTERRUPTED"));
  std::size_t interrupted = 0, held_after = 0;
  for (std::size_t i = 0; i < fr.size(); ++i) {
    interrupted += has_warning(fr[i].status, "FRAMES INTERRUPTED");
    if (i > m) held_after += fr[i].status.at("held").get<bool>();
  }
  CHECK(interrupted == 1);
  CHECK(held_after == 0);
  CHECK(fr.size() >= m + 20);
  WARN("overlay: " << k << " live frames, then " << m - k
                   << " held frames marked FRAMES STALLED, the first drawn " << stall_drawn_ms
                   << " ms after the last live frame's acquisition (run clock), then "
                   << fr.size() - m << " frames of the restarted producer");
  CHECK(stall_drawn_ms <= 200);
  CHECK(m - k >= 3);
}
