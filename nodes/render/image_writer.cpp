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
#include "nodes/render/image_cv.hpp"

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
    render::check_image_layout(*img, "image " + std::to_string(ctx.input(0).seq));
    // PNG keeps grey as grey and RGBA with its alpha.
    const cv::Mat bgr = render::image_to_bgr(*img, /*keep_alpha=*/true);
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
