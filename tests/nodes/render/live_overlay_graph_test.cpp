// graphs/live_overlay.json: the simulated procedure runs headless (offscreen EGL, no display) for
// a few seconds of simulated time and leaves a complete video and PNG frames with the phase
// mesh drawn over the X-ray frames.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "core/graph/node.hpp"
#include "support/test_support.hpp"

using namespace cathflow::test;

TEST_CASE("graphs/live_overlay.json runs live on the simulated clock and writes the overlay") {
  CATHFLOW_REQUIRE_SHARED_DATA(xa, "xa/angio_0002.dcm");
  for (const char* t : {"meshing.MarchingCubes", "segmentation.Threshold", "devices.XaPlayback"})
    if (!cathflow::NodeRegistry::instance().find(t)) {
      WARN("skipped: node type " << t << " is not built (CATHFLOW_NODE_FOLDERS)");
      return;
    }
  const auto out = temp_dir("graph_live_overlay");
  const auto r =
      cathflow_cli("run " + shell_quote((source_dir() / "graphs/live_overlay.json").string()) +
                   " --live --simulated --duration 3 --out " + shell_quote(out.string()) +
                   " --report " + shell_quote((out / "report.json").string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto report = nlohmann::json::parse(read_text(out / "report.json"));
  INFO(report.dump(1));
  CHECK(report["status"] == "ok");
  const auto& ov = report["nodes"]["overlay"];
  CHECK(ov["state"] != "error");
  // 3 s of 30 frames/s
  const int calls = ov["calls"].get<int>();
  CHECK(calls >= 80);
  CHECK(calls <= 92);

  // The video, complete under its final name, with no partial file left.
  REQUIRE(std::filesystem::exists(out / "overlay.avi"));
  for (auto& e : std::filesystem::directory_iterator(out))
    CHECK(e.path().filename().string().find(".partial") == std::string::npos);
  cv::VideoCapture cap((out / "overlay.avi").string());
  REQUIRE(cap.isOpened());
  int frames = 0;
  cv::Mat m;
  while (cap.read(m)) {
    CHECK(m.cols == 512);
    ++frames;
  }
  CHECK(frames == calls);

  // PNGs every 15th frame; the mesh (red-orange, mode surface_outline) is drawn on the later ones.
  int pngs = 0, with_mesh = 0;
  for (auto& e : std::filesystem::directory_iterator(out / "frames")) {
    ++pngs;
    const cv::Mat img = cv::imread(e.path().string(), cv::IMREAD_COLOR);
    REQUIRE(img.cols == 512);
    int red = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // BGR
        if (p[2] > 200 && p[1] < 130 && p[0] < 110) ++red;
      }
    with_mesh += red > 200;
  }
  CHECK(pngs >= 5);
  CHECK(with_mesh >= pngs - 1);
}
