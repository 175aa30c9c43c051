// render.VideoWriter — writes composed frames (Image2D) to one video file through OpenCV.
//
// The video is written under a temporary name in the destination folder (same extension, so
// OpenCV picks the same container) and renamed to its final name when the run finishes: a crash
// or a full disk never leaves a truncated video under the final name.
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "nodes/render/image_cv.hpp"

namespace cathflow::render {
namespace {

class VideoWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("render.VideoWriter",
                    "Writes each Nth image into one video file (OpenCV; written under a "
                    "temporary name and renamed when the run finishes). The path is relative to "
                    "the run's --out folder. All frames must have the size of the first.")
        .input("image", "Image2D", "frames to write (1, 3 or 4 channels, 8 bit)")
        .param(ParamDecl::path("path", "overlay.avi",
                               "output file, relative to --out (absolute paths are kept); the "
                               "extension chooses the container (.avi, .mp4, .mkv)"))
        .param(ParamDecl::choice("codec", "MJPG", {"MJPG", "mp4v", "FFV1", "XVID"},
                                 "FourCC of the codec (MJPG: motion JPEG, widely readable; "
                                 "FFV1: lossless)"))
        .param(ParamDecl::real("fps", 15, "frame rate stored in the file")
                   .range(0.1, 1000)
                   .with_unit("1/s"))
        .param(ParamDecl::integer("every", 1, "write every Nth frame (by arrival)").range(1, 1e6));
  }

  void configure(const Params& p) override {
    path_ = p.raw("path").get<std::string>();
    codec_ = p.get_enum("codec");
    fps_ = p.get_float("fps");
    every_ = static_cast<std::uint64_t>(p.get_int("every"));
    if (path_.empty())
      throw std::invalid_argument("param 'path': expected a file name, found \"\"");
    if (std::filesystem::path(path_).extension().empty())
      throw std::invalid_argument(
          "param 'path': expected a file name with an extension (.avi, "
          ".mp4, .mkv), found '" +
          path_ + "'");
  }

  void process(Context& ctx) override {
    if (count_++ % every_ != 0) return;
    const auto img = ctx.in<Image2D>("image");
    render::check_image_layout(*img, "image " + std::to_string(ctx.input(0).seq));
    if (!writer_) open(ctx, img->width, img->height);
    if (img->width != width_ || img->height != height_)
      throw std::runtime_error("image " + std::to_string(ctx.input(0).seq) + ": expected " +
                               std::to_string(width_) + "x" + std::to_string(height_) +
                               " (the first frame's size), found " + std::to_string(img->width) +
                               "x" + std::to_string(img->height));
    const cv::Mat bgr = render::image_to_bgr(*img, /*keep_alpha=*/false);
    writer_->write(bgr);
    ++written_;
  }

  void finish(Context& ctx) override {
    if (!writer_) {
      if (count_ == 0) ctx.warn("no frames arrived: no video written");
      return;
    }
    writer_->release();
    writer_.reset();
    std::error_code ec;
    std::filesystem::rename(tmp_, final_, ec);
    if (ec)
      throw std::runtime_error("cannot rename " + tmp_.string() + " to " + final_.string() + ": " +
                               ec.message());
    ctx.info(final_.string() + ": " + std::to_string(written_) + " frames, " +
             std::to_string(width_) + "x" + std::to_string(height_) + ", " + codec_);
  }

  ~VideoWriter() override {
    if (writer_) {  // the run ended without finish(): leave no partial file behind
      writer_->release();
      std::error_code ec;
      std::filesystem::remove(tmp_, ec);
    }
  }

 private:
  void open(Context& ctx, int w, int h) {
    std::filesystem::path p = path_;
    if (p.is_relative()) {
      if (ctx.out_dir().empty())
        throw std::runtime_error("param 'path' is relative ('" + path_ +
                                 "') but the run has no --out folder");
      p = ctx.out_dir() / p;
    }
    if (!p.parent_path().empty()) std::filesystem::create_directories(p.parent_path());
    final_ = p;
    tmp_ = p.parent_path() / ("." + p.stem().string() + ".partial-" + std::to_string(::getpid()) +
                              p.extension().string());
    const int fourcc = cv::VideoWriter::fourcc(codec_[0], codec_[1], codec_[2], codec_[3]);
    writer_ = std::make_unique<cv::VideoWriter>(tmp_.string(), cv::CAP_FFMPEG, fourcc, fps_,
                                                cv::Size(w, h), true);
    if (!writer_->isOpened()) {
      writer_.reset();
      throw std::runtime_error("cannot open a " + codec_ + " video writer for " + final_.string() +
                               " (" + std::to_string(w) + "x" + std::to_string(h) +
                               "): OpenCV's FFmpeg backend refused this codec/container pair");
    }
    width_ = w;
    height_ = h;
  }

  std::string path_, codec_;
  double fps_ = 15;
  std::uint64_t every_ = 1, count_ = 0, written_ = 0;
  int width_ = 0, height_ = 0;
  std::filesystem::path final_, tmp_;
  std::unique_ptr<cv::VideoWriter> writer_;
};
CATHFLOW_REGISTER_NODE(VideoWriter);

}  // namespace
}  // namespace cathflow::render
