// tests/nodes/devices/tracking_test.cpp — devices.TrackingStream from CSV and JSON-lines files.
#include <catch2/catch.hpp>
#include <fstream>

#include "core/types/geometry.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

TEST_CASE("devices.TrackingStream: CSV and JSON lines give the same poses; errors name the line") {
  const auto dir = test::temp_dir("tracking");
  {
    std::ofstream c(dir / "t.csv");
    c << "time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz\n"
         "0.0,carm,1,1,0,0,10,0,1,0,20,0,0,1,30\n"
         "# a comment\n"
         "0.5,table,0,0,-1,0,5,1,0,0,6,0,0,1,7\n";
    std::ofstream j(dir / "t.jsonl");
    j << R"({"time_s": 0.0, "tool": "carm", "valid": true, "matrix": [1,0,0,10, 0,1,0,20, 0,0,1,30, 0,0,0,1]})"
      << "\n"
      << R"({"time_s": 0.5, "tool": "table", "valid": false, "matrix": [0,-1,0,5, 1,0,0,6, 0,0,1,7]})"
      << "\n";
  }
  for (const char* f : {"t.csv", "t.jsonl"}) {
    auto n = test::make_node("devices.TrackingStream",
                             json{{"path", (dir / f).string()}, {"start_s", 1.0}});
    while (n.node->generate(*n.ctx)) {
    }
    const auto poses = n.ctx->take("poses");
    REQUIRE(poses.size() == 2);
    const auto a = poses[0].as<Pose>(), b = poses[1].as<Pose>();
    CHECK(a->tool == "carm");
    CHECK(a->valid);
    CHECK(a->timestamp_ns == 1'000'000'000);
    CHECK(poses[1].timestamp_ns == 1'500'000'000);
    CHECK(a->transform.from == "carm");
    CHECK(a->transform.to == "tracker");
    const Vec3 p = a->transform.apply(Vec3{1, 2, 3});
    CHECK(p.x == Approx(11));
    CHECK(p.z == Approx(33));
    CHECK_FALSE(b->valid);
    CHECK(b->transform.apply(Vec3{1, 0, 0}).y == Approx(7));
  }
  {
    std::ofstream c(dir / "bad.csv");
    c << "time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz\n"
         "0.0,carm,1,1,0,0,10,0,1,0,20,0,0,1,x\n";
  }
  CHECK_THROWS_WITH(
      test::make_node("devices.TrackingStream", json{{"path", (dir / "bad.csv").string()}}),
      Catch::Contains("bad.csv:2") && Catch::Contains("tz") && Catch::Contains("'x'"));
  {
    std::ofstream j(dir / "bad.jsonl");
    j << R"({"time_s": 1.0, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0]})"
      << "\n"
      << R"({"time_s": 0.5, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0]})"
      << "\n";
  }
  CHECK_THROWS_WITH(
      test::make_node("devices.TrackingStream", json{{"path", (dir / "bad.jsonl").string()}}),
      Catch::Contains("bad.jsonl:2") && Catch::Contains("in order"));
}
