// nodes/devices/video_capture_node.cpp — devices.VideoCapture: grey X-ray frames from a V4L2
// capture card (OpenCV VideoCapture, CAP_V4L2) or a video file (any OpenCV backend).
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "core/types/image.hpp"

namespace cathflow::devices {
namespace {

bool all_digits(const std::string& s) {
  return !s.empty() &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
}

class VideoCapture final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.VideoCapture",
               "Frames from a video capture card (V4L2: `device` = an index such as 0 or a path "
               "such as /dev/video0) or a video file (`path`; any format Debian's OpenCV "
               "decodes), as grey XrayFrames (colour sources are converted with the ITU-R "
               "BT.601 luma weights; 16-bit output scales 8-bit values by 257). Timestamps: a "
               "file's frames keep the file's own times (CAP_PROP_POS_MSEC, else index / FPS) "
               "from `start_s`, so a live run plays them at the file's rate; a device's frames "
               "are stamped with the run clock when grabbed (live runs) or index / FPS (batch). "
               "End of file: an info and the stream ends. A device that stops delivering "
               "frames (unplugged, signal lost) for `timeout_s`: a warning naming it and the "
               "stream ends (OpenCV's V4L2 reads wait in whole seconds: the environment "
               "variable OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT is set to ceil(timeout_s) unless "
               "already set (OpenCV reads it once per process, at the first V4L2 read), so "
               "detection and a stop take up to that long). A missing device or "
               "file is an error naming it.")
        .source()
        .output("frames", "XrayFrame", "grey frames, 8 or 16 bits")
        .param(ParamDecl::path("path", "", "a video file (leave empty for a device)"))
        .param(ParamDecl::string("device", "",
                                 "a V4L2 device: index (\"0\") or path (\"/dev/video0\"); leave "
                                 "empty for a file"))
        .param(ParamDecl::choice("bits", "8", {"8", "16"}, "pixel depth of the frames"))
        .param(ParamDecl::real("fps", 0,
                               "frame rate when the source does not give one, or to override "
                               "it (0 = the source's, else 30)")
                   .range(0, 1000)
                   .with_unit("frames/s"))
        .param(ParamDecl::integer("width", 0, "requested capture width (devices; 0 = default)")
                   .range(0, 16384)
                   .with_unit("px"))
        .param(ParamDecl::integer("height", 0, "requested capture height (devices; 0 = default)")
                   .range(0, 16384)
                   .with_unit("px"))
        .param(ParamDecl::integer("max_frames", 0, "stop after this many frames (0 = all)")
                   .range(0, 1e12))
        .param(ParamDecl::real("timeout_s", 1.0,
                               "a device that delivers no frame for this long is lost")
                   .range(0.05, 60)
                   .with_unit("s"))
        .param(ParamDecl::real("start_s", 0, "time of the first frame on the run clock")
                   .range(0, 1e9)
                   .with_unit("s"));
  }

  void configure(const Params& p) override {
    path_ = p.get_path("path");
    device_ = p.get_string("device");
    if (path_.empty() == device_.empty())
      throw std::invalid_argument(
          path_.empty() ? "params 'path' and 'device' are both empty: give a video file or a "
                          "V4L2 device (index or /dev/videoN)"
                        : "params 'path' (" + path_.string() + ") and 'device' (" + device_ +
                              ") are both set: give one");
    bits_ = p.get_enum("bits") == "16" ? 16 : 8;
    fps_param_ = p.get_float("fps");
    max_frames_ = static_cast<std::uint64_t>(p.get_int("max_frames"));
    timeout_s_ = p.get_float("timeout_s");
    start_ns_ = static_cast<std::int64_t>(std::llround(p.get_float("start_s") * 1e9));
    if (!path_.empty()) {
      std::error_code ec;
      if (!std::filesystem::exists(path_, ec))
        throw std::runtime_error("video file '" + path_.string() + "' does not exist");
      if (!std::filesystem::is_regular_file(path_, ec))
        throw std::runtime_error("video file '" + path_.string() + "' is not a regular file");
      cap_.open(path_.string(), cv::CAP_ANY);
      if (!cap_.isOpened())
        throw std::runtime_error("video file '" + path_.string() +
                                 "': OpenCV cannot open or decode it (unknown container or codec)");
      name_ = "video file '" + path_.string() + "'";
    } else {
      std::string dev_path;
      int index = -1;
      if (all_digits(device_)) {
        index = std::stoi(device_);
        dev_path = "/dev/video" + device_;
      } else {
        dev_path = device_;
      }
      name_ = "V4L2 device '" + device_ + "'";
      // OpenCV's V4L2 backend waits in select() for up to OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT
      // seconds (10 by default) per read, read once per process at the first V4L2 read:
      // bound it by timeout_s unless the user has set it.
      if (std::getenv("OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT") == nullptr) {
        const std::string secs =
            std::to_string(std::max(1, static_cast<int>(std::ceil(timeout_s_))));
        ::setenv("OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT", secs.c_str(), 0);
      }
      struct stat st {};
      if (::stat(dev_path.c_str(), &st) != 0)
        throw std::runtime_error(name_ + ": " + dev_path +
                                 " does not exist (no capture card "
                                 "there; see `v4l2-ctl --list-devices`)");
      if (!S_ISCHR(st.st_mode))
        throw std::runtime_error(name_ + ": " + dev_path + " is not a character device");
      if (index >= 0)
        cap_.open(index, cv::CAP_V4L2);
      else
        cap_.open(dev_path, cv::CAP_V4L2);
      if (!cap_.isOpened())
        throw std::runtime_error(name_ + ": OpenCV cannot open " + dev_path +
                                 " (busy, no permission, or not a capture device)");
      const int w = static_cast<int>(p.get_int("width")), h = static_cast<int>(p.get_int("height"));
      if (w > 0) cap_.set(cv::CAP_PROP_FRAME_WIDTH, w);
      if (h > 0) cap_.set(cv::CAP_PROP_FRAME_HEIGHT, h);
      if (fps_param_ > 0) cap_.set(cv::CAP_PROP_FPS, fps_param_);
    }
    const double src_fps = cap_.get(cv::CAP_PROP_FPS);
    fps_ = fps_param_ > 0 ? fps_param_ : (src_fps > 0 && std::isfinite(src_fps) ? src_fps : 30.0);
  }

  bool generate(Context& ctx) override {
    if (max_frames_ > 0 && index_ >= max_frames_) return false;
    cv::Mat img;
    const bool file = !path_.empty();
    if (!read_frame(ctx, img)) {
      if (ctx.stop_requested()) return false;
      if (file) {
        if (index_ == 0) throw std::runtime_error(name_ + ": no frame could be decoded");
        ctx.info(name_ + ": end of file after " + std::to_string(index_) + " frames");
      } else {
        ctx.warn(name_ + ": no frame for " + num(timeout_s_) + " s after " +
                 std::to_string(index_) +
                 " frames — device lost (unplugged or no signal); "
                 "stream ended");
      }
      return false;
    }
    auto f = std::make_shared<XrayFrame>();
    to_grey(img, *f);
    std::int64_t t;
    if (file) {
      const double ms = cap_.get(cv::CAP_PROP_POS_MSEC);
      // POS_MSEC is the position after the read for some backends: use index / fps when it does
      // not advance as expected.
      const double by_index = static_cast<double>(index_) * 1000.0 / fps_;
      const double use = (fps_param_ <= 0 && std::isfinite(ms) && ms >= 0 &&
                          std::abs(ms - by_index) < 0.5 * 1000.0 / fps_)
                             ? ms
                             : by_index;
      t = start_ns_ + static_cast<std::int64_t>(std::llround(use * 1e6));
    } else if (ctx.is_live()) {
      t = std::max(ctx.now_ns(), last_t_ + 1);
    } else {
      t = start_ns_ + static_cast<std::int64_t>(std::llround(index_ * 1e9 / fps_));
    }
    if (index_ > 0 && t <= last_t_) t = last_t_ + 1;  // strictly increasing
    last_t_ = t;
    f->frame_number = index_;
    f->timestamp_ns = t;
    EmitMeta meta;
    meta.timestamp_ns = t;
    meta.seq = index_;
    ctx.emit("frames", std::shared_ptr<const XrayFrame>(std::move(f)), meta);
    ++index_;
    if (max_frames_ > 0) ctx.progress(static_cast<double>(index_) / max_frames_);
    return !ctx.stop_requested();
  }

  void interrupt() override { interrupted_ = true; }

 private:
  // A file: one read. A device: grab until a frame comes or `timeout_s` passes (a V4L2 read
  // returns false on a timeout or a lost device).
  bool read_frame(Context& ctx, cv::Mat& img) {
    if (!path_.empty()) return cap_.read(img) && !img.empty();
    const auto t0 = std::chrono::steady_clock::now();
    while (!interrupted_ && !ctx.stop_requested()) {
      if (cap_.read(img) && !img.empty()) return true;
      if (std::chrono::steady_clock::now() - t0 > std::chrono::duration<double>(timeout_s_))
        return false;
      if (!ctx.wait_for_ns(10'000'000)) return false;
    }
    return false;
  }

  void to_grey(const cv::Mat& in, XrayFrame& f) const {
    cv::Mat g;
    if (in.channels() == 3)
      cv::cvtColor(in, g, cv::COLOR_BGR2GRAY);
    else if (in.channels() == 4)
      cv::cvtColor(in, g, cv::COLOR_BGRA2GRAY);
    else
      g = in;
    f.width = g.cols;
    f.height = g.rows;
    f.bits = bits_;
    f.pixels.resize(static_cast<std::size_t>(g.cols) * g.rows);
    const bool deep = g.depth() == CV_16U;
    cv::Mat src = g;
    if (!deep && g.depth() != CV_8U) g.convertTo(src, CV_8U);
    for (int y = 0; y < src.rows; ++y) {
      std::uint16_t* out = f.pixels.data() + static_cast<std::size_t>(y) * src.cols;
      if (deep) {
        const auto* row = src.ptr<std::uint16_t>(y);
        for (int x = 0; x < src.cols; ++x)
          out[x] = bits_ == 16 ? row[x] : static_cast<std::uint16_t>(row[x] >> 8);
      } else {
        const auto* row = src.ptr<std::uint8_t>(y);
        for (int x = 0; x < src.cols; ++x)
          out[x] = bits_ == 16 ? static_cast<std::uint16_t>(row[x] * 257) : row[x];
      }
    }
  }

  cv::VideoCapture cap_;
  std::filesystem::path path_;
  std::string device_, name_;
  int bits_ = 8;
  double fps_param_ = 0, fps_ = 30, timeout_s_ = 1;
  std::uint64_t max_frames_ = 0, index_ = 0;
  std::int64_t start_ns_ = 0, last_t_ = 0;
  std::atomic<bool> interrupted_{false};
};
CATHFLOW_REGISTER_NODE(VideoCapture);

}  // namespace
}  // namespace cathflow::devices
