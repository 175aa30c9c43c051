// tests/reliability/frame_producer_restart_gl_test.cpp — the frame producer killed and
// restarted during a live (realtime) run: cathflow-grabber-sim writes the shared-memory frame
// ring, devices.FrameGrabberShm reads it, frames go through the cardiac phase to render.Overlay.
// The producer is killed with SIGKILL (no clean-up: its segment stays behind), then a new one is
// started under the same segment name. Checked:
// - the stall is shown within 200 ms: the grabber node's diagnostic message names the gone
//   producer in the run's progress snapshots (Executor::reports(), what the editor shows on the
//   node while the run goes on; the state itself turns to warning when the run ends); the
//   node's own measure (the producer's silence when it reported, on the
//   ring's clock) and the wall time from the kill to the snapshot are both <= 200 ms;
// - frames resume from the new producer in the same run (no restart of cathflow), sequence
//   numbers still increasing, the node saying it resumed;
// - the overlay marks the first frame after the gap "FRAMES INTERRUPTED" (it draws per frame,
//   so the image cannot change while no frame comes) and no frame before it.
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
  const std::size_t before_kill = frames_logged();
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
  const std::size_t during_gap = frames_logged();
  producer = start_producer(frames, segment);
  const bool resumed = wait_until([&] { return frames_logged() >= during_gap + 20; }, 15);
  ex.stop();
  run.join();
  ::kill(producer, SIGTERM);
  ::waitpid(producer, nullptr, 0);

  REQUIRE(first_frames);
  INFO(result.message);
  CHECK((result.status == RunStatus::Stopped || result.status == RunStatus::Ok));
  REQUIRE(shown);
  const auto [t_shown, message] = *gone_shown();
  const double wall_ms = std::chrono::duration<double, std::milli>(t_shown - killed).count();
  std::smatch m;
  REQUIRE(std::regex_search(message, m, std::regex("silent for ([0-9.]+) ms")));
  const double silence_ms = std::stod(m[1]);
  WARN("producer killed: the grabber node showed '" << message << "' " << wall_ms
                                                    << " ms after the kill (wall clock); the "
                                                       "producer had been silent "
                                                    << silence_ms << " ms by the ring's clock");
  CHECK(silence_ms <= 200);
  CHECK(wall_ms <= 200);
  CHECK(during_gap <= before_kill + 2);  // nothing arrived from the dead producer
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
  std::size_t interrupted = 0, first_interrupted = 0;
  for (std::size_t i = 0; i < log.frames.size(); ++i) {
    if (i > 0) CHECK(log.frames[i].seq > log.frames[i - 1].seq);  // no sequence reused
    if (i > 0) CHECK(log.frames[i].t_ns > log.frames[i - 1].t_ns);
    if (has_warning(log.frames[i].status, "FRAMES INTERRUPTED")) {
      if (interrupted++ == 0) first_interrupted = i;
    }
  }
  CHECK(interrupted == 1);
  CHECK(first_interrupted >= before_kill - 2);
  CHECK(first_interrupted <= during_gap + 2);
  CHECK(log.frames.size() >= during_gap + 20);
}
