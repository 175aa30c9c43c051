// nodes/devices/frame_grabber_shm_node.cpp — devices.FrameGrabberShm: X-ray frames from a
// frame-grabber process through the shared-memory frame ring (frame_ring.hpp).
#include <chrono>
#include <memory>
#include <optional>
#include <thread>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "nodes/devices/frame_ring.hpp"

namespace cathflow::devices {
namespace {

class FrameGrabberShm final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.FrameGrabberShm",
               "Reads X-ray frames that a frame-grabber process writes into a POSIX shared-memory "
               "frame ring (documented header, seqlock per slot, so no torn frames). Emits the "
               "newest complete frame each time one is published, counts dropped frames from "
               "the sequence numbers, and detects a stalled producer (no frame or heartbeat for "
               "`stall_ms`) and a vanished one (its process gone): a stall is a warning and "
               "reading goes on; a vanished producer ends the stream with an error. A bad header "
               "(magic, version, sizes that overflow the segment) is refused.")
        .output("frames", "XrayFrame",
                "the frames; timestamp = the producer's acquisition time (CLOCK_MONOTONIC)")
        .param(ParamDecl::string("segment", "/cathflow_xray", "shared-memory name (\"/name\")"))
        .param(ParamDecl::real("stall_ms", 150,
                               "producer silent this long: stalled (detected within stall_ms "
                               "plus one poll)")
                   .range(10, 60000)
                   .with_unit("ms"))
        .param(ParamDecl::real("poll_ms", 1, "how often to look for a new frame")
                   .range(0.1, 100)
                   .with_unit("ms"))
        .param(ParamDecl::real("open_timeout_s", 5, "wait this long for the segment to appear")
                   .range(0, 3600)
                   .with_unit("s"))
        .param(ParamDecl::integer("max_frames", 0, "stop after this many frames (0 = no limit)")
                   .range(0, 1000000000))
        .source();
  }

  void configure(const Params& p) override {
    segment_ = p.get_string("segment");
    stall_ms_ = p.get_float("stall_ms");
    poll_ms_ = p.get_float("poll_ms");
    open_timeout_s_ = p.get_float("open_timeout_s");
    max_frames_ = static_cast<std::uint64_t>(p.get_int("max_frames"));
  }

  void interrupt() override { interrupted_ = true; }

  bool generate(Context& ctx) override {
    using clock = std::chrono::steady_clock;
    const auto poll = std::chrono::microseconds(static_cast<long>(poll_ms_ * 1000));
    if (!reader_) {
      const auto deadline =
          clock::now() + std::chrono::milliseconds(static_cast<long>(open_timeout_s_ * 1000));
      for (;;) {
        try {
          reader_.emplace(segment_);
          break;
        } catch (const std::exception& e) {
          // A missing segment may still appear; a bad header will not get better.
          if (std::string(e.what()).find("bad frame ring header") != std::string::npos ||
              clock::now() >= deadline)
            throw;
        }
        if (ctx.stop_requested() || interrupted_) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    for (;;) {
      if (ctx.stop_requested() || interrupted_) return false;
      if (reader_->read_newest(frame_)) {
        if (stalled_) {
          ctx.info("producer resumed at frame " + std::to_string(frame_.frame_number));
          stalled_ = false;
        }
        auto f = std::make_shared<XrayFrame>();
        f->width = frame_.width;
        f->height = frame_.height;
        f->bits = frame_.bits;
        f->pixels = frame_.pixels;
        f->frame_number = frame_.frame_number;
        f->timestamp_ns = frame_.timestamp_ns;
        if (reader_->dropped() != reported_drops_) {
          reported_drops_ = reader_->dropped();
          ctx.warn(std::to_string(reported_drops_) + " frames dropped so far");
        }
        EmitMeta meta;
        meta.timestamp_ns = frame_.timestamp_ns;
        meta.seq = frame_.frame_number;
        ctx.emit("frames", std::shared_ptr<const XrayFrame>(std::move(f)), meta);
        ++emitted_;
        return max_frames_ == 0 || emitted_ < max_frames_;
      }
      const double silence = reader_->producer_silence_ms();
      if (silence > stall_ms_) {
        if (!reader_->producer_alive())
          throw std::runtime_error("shared memory '" + segment_ + "': the producer (pid " +
                                   std::to_string(reader_->header().producer_pid) +
                                   ") has gone; last frame " +
                                   std::to_string(reader_->header().published.load()) +
                                   ", silent for " + std::to_string(silence) + " ms");
        if (!stalled_) {
          stalled_ = true;
          ctx.warn("producer stalled: no frame for " + std::to_string(silence) + " ms (limit " +
                   std::to_string(stall_ms_) + " ms)");
        }
      }
      std::this_thread::sleep_for(poll);
    }
  }

  bool stalled() const { return stalled_; }

 private:
  std::string segment_;
  double stall_ms_ = 150, poll_ms_ = 1, open_timeout_s_ = 5;
  std::uint64_t max_frames_ = 0, emitted_ = 0, reported_drops_ = 0;
  std::optional<FrameRingReader> reader_;
  RingFrame frame_;
  bool stalled_ = false;
  std::atomic<bool> interrupted_{false};
};
CATHFLOW_REGISTER_NODE(FrameGrabberShm);

}  // namespace
}  // namespace cathflow::devices
