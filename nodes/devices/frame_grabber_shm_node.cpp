// nodes/devices/frame_grabber_shm_node.cpp — devices.FrameGrabberShm: X-ray frames from a
// frame-grabber process through the shared-memory frame ring (frame_ring.hpp).
//
// Faults, as a lab sees them: a silent producer is shown as a warning on the node (its state and
// message, which the editor and the run's progress snapshots show) `stall_ms` after its last
// frame or heartbeat; a producer process that has gone (killed, crashed) is a warning too, and
// the node watches the segment name until a restarted producer recreates it, then goes on with
// its frames — no restart of cathflow (on_producer_gone = "fail" ends the stream instead). While
// no frame comes, the last one is sent again every `hold_ms` (same pixels, frame number and
// acquisition time: a last-image hold), so the overlay, which draws per frame, redraws it marked
// "FRAMES STALLED" instead of leaving a frozen image that looks live; the first new frame after
// the gap carries the overlay's "FRAMES INTERRUPTED" warning.
#include <chrono>
#include <memory>
#include <optional>
#include <thread>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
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
               "`stall_ms`: a warning on the node, reading goes on) and a vanished one (its "
               "process gone, e.g. killed). A vanished producer is a warning too: the node "
               "keeps opening the segment name until a restarted producer has recreated it, and "
               "goes on with the new producer's frames, with a warning saying when it resumed "
               "(on_producer_gone = fail: the stream ends with an error instead). While "
               "stalled or gone, the last frame is sent again every `hold_ms` (a last-image "
               "hold: same pixels, frame_number and acquisition timestamp, a new sequence "
               "number), so render.Overlay redraws it marked FRAMES STALLED. Sequence numbers "
               "count the messages sent and keep increasing across a restart; frame_number is "
               "the producer's own counter. A bad header (magic, version, sizes that overflow "
               "the segment) is refused.")
        .output("frames", "XrayFrame",
                "the frames; timestamp = the producer's acquisition time (CLOCK_MONOTONIC) "
                "on the run clock")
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
        .param(ParamDecl::real("hold_ms", 100,
                               "while stalled, send the last frame again this often (0 = never)")
                   .range(0, 10000)
                   .with_unit("ms"))
        .param(ParamDecl::choice("on_producer_gone", "wait", {"wait", "fail"},
                                 "when the producer process has gone: wait for a restarted one "
                                 "(a warning meanwhile), or end the stream with an error"))
        .source();
  }

  void configure(const Params& p) override {
    segment_ = p.get_string("segment");
    stall_ms_ = p.get_float("stall_ms");
    poll_ms_ = p.get_float("poll_ms");
    open_timeout_s_ = p.get_float("open_timeout_s");
    max_frames_ = static_cast<std::uint64_t>(p.get_int("max_frames"));
    fail_when_gone_ = p.get_enum("on_producer_gone") == "fail";
    hold_ms_ = p.get_float("hold_ms");
  }

  void interrupt() override { interrupted_ = true; }

  bool generate(Context& ctx) override {
    using clock = std::chrono::steady_clock;
    const auto poll = std::chrono::microseconds(static_cast<long>(poll_ms_ * 1000));
    if (!reader_) {
      const auto deadline =
          clock::now() + std::chrono::milliseconds(static_cast<long>(open_timeout_s_ * 1000));
      std::optional<clock::time_point> bad_since;
      for (;;) {
        try {
          reader_ = std::make_unique<FrameRingReader>(segment_);
          break;
        } catch (const std::exception& e) {
          // A missing segment may still appear. A bad header is final, unless the producer is
          // still writing it (the segment exists before its header does; the magic comes last):
          // it gets half a second.
          if (std::string(e.what()).find("bad frame ring header") != std::string::npos) {
            if (!bad_since) bad_since = clock::now();
            if (clock::now() - *bad_since > std::chrono::milliseconds(500)) throw;
          }
          if (clock::now() >= deadline) throw;
        }
        if (ctx.stop_requested() || interrupted_) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    for (;;) {
      if (ctx.stop_requested() || interrupted_) return false;
      if (gone_ && !reconnect(ctx)) {
        if (hold(ctx)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      if (reader_->read_newest(frame_)) {
        // The producer's clock (CLOCK_MONOTONIC) on the run clock: one offset, taken at the first
        // frame (realtime runs: the run clock is the same clock from the run's start).
        if (!have_offset_) {
          clock_offset_ns_ = monotonic_ns() - ctx.now_ns();
          have_offset_ = true;
        }
        const std::int64_t ts = frame_.timestamp_ns - clock_offset_ns_;
        if (stalled_) {
          ctx.warn("producer resumed at frame " + std::to_string(frame_.frame_number) +
                   (restarts_ > 0 ? " (restarted " + std::to_string(restarts_) + " time(s))"
                                  : std::string()) +
                   " after " + std::to_string(static_cast<long>((ts - last_ts_) * 1e-6)) +
                   " ms without frames");
          stalled_ = false;
        }
        last_ts_ = ts;
        auto f = std::make_shared<XrayFrame>();
        f->width = frame_.width;
        f->height = frame_.height;
        f->bits = frame_.bits;
        f->pixels = frame_.pixels;
        f->frame_number = frame_.frame_number;
        f->timestamp_ns = ts;
        if (drops_before_ + reader_->dropped() != reported_drops_) {
          reported_drops_ = drops_before_ + reader_->dropped();
          ctx.warn(std::to_string(reported_drops_) + " frames dropped so far");
        }
        EmitMeta meta;
        meta.timestamp_ns = ts;
        meta.seq = next_seq_++;
        last_frame_ = f;
        ctx.emit("frames", std::shared_ptr<const XrayFrame>(std::move(f)), meta);
        ++emitted_;
        return max_frames_ == 0 || emitted_ < max_frames_;
      }
      const double silence = reader_->producer_silence_ms();
      if (silence > stall_ms_) {
        if (!reader_->producer_alive()) {
          const std::string what = "shared memory '" + segment_ + "': the producer (pid " +
                                   std::to_string(reader_->header().producer_pid) +
                                   ") has gone; last frame " +
                                   std::to_string(reader_->header().published.load()) +
                                   ", silent for " + std::to_string(silence) + " ms";
          if (fail_when_gone_) throw std::runtime_error(what);
          ctx.warn(what + "; waiting for a restarted producer");
          if (!stalled_) last_hold_ = {};
          stalled_ = true;
          gone_ = true;
          gone_pid_ = reader_->header().producer_pid;
          continue;
        }
        if (!stalled_) {
          stalled_ = true;
          last_hold_ = {};
          ctx.warn("producer stalled: no frame for " + std::to_string(silence) + " ms (limit " +
                   num(stall_ms_) + " ms)");
        }
        if (hold(ctx)) return true;
      }
      std::this_thread::sleep_for(poll);
    }
  }

  bool stalled() const { return stalled_; }

 private:
  // While stalled: sends the last frame again when hold_ms has passed since the last time.
  bool hold(Context& ctx) {
    if (!stalled_ || hold_ms_ <= 0 || !last_frame_) return false;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_hold_ < std::chrono::duration<double, std::milli>(hold_ms_)) return false;
    last_hold_ = now;
    EmitMeta meta;
    meta.timestamp_ns = last_frame_->timestamp_ns;
    meta.seq = next_seq_++;
    ctx.emit("frames", last_frame_, meta);
    return true;
  }

  // After the producer has gone: opens the segment name again; true once it belongs to a new,
  // live producer (a restarted grabber recreates it). Anything else (the old segment still
  // there, none yet, a header being written) is tried again later.
  bool reconnect(Context& ctx) {
    try {
      auto r = std::make_unique<FrameRingReader>(segment_);
      if (r->header().producer_pid == gone_pid_ || !r->producer_alive()) return false;
      drops_before_ += reader_->dropped();
      reader_ = std::move(r);
      gone_ = false;
      ++restarts_;
      ctx.warn("shared memory '" + segment_ + "': a new producer (pid " +
               std::to_string(reader_->header().producer_pid) +
               ") has opened it; waiting for "
               "its frames");
      return true;
    } catch (const std::exception&) {
      return false;
    }
  }

  std::string segment_;
  double stall_ms_ = 150, poll_ms_ = 1, open_timeout_s_ = 5;
  std::uint64_t max_frames_ = 0, emitted_ = 0, reported_drops_ = 0;
  std::unique_ptr<FrameRingReader> reader_;
  RingFrame frame_;
  bool stalled_ = false, gone_ = false, fail_when_gone_ = false, have_offset_ = false;
  std::uint32_t gone_pid_ = 0;
  std::uint64_t next_seq_ = 0, drops_before_ = 0, restarts_ = 0;
  double hold_ms_ = 100;
  std::shared_ptr<const XrayFrame> last_frame_;
  std::chrono::steady_clock::time_point last_hold_{};
  std::int64_t clock_offset_ns_ = 0, last_ts_ = 0;
  std::atomic<bool> interrupted_{false};
};
CATHFLOW_REGISTER_NODE(FrameGrabberShm);

}  // namespace
}  // namespace cathflow::devices
