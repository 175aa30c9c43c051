// render.ImageWriter: every Nth frame as a PNG that reads back with the same pixels.
#include <catch2/catch.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/graph/executor.hpp"
#include "core/types/image.hpp"
#include "support/test_support.hpp"

using namespace cathflow;

namespace {
class Gradient final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.GradientImages", "Emits 5 RGB gradient images.")
        .source()
        .output("out", "Image2D", "images");
  }
  bool generate(Context& ctx) override {
    for (int k = 0; k < 5; ++k) {
      auto img = std::make_shared<Image2D>();
      img->width = 32;
      img->height = 16;
      img->channels = 3;
      for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 32; ++x) {
          img->pixels.push_back(static_cast<std::uint8_t>(x * 8));
          img->pixels.push_back(static_cast<std::uint8_t>(y * 16));
          img->pixels.push_back(static_cast<std::uint8_t>(k * 50));
        }
      ctx.emit("out", std::shared_ptr<const Image2D>(img),
               EmitMeta{k, static_cast<std::uint64_t>(k), {}});
    }
    return false;
  }
};
CATHFLOW_REGISTER_NODE(Gradient);
}  // namespace

TEST_CASE("render.ImageWriter writes every 2nd frame as PNG with the same pixels") {
  auto out = test::temp_dir("image_writer");
  Graph g;
  g.add_node("src", "test.GradientImages");
  g.add_node("w", "render.ImageWriter", json{{"every", 2}, {"prefix", "overlay"}});
  g.add_link("src.out", "w.image");
  RunOptions o;
  o.out_dir = out;
  auto r = run_graph(g, o);
  REQUIRE(r.status == RunStatus::Ok);
  for (int k : {0, 2, 4}) {
    const auto f = out / "frames" / ("overlay_00000" + std::to_string(k) + ".png");
    INFO(f);
    REQUIRE(std::filesystem::exists(f));
    cv::Mat m = cv::imread(f.string(), cv::IMREAD_COLOR);
    REQUIRE(m.cols == 32);
    REQUIRE(m.rows == 16);
    const cv::Vec3b px = m.at<cv::Vec3b>(5, 3);  // BGR
    REQUIRE(px[2] == 24);
    REQUIRE(px[1] == 80);
    REQUIRE(px[0] == k * 50);
  }
  REQUIRE_FALSE(std::filesystem::exists(out / "frames" / "overlay_000001.png"));
}

TEST_CASE("render.ImageWriter without --out for a relative folder is a clear node error") {
  Graph g;
  g.add_node("src", "test.GradientImages");
  g.add_node("w", "render.ImageWriter");
  g.add_link("src.out", "w.image");
  auto r = run_graph(g);
  REQUIRE(r.status == RunStatus::Error);
  REQUIRE(r.failed_node == "w");
  REQUIRE_THAT(
      r.message,
      Catch::Contains("param 'folder' is relative ('frames') but the run has no --out folder"));
}
