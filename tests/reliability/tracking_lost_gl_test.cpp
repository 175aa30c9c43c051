// tests/reliability/tracking_lost_gl_test.cpp — the tracking stream lost during a live run on
// the simulated clock: recorded C-arm poses (devices.TrackingStream, a CSV file) move the
// projection of render.Overlay; the tracker then reports the marker not visible for 1.5 s with
// poses that keep moving (what a naive chain would follow), tracks again, and finally the stream
// stops altogether. Checked per frame, against the poses' own timestamps:
// - tracking good: the mesh follows the poses, no tracking warning;
// - marker lost: "TRACKING LOST: POSE FROZEN" in the overlay's status and red text in the image,
//   and the mesh stays exactly where the last good pose put it (projection_t_s not newer);
// - tracking back: the mesh follows again (it jumps away from the frozen place: the projection
//   input had moved, so the freeze was the overlay's);
// - stream stopped: after tracking_max_age_s, "TRACKING STALE ... POSE FROZEN", the mesh held.
// Then the same live over OpenIGTLink in a realtime run: an in-process tracking server streams
// moving C-arm TRANSFORMs at 60 Hz and falls silent; devices.TrackingStream marks the poses not
// valid after its timeout (they carry the last matrix, so here the freeze is the tracking
// node's; the file case above is the one where only the overlay can freeze) and the overlay says
// so within the timeout plus a frame.
#include <igtlServerSocket.h>
#include <igtlTransformMessage.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <random>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "reliability/overlay_faults_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;

namespace {

constexpr double kLostFrom = 3.0, kLostTo = 4.5, kStreamEnd = 5.5, kEnd = 8.0, kMaxAge = 0.5;

igtl::ServerSocket::Pointer open_server(int& port) {
  std::mt19937 rng(
      static_cast<unsigned>(std::chrono::steady_clock::now().time_since_epoch().count()));
  for (int attempt = 0; attempt < 50; ++attempt) {
    port = 20000 + static_cast<int>(rng() % 40000);
    igtl::ServerSocket::Pointer s = igtl::ServerSocket::New();
    if (s->CreateServer(port) >= 0) return s;
  }
  FAIL("no free TCP port for the test server");
  return {};
}

void send_carm(igtl::ClientSocket* c, double x_mm) {
  igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
  m->SetDeviceName("CArmToTracker");
  igtl::Matrix4x4 mat;
  igtl::IdentityMatrix(mat);
  mat[0][3] = static_cast<float>(x_mm);
  m->SetMatrix(mat);
  m->Pack();
  c->Send(m->GetPackPointer(), m->GetPackSize());
}

Graph overlay_graph(json pose_source, int frames, double max_age_s) {
  Graph g;
  g.add_node("frames", "reliability.BlackFrames",
             json{{"width", 160}, {"height", 120}, {"count", frames}});
  g.add_node("poses", "devices.TrackingStream", std::move(pose_source));
  g.add_node("carm", "registration.CArmProjection",
             json{{"frame", "patient"},
                  {"width", 160},
                  {"height", 120},
                  {"pixel_spacing_u", 2.0},
                  {"pixel_spacing_v", 2.0}});
  g.add_node("follow", "reliability.PoseProjection");
  g.add_node("series", "reliability.MovingSeries");
  g.add_node("phase", "devices.CardiacPhase");
  g.add_node("overlay", "render.Overlay",
             json{{"mode", "outline"},
                  {"color", "#00ff00"},
                  {"line_width", 1},
                  {"tracking_max_age_s", max_age_s}});
  g.add_node("log", "reliability.FrameLog");
  g.add_link("poses.poses", "follow.pose");
  g.add_link("carm.projection", "follow.base");
  g.add_link("follow.projection", "overlay.projection");
  g.add_link("poses.poses", "overlay.pose");
  g.add_link("frames.frames", "phase.frames");
  g.add_link("frames.frames", "overlay.frame");
  g.add_link("series.series", "phase.series");
  g.add_link("series.series", "overlay.series");
  g.add_link("phase.phase", "overlay.phase");
  g.add_link("overlay.status", "log.status");
  g.add_link("overlay.image", "log.image");
  return g;
}

// C-arm poses at 30 Hz: a translation of 8 mm/s along x; "not visible" rows keep moving.
fs::path write_poses(const fs::path& dir) {
  const fs::path p = dir / "poses.csv";
  std::ofstream f(p);
  f << "time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz\n";
  for (int i = 0; i * (1.0 / 30) < kStreamEnd; ++i) {
    const double t = i / 30.0;
    const bool valid = !(t >= kLostFrom && t < kLostTo);
    f << t << ",carm," << (valid ? 1 : 0) << ",1,0,0," << 8.0 * t << ",0,1,0,0,0,0,1,0\n";
  }
  return p;
}

}  // namespace

TEST_CASE("Tracking stream lost: the overlay freezes the last pose and says so",
          "[reliability][tracking][gl]") {
  const fs::path dir = temp_dir("reliability_tracking_lost");
  fault_log().clear();
  const Graph g = overlay_graph(json{{"path", write_poses(dir).string()}},
                                static_cast<int>(kEnd * 30), kMaxAge);
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = 2;
  Executor ex(g, o);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);

  auto& log = fault_log();
  std::lock_guard l(log.m);
  REQUIRE(log.frames.size() == static_cast<std::size_t>(kEnd * 30));
  std::sort(log.frames.begin(), log.frames.end(),
            [](const FrameRecord& a, const FrameRecord& b) { return a.t_ns < b.t_ns; });
  const FrameRecord* first_ok = nullptr;
  const FrameRecord* last_ok = nullptr;          // before the marker was lost
  const FrameRecord* last_before_end = nullptr;  // before the stream stopped
  std::size_t lost = 0, back = 0, stale = 0;
  double max_back_jump = 0;
  for (const auto& f : log.frames) {
    const double t = f.t_ns * 1e-9;
    const auto& st = f.status;
    INFO("frame at " << t << " s: " << st.dump() << ", mesh " << f.mesh.pixels << " px at ("
                     << f.mesh.cx << ", " << f.mesh.cy << ")");
    REQUIRE(f.mesh.pixels > 50);
    if (t >= 0.5 && t < kLostFrom) {
      CHECK(st.at("tracking") == "ok");
      CHECK_FALSE(has_warning(st, "TRACKING"));
      if (!first_ok) first_ok = &f;
      last_ok = &f;
    } else if (t > kLostFrom + 0.05 && t < kLostTo) {
      ++lost;
      REQUIRE(last_ok != nullptr);
      CHECK(st.at("tracking") == "lost");
      CHECK(has_warning(st, "TRACKING LOST: POSE FROZEN"));
      CHECK(f.warning_px > 100);
      CHECK(st.at("projection_t_s").get<double>() <= kLostFrom);
      CHECK(std::abs(f.mesh.cx - last_ok->mesh.cx) < 0.5);
      CHECK(std::abs(f.mesh.cy - last_ok->mesh.cy) < 0.5);
    } else if (t > kLostTo + 0.05 && t < kStreamEnd) {
      ++back;
      CHECK(st.at("tracking") == "ok");
      CHECK_FALSE(has_warning(st, "TRACKING"));
      max_back_jump = std::max(max_back_jump, std::abs(f.mesh.cx - last_ok->mesh.cx));
      last_before_end = &f;
    } else if (t > kStreamEnd + kMaxAge + 0.05) {
      ++stale;
      REQUIRE(last_before_end != nullptr);
      CHECK(st.at("tracking") == "stale");
      CHECK(has_warning(st, "TRACKING STALE"));
      CHECK_THAT(st.at("warnings").dump(), Catch::Contains("POSE FROZEN"));
      CHECK(f.warning_px > 100);
      CHECK(std::abs(f.mesh.cx - last_before_end->mesh.cx) < 0.5);
      CHECK(std::abs(f.mesh.cy - last_before_end->mesh.cy) < 0.5);
    }
  }
  REQUIRE(first_ok != nullptr);
  const double followed = std::abs(last_ok->mesh.cx - first_ok->mesh.cx);
  WARN("tracking good: the mesh moved " << followed << " px; marker lost: " << lost
                                        << " frames frozen; tracking back: the mesh moved on by "
                                        << max_back_jump << " px; stream stopped: " << stale
                                        << " frames frozen and marked stale");
  CHECK(followed > 5);
  CHECK(max_back_jump > 5);
  CHECK(lost > 35);
  CHECK(back > 20);
  CHECK(stale > 50);
}

TEST_CASE(
    "Tracking server falls silent (OpenIGTLink, realtime): the overlay freezes the last "
    "pose and says so within the timeout",
    "[reliability][tracking][gl]") {
  fault_log().clear();
  int port = 0;
  igtl::ServerSocket::Pointer server = open_server(port);
  const double timeout_s = 0.3, stream_s = 1.5, run_s = 3.0;
  std::atomic<bool> done{false};
  std::thread srv([&] {
    igtl::ClientSocket::Pointer c = server->WaitForConnection(5000);
    if (!c) return;
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(stream_s);
         ++k) {
      send_carm(c, 8.0 * k / 60.0);  // 8 mm/s
      std::this_thread::sleep_for(std::chrono::microseconds(16667));
    }
    while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(10));  // silent
    c->CloseSocket();
  });
  const Graph g = overlay_graph(json{{"source", "openigtlink"},
                                     {"host", "127.0.0.1"},
                                     {"port", port},
                                     {"devices", "CArmToTracker=carm"},
                                     {"timeout_s", timeout_s},
                                     {"reconnect_s", 0.1}},
                                static_cast<int>(run_s * 30), 0.0);
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Realtime;
  o.threads = 2;
  o.duration_s = run_s + 0.5;
  Executor ex(g, o);
  const RunResult r = ex.run();
  done = true;
  srv.join();
  INFO(r.message);
  CHECK((r.status == RunStatus::Ok || r.status == RunStatus::Stopped));
  CHECK_THAT(r.node("poses")->message, Catch::Contains("no TRANSFORM"));

  auto& log = fault_log();
  std::lock_guard l(log.m);
  std::sort(log.frames.begin(), log.frames.end(),
            [](const FrameRecord& a, const FrameRecord& b) { return a.t_ns < b.t_ns; });
  const FrameRecord* first_ok = nullptr;
  const FrameRecord* last_ok = nullptr;
  const FrameRecord* first_lost = nullptr;
  std::size_t lost = 0;
  for (const auto& f : log.frames) {
    const auto& st = f.status;
    INFO("frame at " << f.t_ns * 1e-9 << " s: " << st.dump() << ", mesh at (" << f.mesh.cx << ", "
                     << f.mesh.cy << ")");
    if (st.at("tracking") == "none" || st.at("drawn_phase") == -1)
      continue;  // before the first pose and the series
    if (!first_lost && st.at("tracking") == "ok") {
      if (!first_ok) first_ok = &f;
      last_ok = &f;
      CHECK_FALSE(has_warning(st, "TRACKING"));
      continue;
    }
    // Once lost, lost to the end (the server stays silent), frozen where the last pose was.
    if (!first_lost) first_lost = &f;
    ++lost;
    CHECK(f.mesh.pixels > 50);
    CHECK(st.at("tracking") == "lost");
    CHECK(has_warning(st, "TRACKING LOST: POSE FROZEN"));
    CHECK(f.warning_px > 100);
    REQUIRE(last_ok != nullptr);
    CHECK(std::abs(f.mesh.cx - last_ok->mesh.cx) < 0.5);
    CHECK(std::abs(f.mesh.cy - last_ok->mesh.cy) < 0.5);
  }
  REQUIRE(first_ok != nullptr);
  REQUIRE(first_lost != nullptr);
  // The last pose the overlay drew with, against the first frame that said "lost".
  const double last_pose_s = last_ok->status.at("projection_t_s").get<double>();
  const double marked_after_s = first_lost->t_ns * 1e-9 - last_pose_s;
  const double followed = std::abs(last_ok->mesh.cx - first_ok->mesh.cx);
  WARN("OpenIGTLink silent: last pose at "
       << last_pose_s << " s (run clock), first frame marked "
       << "TRACKING LOST " << marked_after_s << " s later (timeout " << timeout_s << " s); " << lost
       << " frames frozen; the mesh had followed " << followed << " px");
  CHECK(marked_after_s <= timeout_s + 0.1 + 1.0 / 30);
  CHECK(followed > 3);
  CHECK(lost > 20);
}
