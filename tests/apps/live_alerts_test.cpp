// `cathflow run --live` tells the console about device loss at once: a node's new warning is
// printed on its own line ([live] NODE WARNING: ...) from the 200 ms progress reports, not only
// in the once-a-second status line. Here the device is an OpenIGTLink tracker whose server is
// not there (port 1 on the loopback refuses the connection).
#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>

#include "support/test_support.hpp"

using namespace cathflow;

TEST_CASE("a live run prints a device's warning on its own line as soon as it appears") {
  const auto dir = test::temp_dir("live_alerts");
  const auto graph = dir / "tracker.json";
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [
      {"id": "tracker", "type": "devices.TrackingStream",
       "params": {"source": "openigtlink", "host": "127.0.0.1", "port": 1,
                  "timeout_s": 0.2, "reconnect_s": 0.2}},
      {"id": "sink", "type": "core.Sink"}],
    "links": [{"from": "tracker.poses", "to": "sink.in"}]})";
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = test::cathflow_cli("run " + test::shell_quote(graph.string()) +
                                    " --live --realtime --duration 1.5");
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto at = r.output.find("[live] tracker WARNING: ");
  REQUIRE(at != std::string::npos);
  CHECK(r.output.find("unreachable", at) != std::string::npos);
  // Printed once, not every 200 ms: the message does not change while the server stays away.
  CHECK(r.output.find("[live] tracker WARNING: ", at + 1) == std::string::npos);
  // The once-a-second line names the node too.
  CHECK(r.output.find(" tracker WARNING;") != std::string::npos);
  CHECK(wall_s < 30);
}
