// nodes/devices/frame_clock_node.cpp — devices.FrameClock: frame times at a fixed rate, the trigger
// of devices.XraySynthetic (and of anything else that makes one output per frame time).
#include <cmath>
#include <cstdint>
#include <memory>

#include "core/graph/node.hpp"

namespace cathflow::devices {
namespace {

class FrameClock final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devices.FrameClock",
                    "Emits frame numbers 0, 1, 2, ... timestamped start_s + n / rate_hz on the run "
                    "clock. In live runs each is released at its own time (paced by the run "
                    "clock, realtime or simulated); in batch runs they come as fast as the graph "
                    "takes them. `count` frames, or endless with count = 0 (live runs only: a "
                    "batch run needs an end).")
        .source()
        .output("tick", "Int", "the frame number, at the frame's timestamp")
        .param(
            ParamDecl::real("rate_hz", 30, "frames per second").range(0.01, 10000).with_unit("Hz"))
        .param(ParamDecl::integer("count", 300, "number of frames (0 = endless, live runs only)")
                   .range(0, 1e12))
        .param(ParamDecl::real("start_s", 0, "time of frame 0 on the run clock")
                   .range(0, 1e9)
                   .with_unit("s"));
  }

  void configure(const Params& p) override {
    rate_ = p.get_float("rate_hz");
    count_ = static_cast<std::uint64_t>(p.get_int("count"));
    start_ns_ = static_cast<std::int64_t>(std::llround(p.get_float("start_s") * 1e9));
  }

  bool generate(Context& ctx) override {
    if (count_ == 0 && !ctx.is_live())
      throw std::runtime_error(
          "count = 0 (endless) needs a live run (`cathflow run --live`); "
          "give `count` for a batch run");
    if (count_ > 0 && n_ >= count_) return false;
    EmitMeta meta;
    meta.timestamp_ns =
        start_ns_ + static_cast<std::int64_t>(std::llround(static_cast<double>(n_) * 1e9 / rate_));
    meta.seq = n_;
    ctx.emit("tick", std::make_shared<const std::int64_t>(static_cast<std::int64_t>(n_)), meta);
    ++n_;
    if (count_ > 0) ctx.progress(static_cast<double>(n_) / static_cast<double>(count_));
    return count_ == 0 || n_ < count_;
  }

 private:
  double rate_ = 30;
  std::uint64_t count_ = 300, n_ = 0;
  std::int64_t start_ns_ = 0;
};
CATHFLOW_REGISTER_NODE(FrameClock);

}  // namespace
}  // namespace cathflow::devices
