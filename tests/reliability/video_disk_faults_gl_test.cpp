// tests/reliability/video_disk_faults_gl_test.cpp — a full disk or an unwritable folder while
// render.VideoWriter writes the overlay video. The CLI runs a small procedure (synthetic X-ray
// frames -> render.Overlay -> render.VideoWriter) in a child process; the disk-full case is
// RLIMIT_FSIZE on the child (writes past the limit fail with EFBIG, as ENOSPC would; OpenCV's
// writer does not report them, the node must). Checked: exit code 3, the message names the node,
// the video file and the system's reason, the earlier video is byte-identical, and no temporary
// or half-written file is left.
#include <catch2/catch.hpp>
#include <opencv2/videoio.hpp>

#include "core/graph/graph_io.hpp"
#include "reliability/reliability_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;

namespace {
bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// 90 synthetic 128 x 128 frames (3 s at 30 frames/s) with their true phase -> overlay -> video.
fs::path write_video_graph(const fs::path& dir, const std::string& video_path) {
  const fs::path g = dir / "video.json";
  json j = json::parse(R"({
  "format": "cathflow-graph",
  "version": 1,
  "nodes": [
    {"id": "clock", "type": "devices.FrameClock", "params": {"rate_hz": 30, "count": 90}},
    {"id": "carm", "type": "registration.CArmProjection", "params": {"frame": "patient", "width": 128, "height": 128, "pixel_spacing_u": 2.4, "pixel_spacing_v": 2.4}},
    {"id": "xray", "type": "devices.XraySynthetic", "params": {"catheter": false}},
    {"id": "overlay", "type": "render.Overlay", "params": {}},
    {"id": "video", "type": "render.VideoWriter", "params": {"fps": 30}}
  ],
  "links": [
    {"from": "clock.tick", "to": "xray.clock"},
    {"from": "carm.projection", "to": "xray.projection"},
    {"from": "xray.frame", "to": "overlay.frame"},
    {"from": "xray.true_phase", "to": "overlay.phase"},
    {"from": "overlay.image", "to": "video.image"}
  ]
})");
  j["nodes"][4]["params"]["path"] = video_path;
  write_file_atomic(g, j.dump(2) + "\n");
  return g;
}

int count_frames(const fs::path& video) {
  cv::VideoCapture cap(video.string());
  int n = 0;
  while (cap.isOpened() && cap.grab()) ++n;
  return n;
}
}  // namespace

TEST_CASE("Disk full while writing the overlay video: clear error, earlier video intact",
          "[reliability][disk][video][gl]") {
  const fs::path dir = temp_dir("reliability_disk_video");
  const fs::path g = write_video_graph(dir, "overlay.avi");
  const fs::path out = dir / "out";
  const ChildResult first = run_cli({"run", g.string(), "--out", out.string()});
  INFO(first.output);
  REQUIRE(first.exit_code == 0);
  const auto before = snapshot(out);
  REQUIRE(before.count("overlay.avi") == 1);
  REQUIRE(before.size() == 1);
  REQUIRE(before.at("overlay.avi").size() > 65536);
  CHECK(count_frames(out / "overlay.avi") == 90);

  // Second run: no file may grow past 64 KiB, so the new video cannot be completed.
  const ChildResult full = run_cli({"run", g.string(), "--out", out.string()}, 65536);
  INFO(full.output);
  CHECK(full.exit_code == 3);
  CHECK(contains(full.output, "node 'video' failed"));
  CHECK(contains(full.output, "cannot write video"));
  CHECK(contains(full.output, (out / "overlay.avi").string()));
  CHECK(contains(full.output, "File too large"));  // the system's reason
  CHECK(snapshot(out) == before);                  // the earlier video, byte for byte
  CHECK(temporaries(dir).empty());
  for (const auto& e : fs::recursive_directory_iterator(dir))
    CHECK_FALSE(contains(e.path().filename().string(), ".partial-"));
}

TEST_CASE("Unwritable folder for the overlay video: clear error naming it, nothing written",
          "[reliability][disk][video][gl]") {
  const fs::path dir = temp_dir("reliability_unwritable_video");
  // A regular file where the video's folder should be: no process (root included) can create it.
  write_file_atomic(dir / "not_a_folder", "x");
  const fs::path g = write_video_graph(dir, (dir / "not_a_folder" / "overlay.avi").string());
  const fs::path out = dir / "out";
  const ChildResult r = run_cli({"run", g.string(), "--out", out.string()});
  INFO(r.output);
  CHECK(r.exit_code == 3);
  CHECK(contains(r.output, "node 'video' failed"));
  CHECK(contains(r.output, "cannot write video"));
  CHECK(contains(r.output, (dir / "not_a_folder").string()));
  CHECK(read_text(dir / "not_a_folder") == "x");
  CHECK(temporaries(dir).empty());
  if (fs::exists(out)) CHECK(snapshot(out).empty());
}
