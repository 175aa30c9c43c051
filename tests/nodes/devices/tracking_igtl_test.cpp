// tests/nodes/devices/tracking_igtl_test.cpp — devices.TrackingStream as an OpenIGTLink client
// of an in-process server on loopback: TRANSFORM messages mapped to tools, other messages
// skipped, silence -> stale poses and a warning within the timeout, server gone -> reconnect and
// poses again; unreachable server and bad params.
#include <igtlServerSocket.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/types/geometry.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using Clock = std::chrono::steady_clock;

namespace {

igtl::ServerSocket::Pointer open_server(int& port) {
  std::mt19937 rng(static_cast<unsigned>(Clock::now().time_since_epoch().count()));
  for (int attempt = 0; attempt < 50; ++attempt) {
    port = 20000 + static_cast<int>(rng() % 40000);
    igtl::ServerSocket::Pointer s = igtl::ServerSocket::New();
    if (s->CreateServer(port) >= 0) return s;
  }
  FAIL("no free TCP port for the test server");
  return {};
}

void send_transform(igtl::ClientSocket* c, const char* device, int k) {
  igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
  m->SetDeviceName(device);
  igtl::Matrix4x4 mat;
  igtl::IdentityMatrix(mat);
  const float a = 0.01f * k;
  mat[0][0] = std::cos(a), mat[0][1] = -std::sin(a);
  mat[1][0] = std::sin(a), mat[1][1] = std::cos(a);
  mat[0][3] = 10.0f + k, mat[1][3] = -5.0f, mat[2][3] = 1000.0f + (device[0] == 'C' ? 1 : 0);
  m->SetMatrix(mat);
  m->Pack();
  c->Send(m->GetPackPointer(), m->GetPackSize());
}

void send_string(igtl::ClientSocket* c) {
  igtl::StringMessage::Pointer m = igtl::StringMessage::New();
  m->SetDeviceName("Console");
  m->SetString("not a transform");
  m->Pack();
  c->Send(m->GetPackPointer(), m->GetPackSize());
}

}  // namespace

TEST_CASE("tracking over OpenIGTLink: poses, stale on silence, reconnect after loss") {
  int port = 0;
  igtl::ServerSocket::Pointer server = open_server(port);
  std::atomic<bool> done{false};
  std::thread srv([&] {
    // Connection 1: 10 table + 10 C-arm transforms and a string message, then 1 s of silence,
    // then the server drops the connection.
    igtl::ClientSocket::Pointer c = server->WaitForConnection(5000);
    if (!c) return;
    for (int k = 0; k < 10; ++k) {
      send_transform(c, "TableToTracker", k);
      send_transform(c, "CArmToTracker", k);
      if (k == 4) send_string(c);
      send_transform(c, "Unmapped", k);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    c->CloseSocket();
    // Connection 2 (the client reconnects): 5 more of each.
    igtl::ClientSocket::Pointer c2 = server->WaitForConnection(5000);
    if (!c2) return;
    for (int k = 10; k < 15; ++k) {
      send_transform(c2, "TableToTracker", k);
      send_transform(c2, "CArmToTracker", k);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    c2->CloseSocket();
  });

  auto n = test::make_node("devices.TrackingStream",
                           {{"source", "openigtlink"},
                            {"host", "127.0.0.1"},
                            {"port", port},
                            {"devices", "TableToTracker=table_marker, CArmToTracker=carm_marker"},
                            {"reference_frame", "tracker"},
                            {"timeout_s", 0.3},
                            {"reconnect_s", 0.1},
                            {"max_poses", 30}});
  struct Got {
    Pose pose;
    Clock::time_point at;
  };
  std::vector<Got> got;
  const auto t0 = Clock::now();
  bool more = true;
  while (more && Clock::now() - t0 < std::chrono::seconds(15)) {
    const std::size_t before = n.ctx->emitted.size();
    more = n.node->generate(*n.ctx);
    for (std::size_t i = before; i < n.ctx->emitted.size(); ++i)
      got.push_back({*n.ctx->emitted[i].message.as<Pose>(), Clock::now()});
  }
  done = true;
  srv.join();
  REQUIRE_FALSE(more);

  std::size_t valid = 0, stale = 0, first_stale = got.size(), last_valid_before = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const Pose& p = got[i].pose;
    CHECK((p.tool == "table_marker" || p.tool == "carm_marker"));
    CHECK(p.transform.from == p.tool);
    CHECK(p.transform.to == "tracker");
    if (p.valid) {
      ++valid;
      if (first_stale == got.size()) last_valid_before = i;
    } else {
      ++stale;
      if (first_stale == got.size()) first_stale = i;
    }
  }
  CHECK(valid == 30);
  CHECK(stale == 2);  // one per tool, once (the dropped connection does not repeat it)
  REQUIRE(first_stale == 20);
  // The matrices came through: table pose k = 3 has translation x = 13 and rotation 0.03 rad.
  const Pose& p3 = got[6].pose;
  CHECK(p3.tool == "table_marker");
  CHECK(p3.transform.matrix(0, 3) == Approx(13));
  CHECK(p3.transform.matrix(1, 0) == Approx(std::sin(0.03)).margin(1e-6));
  CHECK(got[7].pose.transform.matrix(2, 3) == Approx(1001));
  // Stale within the timeout (0.3 s) of the last pose, plus a polling margin.
  const double late =
      std::chrono::duration<double>(got[first_stale].at - got[last_valid_before].at).count();
  WARN("OpenIGTLink: stale " << late * 1000 << " ms after the last TRANSFORM (timeout 300 ms)");
  CHECK(late >= 0.29);
  CHECK(late <= 0.3 + 0.15);  // 20 ms polls, plus scheduling on a loaded machine
  // Poses again after the reconnection, the last one k = 14.
  CHECK(got.back().pose.valid);
  CHECK(got.back().pose.transform.matrix(0, 3) == Approx(24));
  bool warned_stale = false, warned_lost = false;
  for (const auto& w : n.ctx->warnings) {
    warned_stale = warned_stale || w.find("no TRANSFORM") != std::string::npos;
    warned_lost = warned_lost || w.find("closed") != std::string::npos;
  }
  CHECK(warned_stale);
  CHECK(warned_lost);
}

TEST_CASE("tracking over OpenIGTLink: unreachable server warns and keeps trying; bad params") {
  int port = 0;
  {
    igtl::ServerSocket::Pointer s = open_server(port);
    s->CloseSocket();  // a port nobody listens on now
  }
  auto n = test::make_node("devices.TrackingStream", {{"source", "openigtlink"},
                                                      {"host", "127.0.0.1"},
                                                      {"port", port},
                                                      {"max_poses", 1},
                                                      {"reconnect_s", 0.05}});
  // generate() waits for the server; interrupt() (as the executor does on stop) ends it.
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    n.node->interrupt();
  });
  const auto t0 = Clock::now();
  CHECK_FALSE(n.node->generate(*n.ctx));
  stopper.join();
  CHECK(Clock::now() - t0 < std::chrono::milliseconds(1000));
  REQUIRE(n.ctx->warnings.size() == 1);  // once, not per attempt
  CHECK_THAT(n.ctx->warnings[0], Catch::Contains("127.0.0.1:" + std::to_string(port)) &&
                                     Catch::Contains("unreachable"));

  CHECK_THROWS_WITH(
      test::make_node("devices.TrackingStream", {{"source", "openigtlink"}, {"devices", "Table"}}),
      Catch::Contains("NAME=TOOL"));
  auto endless = test::make_node("devices.TrackingStream", {{"source", "openigtlink"}});
  CHECK_THROWS_WITH(endless.node->generate(*endless.ctx), Catch::Contains("live run"));
}

TEST_CASE("tracking over OpenIGTLink: a realtime live run through the executor, then stop()") {
  int port = 0;
  igtl::ServerSocket::Pointer server = open_server(port);
  std::atomic<bool> done{false};
  std::thread srv([&] {
    igtl::ClientSocket::Pointer c = server->WaitForConnection(5000);
    if (!c) return;
    for (int k = 0; k < 10; ++k) {
      send_transform(c, "CArmToTracker", k);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    c->CloseSocket();
  });
  Graph g;
  // A long timeout: this test is about a realtime run and its stop (timeouts are tested above),
  // so no "tracking lost" pose may join the ten however slowly the stop comes (sanitizers).
  g.add_node(
      "track", "devices.TrackingStream",
      json{{"source", "openigtlink"}, {"host", "localhost"}, {"port", port}, {"timeout_s", 30.0}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("track.poses", "sink.in");
  RunOptions o;
  o.live = true;
  Executor ex(g, o);
  // Endless (max_poses = 0): stop the run once the ten poses are through.
  std::thread stopper([&] {
    const auto t0 = Clock::now();
    while (Clock::now() - t0 < std::chrono::seconds(10)) {
      const auto reps = ex.reports();
      bool all = false;
      for (const auto& r : reps)
        if (r.id == "sink" && r.messages_in >= 10) all = true;
      if (all) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ex.stop();
  });
  const auto asked = Clock::now();
  const RunResult r = ex.run();
  stopper.join();
  done = true;
  srv.join();
  INFO(r.message);
  CHECK(r.status == RunStatus::Stopped);
  CHECK(r.node("sink")->messages_in == 10);
  CHECK(Clock::now() - asked < std::chrono::seconds(5));
}
