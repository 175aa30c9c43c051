// render.ImageWriter — writes composed frames (Image2D) as PNG files, every Nth frame.
//
// Files are named <prefix>_<sequence, 6 digits>.png in the folder given (relative to the run's
// --out folder). Each file is written to a temporary name and renamed, so a crash or a full disk
// never leaves a half-written PNG under its final name.
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/graph/graph_io.hpp"
#include "core/graph/node.hpp"
#include "core/types/image.hpp"

namespace cathflow {
namespace {

class ImageWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("render.ImageWriter",
                    "Writes each Nth image as <folder>/<prefix>_<seq>.png (atomic writes). The "
                    "folder is relative to the run's --out folder.")
        .input("image", "Image2D", "frames to write (1, 3 or 4 channels, 8 bit)")
        .param(ParamDecl::path("folder", "frames",
                               "output folder, relative to --out (absolute paths are kept)"))
        .param(ParamDecl::string("prefix", "frame", "file name prefix"))
        .param(ParamDecl::integer("every", 1, "write every Nth frame (by arrival)").range(1, 1e6));
  }
  void configure(const Params& p) override {
    folder_ = p.raw("folder").get<std::string>();
    prefix_ = p.get_string("prefix");
    every_ = static_cast<std::uint64_t>(p.get_int("every"));
    if (prefix_.empty() || prefix_.find('/') != std::string::npos)
      throw std::invalid_argument(
          "param 'prefix': expected a file name prefix without '/', found '" + prefix_ + "'");
  }
  void process(Context& ctx) override {
    if (count_++ % every_ != 0) return;
    const auto img = ctx.in<Image2D>("image");
    if (img->width <= 0 || img->height <= 0 ||
        img->pixels.size() != static_cast<std::size_t>(img->width) * img->height * img->channels)
      throw std::runtime_error("image " + std::to_string(ctx.input(0).seq) + ": expected " +
                               std::to_string(img->width) + "x" + std::to_string(img->height) +
                               "x" + std::to_string(img->channels) + " bytes, found " +
                               std::to_string(img->pixels.size()));
    int type = img->channels == 1 ? CV_8UC1 : img->channels == 3 ? CV_8UC3 : CV_8UC4;
    if (img->channels != 1 && img->channels != 3 && img->channels != 4)
      throw std::runtime_error("image: expected 1, 3 or 4 channels, found " +
                               std::to_string(img->channels));
    cv::Mat m(img->height, img->width, type, const_cast<std::uint8_t*>(img->pixels.data()));
    cv::Mat bgr;
    if (img->channels == 3)
      cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
    else if (img->channels == 4)
      cv::cvtColor(m, bgr, cv::COLOR_RGBA2BGRA);
    else
      bgr = m;
    std::vector<std::uint8_t> png;
    if (!cv::imencode(".png", bgr, png)) throw std::runtime_error("PNG encoding failed");
    std::filesystem::path dir = folder_;
    if (dir.is_relative()) {
      if (ctx.out_dir().empty())
        throw std::runtime_error("param 'folder' is relative ('" + folder_ +
                                 "') but the run has no --out folder");
      dir = ctx.out_dir() / dir;
    }
    std::filesystem::create_directories(dir);
    char name[64];
    std::snprintf(name, sizeof name, "_%06llu.png",
                  static_cast<unsigned long long>(ctx.input(0).seq));
    write_file_atomic(dir / (prefix_ + name), std::string(png.begin(), png.end()));
  }

 private:
  std::string folder_, prefix_;
  std::uint64_t every_ = 1, count_ = 0;
};
CATHFLOW_REGISTER_NODE(ImageWriter);

}  // namespace
}  // namespace cathflow
