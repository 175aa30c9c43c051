// bench/soak/soak_graph.hpp — the soak: a simulated catheterisation procedure replayed as fast as
// possible on the simulated clock (live run). Sources: 30 frames/s of X-ray frames, a 1 kHz
// synthetic ECG (devices.EcgSynthetic), 60 Hz tracking poses. Processing: devices.RPeakDetector
// on the ECG, and a per-frame join (bounded frame queue with drop_oldest + the newest R-peak and
// pose, as the cardiac-phase and overlay nodes read them). Once per simulated minute the join
// samples the process's resident memory, its open file descriptors and the wall-clock latency
// from each frame's emission to its join (p50/p99/max over that minute). Used by bench/soak
// (one hour) and tests/reliability/soak_test.cpp (a few minutes).
#pragma once

#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/graph/executor.hpp"
#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"

namespace cathflow::soak {

/// One simulated minute, as the join saw it.
struct MinuteSample {
  int minute = 0;
  double rss_mb = 0;
  int open_fds = 0;
  std::uint64_t frames = 0, poses = 0;  // joined frames, poses seen (cumulative)
  std::uint64_t rpeaks = 0;             // R-peaks seen (cumulative)
  double lat_p50_ms = 0, lat_p99_ms = 0, lat_max_ms = 0;
  double wall_s = 0;  // wall-clock seconds since the run started
};

inline double rss_mb() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return static_cast<double>(resident) * static_cast<double>(::sysconf(_SC_PAGESIZE)) / 1048576.0;
}

inline int open_fds() {
  int n = 0;
  if (DIR* d = ::opendir("/proc/self/fd")) {
    while (const dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') ++n;
    ::closedir(d);
    --n;  // the descriptor of this listing
  }
  return n;
}

/// State shared by the soak's nodes (one soak at a time per process).
struct Shared {
  static constexpr std::size_t kRing = 1 << 16;
  std::array<std::atomic<std::int64_t>, kRing> emitted_wall_ns{};  // by frame number % kRing
  std::atomic<std::uint64_t> frames_emitted{0}, poses_emitted{0};
  std::mutex mutex;
  std::vector<MinuteSample> minutes;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  static Shared& instance() {
    static Shared s;
    return s;
  }
  void reset() {
    for (auto& a : emitted_wall_ns) a.store(0);
    frames_emitted = 0;
    poses_emitted = 0;
    std::lock_guard l(mutex);
    minutes.clear();
    start = std::chrono::steady_clock::now();
  }
};

inline std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

class Frames final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("soak.Frames", "X-ray frames at `fps` for `seconds` (soak test source).")
        .source()
        .output("frames", "XrayFrame", "width x height 16-bit frames, timestamps i / fps")
        .param(ParamDecl::real("fps", 30, "frame rate").range(1, 1000).with_unit("Hz"))
        .param(ParamDecl::real("seconds", 3600, "procedure length").range(0, 1e6).with_unit("s"))
        .param(ParamDecl::integer("size", 256, "width = height").range(8, 4096));
  }
  void configure(const Params& p) override {
    fps_ = p.get_float("fps");
    n_ = static_cast<std::uint64_t>(p.get_float("seconds") * fps_);
    size_ = static_cast<int>(p.get_int("size"));
  }
  bool generate(Context& ctx) override {
    if (i_ >= n_) return false;
    auto f = std::make_shared<XrayFrame>();
    f->width = f->height = size_;
    f->bits = 16;
    f->pixels.assign(static_cast<std::size_t>(size_) * size_, static_cast<std::uint16_t>(i_));
    f->frame_number = i_;
    f->timestamp_ns = static_cast<std::int64_t>(static_cast<double>(i_) / fps_ * 1e9);
    Shared::instance().emitted_wall_ns[i_ % Shared::kRing].store(wall_ns());
    ++Shared::instance().frames_emitted;
    ctx.emit("frames", std::shared_ptr<const XrayFrame>(f), EmitMeta{f->timestamp_ns, i_, {}});
    return ++i_ < n_;
  }

 private:
  double fps_ = 30;
  int size_ = 256;
  std::uint64_t n_ = 0, i_ = 0;
};

class Poses final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("soak.Poses", "Tracking poses at `rate_hz` for `seconds` (soak test source).")
        .source()
        .output("poses", "Pose", "the C-arm tool's pose, timestamps i / rate")
        .param(ParamDecl::real("rate_hz", 60, "pose rate").range(1, 10000).with_unit("Hz"))
        .param(ParamDecl::real("seconds", 3600, "procedure length").range(0, 1e6).with_unit("s"));
  }
  void configure(const Params& p) override {
    rate_ = p.get_float("rate_hz");
    n_ = static_cast<std::uint64_t>(p.get_float("seconds") * rate_);
  }
  bool generate(Context& ctx) override {
    if (i_ >= n_) return false;
    auto pose = std::make_shared<Pose>();
    pose->tool = "carm";
    pose->timestamp_ns = static_cast<std::int64_t>(static_cast<double>(i_) / rate_ * 1e9);
    ++Shared::instance().poses_emitted;
    ctx.emit("poses", std::shared_ptr<const Pose>(pose), EmitMeta{pose->timestamp_ns, i_, {}});
    return ++i_ < n_;
  }

 private:
  double rate_ = 60;
  std::uint64_t n_ = 0, i_ = 0;
};

class Join final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("soak.Join",
                    "Per frame: the newest R-peak and pose (as the overlay reads them); samples "
                    "memory, open files and latency once per simulated minute.")
        .bounded_input("frames", "XrayFrame", "frames (queue of 64, oldest dropped when full)", 64,
                       FullPolicy::DropOldest)
        .optional_input("rpeaks", "RPeak", "newest R-peak", InputPolicy::Latest)
        .optional_input("poses", "Pose", "newest pose", InputPolicy::Latest)
        .output("phase", "Float", "seconds since the newest R-peak (or -1)");
  }
  void process(Context& ctx) override {
    const auto f = ctx.in<XrayFrame>("frames");
    const std::int64_t t0 = Shared::instance().emitted_wall_ns[f->frame_number % Shared::kRing];
    lat_.push_back(static_cast<double>(wall_ns() - t0) * 1e-6);
    ++frames_;
    double since = -1;
    if (ctx.has_input("rpeaks")) {
      const Message& m = ctx.input("rpeaks");
      if (m.seq != last_rpeak_seq_ || rpeaks_ == 0) {
        last_rpeak_seq_ = m.seq;
        ++rpeaks_;
      }
      since = static_cast<double>(f->timestamp_ns - m.timestamp_ns) * 1e-9;
    }
    if (ctx.has_input("poses")) poses_ = ctx.input("poses").seq + 1;
    const int minute = static_cast<int>(f->timestamp_ns / 60'000'000'000LL);
    if (minute != minute_) {
      if (minute_ >= 0) sample(minute_ + 1);
      minute_ = minute;
    }
    ctx.emit("phase", std::make_shared<const double>(since));
  }
  void finish(Context&) override {
    if (!lat_.empty()) sample(minute_ + 1);
  }

 private:
  void sample(int minute) {
    MinuteSample s;
    s.minute = minute;
    s.rss_mb = rss_mb();
    s.open_fds = open_fds();
    s.frames = frames_;
    s.rpeaks = rpeaks_;
    s.poses = poses_;
    std::sort(lat_.begin(), lat_.end());
    if (!lat_.empty()) {
      s.lat_p50_ms = lat_[lat_.size() / 2];
      s.lat_p99_ms = lat_[std::min(lat_.size() - 1, lat_.size() * 99 / 100)];
      s.lat_max_ms = lat_.back();
    }
    lat_.clear();
    s.wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - Shared::instance().start)
            .count();
    std::lock_guard l(Shared::instance().mutex);
    Shared::instance().minutes.push_back(s);
  }
  std::vector<double> lat_;
  std::uint64_t frames_ = 0, rpeaks_ = 0, poses_ = 0, last_rpeak_seq_ = 0;
  int minute_ = -1;
};

/// Counts what reaches the end of the graph (holds nothing).
class Count final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("soak.Count", "Counts the messages it receives; keeps none.")
        .input("in", "Any", "messages");
  }
  void process(Context&) override { ++n_; }

 private:
  std::uint64_t n_ = 0;
};

/// The soak graph for `seconds` of procedure.
inline Graph make_graph(double seconds, int frame_size = 256) {
  Graph g;
  g.add_node("frames", "soak.Frames",
             json{{"fps", 30}, {"seconds", seconds}, {"size", frame_size}});
  g.add_node("ecg", "devices.EcgSynthetic",
             json{{"duration_s", seconds}, {"sample_rate_hz", 1000}, {"block_s", 0.01}});
  g.add_node("poses", "soak.Poses", json{{"rate_hz", 60}, {"seconds", seconds}});
  g.add_node("rpeaks", "devices.RPeakDetector");
  g.add_node("join", "soak.Join");
  g.add_node("end", "soak.Count");
  g.add_link("ecg.ecg", "rpeaks.ecg");
  g.add_link("frames.frames", "join.frames");
  g.add_link("rpeaks.rpeaks", "join.rpeaks");
  g.add_link("poses.poses", "join.poses");
  g.add_link("join.phase", "end.in");
  return g;
}

struct SoakResult {
  RunResult run;
  std::vector<MinuteSample> minutes;
  std::uint64_t frames_emitted = 0, poses_emitted = 0;
  std::uint64_t frame_drops = 0;  // dropped by the join's bounded frame queue (run report)
  double wall_s = 0;
};

/// Runs the soak on the simulated clock, as fast as possible.
inline SoakResult run(double seconds, int frame_size = 256, int threads = 0) {
  Shared::instance().reset();
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = threads;
  const auto t0 = std::chrono::steady_clock::now();
  SoakResult r;
  r.run = run_graph(make_graph(seconds, frame_size), o);
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  {
    std::lock_guard l(Shared::instance().mutex);
    r.minutes = Shared::instance().minutes;
  }
  r.frames_emitted = Shared::instance().frames_emitted;
  r.poses_emitted = Shared::instance().poses_emitted;
  if (const NodeReport* j = r.run.node("join"))
    for (const auto& in : j->inputs)
      if (in.name == "frames") r.frame_drops = in.drops;
  return r;
}

}  // namespace cathflow::soak

// Registered where this header is included (one binary each: the bench, the reliability tests).
CATHFLOW_REGISTER_NODE(cathflow::soak::Frames);
CATHFLOW_REGISTER_NODE(cathflow::soak::Poses);
CATHFLOW_REGISTER_NODE(cathflow::soak::Join);
CATHFLOW_REGISTER_NODE(cathflow::soak::Count);
