// render.VideoWriter: a video file under its final name only after the run, with every frame,
// and clear errors for frames of another size or a relative path without --out.
#include <catch2/catch.hpp>
#include <opencv2/videoio.hpp>

#include "core/graph/executor.hpp"
#include "core/types/image.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {
std::shared_ptr<const Image2D> frame(int w, int h, int k) {
  auto img = std::make_shared<Image2D>();
  img->width = w;
  img->height = h;
  img->channels = 3;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img->pixels.push_back(static_cast<std::uint8_t>(k * 20));
      img->pixels.push_back(static_cast<std::uint8_t>(x * 255 / w));
      img->pixels.push_back(static_cast<std::uint8_t>(y * 255 / h));
    }
  return img;
}
}  // namespace

TEST_CASE("render.VideoWriter writes every frame and renames the file at the end") {
  const auto out = test::temp_dir("video_writer");
  auto n = test::make_node("render.VideoWriter", {{"path", "v/overlay.avi"}, {"fps", 10.0}});
  n.ctx->out_dir_ = out;
  for (int k = 0; k < 12; ++k) {
    n.ctx->set("image", frame(96, 64, k), k);
    n.fire();
  }
  CHECK_FALSE(std::filesystem::exists(out / "v/overlay.avi"));  // still being written
  int partial = 0;
  for (auto& e : std::filesystem::directory_iterator(out / "v"))
    partial += e.path().filename().string()[0] == '.';
  CHECK(partial == 1);
  n.node->finish(*n.ctx);
  REQUIRE(std::filesystem::exists(out / "v/overlay.avi"));
  for (auto& e : std::filesystem::directory_iterator(out / "v"))
    CHECK(e.path().filename() == "overlay.avi");
  cv::VideoCapture cap((out / "v/overlay.avi").string());
  REQUIRE(cap.isOpened());
  int frames = 0;
  cv::Mat m;
  while (cap.read(m)) {
    CHECK(m.cols == 96);
    CHECK(m.rows == 64);
    const cv::Vec3b px = m.at<cv::Vec3b>(32, 48);  // BGR
    CHECK(std::abs(px[2] - frames * 20) < 12);     // red carries the frame number
    ++frames;
  }
  CHECK(frames == 12);
  REQUIRE_THAT(n.ctx->infos.back(), Catch::Contains("12 frames"));
}

TEST_CASE("render.VideoWriter refuses frames of another size and relative paths without --out") {
  const auto out = test::temp_dir("video_writer_bad");
  auto n = test::make_node("render.VideoWriter", {{"path", "x.avi"}});
  n.ctx->out_dir_ = out;
  n.ctx->set("image", frame(64, 48, 0), 0);
  n.fire();
  n.ctx->set("image", frame(32, 48, 1), 1);
  REQUIRE_THROWS_WITH(n.fire(),
                      Catch::Contains("expected 64x48 (the first frame's size), found 32x48"));
  auto r = test::make_node("render.VideoWriter", {{"path", "x.avi"}});
  r.ctx->set("image", frame(64, 48, 0), 0);
  REQUIRE_THROWS_WITH(r.fire(), Catch::Contains("no --out folder"));
  const NodeDecl* d = NodeRegistry::instance().find("render.VideoWriter");
  auto node = d->factory();
  REQUIRE_THROWS_WITH(node->configure(Params(*d, json{{"path", "novideo"}}, ".")),
                      Catch::Contains("with an extension"));
}
