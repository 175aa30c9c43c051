// render.VideoWriter — writes composed frames (Image2D) to one video file through OpenCV.
//
// The video is written under a temporary name in the destination folder (same extension, so
// OpenCV picks the same container) and renamed to its final name when the run finishes: a crash
// or a full disk never leaves a truncated video under the final name.
//
// Write errors: OpenCV's FFmpeg writer drops them silently, so the node checks for itself. Every
// 30 frames it looks at the temporary file against the disk's free space and the process's file
// size limit (RLIMIT_FSIZE); at the end it reads the finished file back and counts its frames.
// A full disk, a size limit reached or a file with fewer frames than were written fails the node
// with the file's name and the system's reason; the temporary file is removed and an earlier
// video under the final name is left as it was.
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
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
                    "the run's --out folder. All frames must have the size of the first. A full "
                    "disk, the file size limit or an unwritable folder fails the node with the "
                    "file's name and the system's reason (checked every 30 frames and by "
                    "reading the finished file back: it must hold every frame written); nothing "
                    "is left under the final name or the temporary one, and an earlier video "
                    "under the final name stays as it was.")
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
    if (written_ % 30 == 0) check_room();
  }

  void finish(Context& ctx) override {
    if (failed_) return;  // the error was reported; the temporary file is gone
    if (!writer_) {
      if (count_ == 0) ctx.warn("no frames arrived: no video written");
      return;
    }
    writer_->release();
    writer_.reset();
    check_room();
    // Read the file back: every frame written must be in it.
    std::uint64_t frames = 0;
    {
      cv::VideoCapture cap(tmp_.string(), cv::CAP_FFMPEG);
      if (cap.isOpened())
        while (cap.grab()) ++frames;
    }
    if (frames != written_)
      fail("the finished file holds " + std::to_string(frames) + " of the " +
           std::to_string(written_) + " frames written (" + write_probe() + ")");
    std::error_code ec;
    std::filesystem::rename(tmp_, final_, ec);
    if (ec) {
      std::filesystem::remove(tmp_, ec);
      failed_ = true;
      throw std::runtime_error("cannot rename " + tmp_.string() + " to " + final_.string() + ": " +
                               ec.message());
    }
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
  // Throws (after removing the temporary file) naming the final file and the reason.
  [[noreturn]] void fail(const std::string& why) {
    if (writer_) writer_->release();
    writer_.reset();
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
    failed_ = true;
    throw std::runtime_error("cannot write video " + final_.string() + ": " + why +
                             "; nothing written under that name");
  }

  // The system's reason a further write would fail, from appending one byte to the temporary
  // file (it is removed afterwards), or a note that writing still works.
  std::string write_probe() const {
    const int fd = ::open(tmp_.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd < 0) return std::string("cannot reopen it: ") + std::strerror(errno);
    const char b = 0;
    const ssize_t n = ::write(fd, &b, 1);
    const int err = errno;
    ::close(fd);
    if (n == 1) return "the encoder or the disk lost data";
    return std::string("writing fails: ") + std::strerror(err);
  }

  // The temporary file against the disk's free space and the file size limit.
  void check_room() {
    struct stat st {};
    if (::stat(tmp_.c_str(), &st) != 0)
      fail(std::string("the temporary file ") + tmp_.string() +
           " is gone: " + std::strerror(errno));
    rlimit lim{};
    if (::getrlimit(RLIMIT_FSIZE, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY &&
        static_cast<rlim_t>(st.st_size) >= lim.rlim_cur)
      fail("the file reached the size limit of " + std::to_string(lim.rlim_cur) +
           " bytes (File too large)");
    struct statvfs vfs {};
    if (::statvfs(tmp_.parent_path().c_str(), &vfs) == 0 && vfs.f_bavail == 0)
      fail("the disk is full (No space left on device)");
  }

  void open(Context& ctx, int w, int h) {
    std::filesystem::path p = path_;
    if (p.is_relative()) {
      if (ctx.out_dir().empty())
        throw std::runtime_error("param 'path' is relative ('" + path_ +
                                 "') but the run has no --out folder");
      p = ctx.out_dir() / p;
    }
    final_ = p;
    if (!p.parent_path().empty()) {
      std::error_code ec;
      std::filesystem::create_directories(p.parent_path(), ec);
      if (ec)
        throw std::runtime_error("cannot write video " + final_.string() +
                                 ": cannot create the folder " + p.parent_path().string() + ": " +
                                 ec.message());
    }
    tmp_ = p.parent_path() / ("." + p.stem().string() + ".partial-" + std::to_string(::getpid()) +
                              p.extension().string());
    // Create the file ourselves first: OpenCV reports no reason when it cannot.
    {
      const int fd = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      if (fd < 0)
        throw std::runtime_error("cannot write video " + final_.string() + ": cannot create " +
                                 tmp_.string() + ": " + std::strerror(errno));
      ::close(fd);
    }
    const int fourcc = cv::VideoWriter::fourcc(codec_[0], codec_[1], codec_[2], codec_[3]);
    writer_ = std::make_unique<cv::VideoWriter>(tmp_.string(), cv::CAP_FFMPEG, fourcc, fps_,
                                                cv::Size(w, h), true);
    if (!writer_->isOpened()) {
      writer_.reset();
      std::error_code ec;
      std::filesystem::remove(tmp_, ec);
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
  bool failed_ = false;
};
CATHFLOW_REGISTER_NODE(VideoWriter);

}  // namespace
}  // namespace cathflow::render
