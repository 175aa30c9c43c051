// apps/grabber_sim/main.cpp — cathflow-grabber-sim: plays frames into the shared-memory frame
// ring at a given rate, as a stand-in for a real frame-grabber driver (devices.FrameGrabberShm
// reads them). Sources: a DICOM XA multi-frame (its FrameTime gives the default rate), a folder
// of images (sorted by name; 8- or 16-bit grey, colour converted to grey) or a video file
// (OpenCV). Timestamps are CLOCK_MONOTONIC at publication. Stops on SIGINT/SIGTERM, after
// --loops plays or --duration seconds, and removes the segment.
//
//   cathflow-grabber-sim --source angio.dcm [--segment /cathflow_xray] [--fps 30] [--slots 8]
//                        [--loops 0] [--duration 0]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <thread>

#include "nodes/devices/frame_ring.hpp"
#include "nodes/devices/xa_cine.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop = true;
}

struct Frames {
  int width = 0, height = 0, bits = 8;
  double fps = 0;
  std::vector<std::vector<std::uint16_t>> frames;
};

void add_mat(Frames& f, const cv::Mat& in, const std::string& what) {
  cv::Mat g = in;
  if (g.channels() == 3) cv::cvtColor(in, g, cv::COLOR_BGR2GRAY);
  if (g.channels() == 4) cv::cvtColor(in, g, cv::COLOR_BGRA2GRAY);
  if (g.depth() != CV_8U && g.depth() != CV_16U)
    throw std::runtime_error(what + ": expected 8- or 16-bit pixels, found OpenCV depth " +
                             std::to_string(g.depth()));
  const int bits = g.depth() == CV_8U ? 8 : 16;
  if (f.frames.empty()) {
    f.width = g.cols;
    f.height = g.rows;
    f.bits = bits;
  } else if (g.cols != f.width || g.rows != f.height || bits != f.bits) {
    throw std::runtime_error(what + ": expected " + std::to_string(f.width) + " x " +
                             std::to_string(f.height) + " " + std::to_string(f.bits) +
                             "-bit like the first frame, found " + std::to_string(g.cols) + " x " +
                             std::to_string(g.rows) + " " + std::to_string(bits) + "-bit");
  }
  std::vector<std::uint16_t> px(static_cast<std::size_t>(g.cols) * g.rows);
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x)
      px[static_cast<std::size_t>(y) * g.cols + x] =
          bits == 8 ? g.at<std::uint8_t>(y, x) : g.at<std::uint16_t>(y, x);
  f.frames.push_back(std::move(px));
}

Frames load(const std::filesystem::path& src) {
  Frames f;
  if (std::filesystem::is_directory(src)) {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(src))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& p : files) {
      const cv::Mat m = cv::imread(p.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
      if (m.empty()) continue;  // not an image
      add_mat(f, m, p.string());
    }
    if (f.frames.empty())
      throw std::runtime_error(src.string() + ": expected image files, found none OpenCV reads");
    return f;
  }
  if (!std::filesystem::exists(src)) throw std::runtime_error(src.string() + ": no such file");
  const std::string ext = src.extension().string();
  if (ext == ".dcm" || ext.empty()) {
    const auto c = cathflow::devices::load_xa_cine(src, true);
    f.width = c.width;
    f.height = c.height;
    f.bits = c.bits > 8 ? 16 : 8;
    f.fps = 1000.0 / c.frame_time_ms;
    f.frames = c.frames;
    return f;
  }
  cv::VideoCapture cap(src.string());
  if (!cap.isOpened())
    throw std::runtime_error(src.string() + ": expected a video OpenCV can open, found none");
  f.fps = cap.get(cv::CAP_PROP_FPS);
  cv::Mat m;
  while (cap.read(m) && f.frames.size() < 100000) add_mat(f, m, src.string());
  if (f.frames.empty()) throw std::runtime_error(src.string() + ": the video has no frames");
  return f;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cathflow-grabber-sim: plays frames into the shared-memory frame ring"};
  std::string source, segment = "/cathflow_xray";
  double fps = 0, duration = 0;
  int slots = 8, loops = 0;
  app.add_option("--source", source, "DICOM XA file, image folder or video file")->required();
  app.add_option("--segment", segment, "shared-memory name")->capture_default_str();
  app.add_option("--fps", fps, "frames per second (default: the source's, else 30)")
      ->check(CLI::Range(0.1, 1000.0));
  app.add_option("--slots", slots, "ring slots")->check(CLI::Range(1, 1024))->capture_default_str();
  app.add_option("--loops", loops, "plays of the source (0 = endless)")->capture_default_str();
  app.add_option("--duration", duration, "stop after this many seconds (0 = no limit)");
  CLI11_PARSE(app, argc, argv);
  try {
    const Frames f = load(source);
    const double rate = fps > 0 ? fps : (f.fps > 0 ? f.fps : 30.0);
    cathflow::devices::FrameRingWriter ring(segment, f.width, f.height, f.bits, slots);
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::fprintf(stderr,
                 "cathflow-grabber-sim: %zu frames %d x %d %d-bit at %.2f frames/s into %s\n",
                 f.frames.size(), f.width, f.height, f.bits, rate, segment.c_str());
    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    const auto period = std::chrono::duration<double>(1.0 / rate);
    std::uint64_t n = 0;
    while (!g_stop) {
      if (loops > 0 && n >= static_cast<std::uint64_t>(loops) * f.frames.size()) break;
      const auto due =
          start + std::chrono::duration_cast<clock::duration>(period * static_cast<double>(n));
      if (duration > 0 && due - start > std::chrono::duration<double>(duration)) break;
      // Heartbeats while waiting, so a slow rate is not taken for a stall.
      while (!g_stop && clock::now() + std::chrono::milliseconds(20) < due) {
        ring.heartbeat();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      std::this_thread::sleep_until(due);
      ring.write(f.frames[n % f.frames.size()], cathflow::devices::monotonic_ns());
      ++n;
    }
    std::fprintf(stderr, "cathflow-grabber-sim: %llu frames published\n",
                 static_cast<unsigned long long>(n));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cathflow-grabber-sim: %s\n", e.what());
    return 2;
  }
}
