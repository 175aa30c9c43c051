// tests/nodes/devices/video_capture_test.cpp — devices.VideoCapture on an MJPG .avi written here
// with cv::VideoWriter: frame count, size, grey levels, timestamps at the file's FPS, 16-bit
// scaling, end of file, and clear errors for a missing file, a missing device and bad params;
// then through the executor in a simulated live run.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/types/image.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {

// Frame k: a uniform grey 20 + 9 k with a white bar at column 8 k (colour file, 3 channels).
std::filesystem::path write_test_video(const std::filesystem::path& dir, int frames, double fps) {
  const auto path = dir / "cine.avi";
  cv::VideoWriter w(path.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                    cv::Size(160, 120), true);
  REQUIRE(w.isOpened());
  for (int k = 0; k < frames; ++k) {
    cv::Mat img(120, 160, CV_8UC3, cv::Scalar::all(20 + 9 * k));
    cv::rectangle(img, cv::Rect(8 * k, 0, 8, 120), cv::Scalar::all(255), cv::FILLED);
    w.write(img);
  }
  w.release();
  return path;
}

double mean_region(const XrayFrame& f, int x0, int x1) {
  double s = 0;
  int n = 0;
  for (int y = 10; y < f.height - 10; ++y)
    for (int x = x0; x < x1; ++x) s += f.at(x, y), ++n;
  return s / n;
}

}  // namespace

TEST_CASE("video capture: an MJPG file plays as grey frames at its FPS") {
  const auto dir = test::temp_dir("vc_file");
  const auto path = write_test_video(dir, 12, 25);
  auto n = test::make_node("devices.VideoCapture", {{"path", path.string()}});
  while (n.node->generate(*n.ctx)) {
  }
  const auto frames = n.ctx->out<XrayFrame>("frames");
  REQUIRE(frames.size() == 12);
  REQUIRE(n.ctx->infos.size() == 1);
  CHECK_THAT(n.ctx->infos[0], Catch::Contains("end of file after 12 frames"));
  const auto msgs = n.ctx->emitted;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const XrayFrame& f = *frames[k];
    CHECK(f.width == 160);
    CHECK(f.height == 120);
    CHECK(f.bits == 8);
    CHECK(f.frame_number == k);
    CHECK(f.timestamp_ns == Approx(k * 1e9 / 25).margin(1e6));
    CHECK(msgs[k].message.timestamp_ns == f.timestamp_ns);
    // Grey level away from the bar (lossy MJPG: a few levels).
    const int bar = 8 * static_cast<int>(k);
    const int x0 = bar > 80 ? 10 : 100;
    CHECK(mean_region(f, x0, x0 + 40) == Approx(20 + 9.0 * k).margin(3));
    CHECK(mean_region(f, bar + 2, bar + 6) > 240);
  }
}

TEST_CASE("video capture: 16 bits, max_frames, fps override and start time") {
  const auto dir = test::temp_dir("vc_16");
  const auto path = write_test_video(dir, 10, 25);
  auto n = test::make_node("devices.VideoCapture", {{"path", path.string()},
                                                    {"bits", "16"},
                                                    {"max_frames", 4},
                                                    {"fps", 10.0},
                                                    {"start_s", 2.0}});
  while (n.node->generate(*n.ctx)) {
  }
  const auto frames = n.ctx->out<XrayFrame>("frames");
  REQUIRE(frames.size() == 4);
  CHECK(frames[3]->bits == 16);
  CHECK(frames[3]->timestamp_ns == static_cast<std::int64_t>(2.3e9));
  CHECK(mean_region(*frames[2], 100, 140) == Approx((20 + 18.0) * 257).margin(3 * 257));
}

TEST_CASE("video capture: missing file, missing device and bad params are clear errors") {
  const auto dir = test::temp_dir("vc_err");
  CHECK_THROWS_WITH(
      test::make_node("devices.VideoCapture", {{"path", (dir / "nope.avi").string()}}),
      Catch::Contains("nope.avi") && Catch::Contains("does not exist"));
  {
    std::ofstream junk(dir / "junk.avi");
    junk << "this is not a video";
  }
  CHECK_THROWS_WITH(
      test::make_node("devices.VideoCapture", {{"path", (dir / "junk.avi").string()}}),
      Catch::Contains("junk.avi"));
  CHECK_THROWS_WITH(test::make_node("devices.VideoCapture", {{"device", "/dev/video97"}}),
                    Catch::Contains("/dev/video97") && Catch::Contains("does not exist"));
  CHECK_THROWS_WITH(test::make_node("devices.VideoCapture", {{"device", "96"}}),
                    Catch::Contains("/dev/video96"));
  CHECK_THROWS_WITH(test::make_node("devices.VideoCapture", {{"device", "/dev/null"}}),
                    Catch::Contains("/dev/null"));
  CHECK_THROWS_WITH(test::make_node("devices.VideoCapture"), Catch::Contains("both empty"));
  CHECK_THROWS_WITH(test::make_node("devices.VideoCapture",
                                    {{"path", (dir / "x.avi").string()}, {"device", "0"}}),
                    Catch::Contains("both set"));
}

TEST_CASE("video capture: a simulated live run gets every frame at the file's times") {
  const auto dir = test::temp_dir("vc_live");
  const auto path = write_test_video(dir, 15, 30);
  Graph g;
  g.add_node("cap", "devices.VideoCapture", json{{"path", path.string()}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("cap.frames", "sink.in");
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  Executor ex(g, o);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  REQUIRE(r.node("sink") != nullptr);
  CHECK(r.node("sink")->messages_in == 15);
  CHECK_THAT(r.node("cap")->message, Catch::Contains("end of file"));
}
