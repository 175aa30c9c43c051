// bench/live_pipeline — the live half of the executor under a procedure-like load.
//
// Three sources — 30 frames/s of 1024 x 1024 16-bit X-ray frames, a 1 kHz ECG (10-sample blocks
// at 100 Hz), 60 Hz tracking poses — through window/level (16 -> 8 bit), an ECG R-wave detector,
// a per-frame join (frame queue + latest R-wave + latest pose, as the cardiac-phase and overlay
// nodes do) and a sink. Runs `seconds` of RealtimeClock time and prints frames processed, drops,
// latency p50/p99 from the frame's timestamp to the last node, CPU time and memory at the start
// and the end (goal: p99 <= 20 ms before rendering, no growth), then the same graph under
// SimulatedClock and how many times faster than real time it ran.
//
// Usage: bench_live_pipeline [seconds=60] [threads=0]
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"

using namespace cathflow;

namespace {

class FrameSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.Frames", "1024x1024 16-bit frames at `fps`.")
        .source()
        .output("out", "XrayFrame", "frames")
        .param(ParamDecl::real("fps", 30, "frame rate").with_unit("Hz"))
        .param(ParamDecl::real("seconds", 60, "length").with_unit("s"));
  }
  void configure(const Params& p) override {
    fps_ = p.get_float("fps");
    n_ = static_cast<std::uint64_t>(p.get_float("seconds") * fps_);
  }
  bool generate(Context& ctx) override {
    auto f = std::make_shared<XrayFrame>();
    f->width = f->height = 1024;
    f->bits = 16;
    f->pixels.resize(1024 * 1024);
    for (std::size_t k = 0; k < f->pixels.size(); ++k)
      f->pixels[k] = static_cast<std::uint16_t>((k * 7 + i_ * 13) & 0xFFF);
    f->frame_number = i_;
    f->timestamp_ns = static_cast<std::int64_t>(static_cast<double>(i_) / fps_ * 1e9);
    ctx.emit("out", std::shared_ptr<const XrayFrame>(f), EmitMeta{f->timestamp_ns, i_, {}});
    return ++i_ < n_;
  }

 private:
  double fps_ = 30;
  std::uint64_t n_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(FrameSource);

class EcgSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.Ecg", "1 kHz ECG in 10-sample blocks, R-waves at 70 bpm.")
        .source()
        .output("out", "EcgSamples", "blocks")
        .param(ParamDecl::real("seconds", 60, "length").with_unit("s"));
  }
  void configure(const Params& p) override {
    blocks_ = static_cast<std::uint64_t>(p.get_float("seconds") * 100);
  }
  bool generate(Context& ctx) override {
    auto e = std::make_shared<EcgSamples>();
    e->sample_rate_hz = 1000;
    e->first_sample = i_ * 10;
    e->t0_ns = static_cast<std::int64_t>(i_) * 10'000'000;
    e->leads = {"II"};
    e->samples.resize(1);
    for (int k = 0; k < 10; ++k) {
      const double t = static_cast<double>(e->first_sample + k) / 1000.0;
      const double ph = std::fmod(t, 60.0 / 70.0);
      e->samples[0].push_back(static_cast<float>(std::exp(-ph * ph / 0.0002)));
    }
    ctx.emit("out", std::shared_ptr<const EcgSamples>(e), EmitMeta{e->t0_ns, i_, {}});
    return ++i_ < blocks_;
  }

 private:
  std::uint64_t blocks_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(EcgSource);

class PoseSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.Poses", "60 Hz C-arm poses.")
        .source()
        .output("out", "Pose", "poses")
        .param(ParamDecl::real("seconds", 60, "length").with_unit("s"));
  }
  void configure(const Params& p) override {
    n_ = static_cast<std::uint64_t>(p.get_float("seconds") * 60);
  }
  bool generate(Context& ctx) override {
    auto pose = std::make_shared<Pose>();
    pose->transform = Transform{Mat4::translation({0.1 * static_cast<double>(i_ % 10), 0, 0}),
                                "xray_table", "carm"};
    pose->timestamp_ns = static_cast<std::int64_t>(static_cast<double>(i_) / 60.0 * 1e9);
    ctx.emit("out", std::shared_ptr<const Pose>(pose), EmitMeta{pose->timestamp_ns, i_, {}});
    return ++i_ < n_;
  }

 private:
  std::uint64_t n_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(PoseSource);

class WindowLevel final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.WindowLevel", "16-bit frame -> 8-bit image through a LUT.")
        .parallel()
        .input("in", "XrayFrame", "frames")
        .output("out", "Image2D", "8-bit images");
  }
  WindowLevel() {
    for (int v = 0; v < 65536; ++v) lut_[v] = static_cast<std::uint8_t>(std::min(255, v / 16));
  }
  void process(Context& ctx) override {
    auto f = ctx.in<XrayFrame>("in");
    auto img = std::make_shared<Image2D>();
    img->width = f->width;
    img->height = f->height;
    img->channels = 1;
    img->pixels.resize(f->pixels.size());
    for (std::size_t k = 0; k < f->pixels.size(); ++k) img->pixels[k] = lut_[f->pixels[k]];
    ctx.emit("out", std::shared_ptr<const Image2D>(img));
  }

 private:
  std::uint8_t lut_[65536];
};
CATHFLOW_REGISTER_NODE(WindowLevel);

class Detector final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.RWave", "Threshold crossing on the ECG with a refractory period.")
        .input("in", "EcgSamples", "ECG")
        .output("out", "RPeak", "R-waves");
  }
  void process(Context& ctx) override {
    auto e = ctx.in<EcgSamples>("in");
    for (std::size_t k = 0; k < e->samples[0].size(); ++k) {
      const std::uint64_t s = e->first_sample + k;
      if (e->samples[0][k] > 0.5f && (!seen_ || s > last_ + 200)) {
        seen_ = true;
        last_ = s;
        auto r = std::make_shared<RPeak>();
        r->sample = s;
        r->time_ns = static_cast<std::int64_t>(s) * 1'000'000;
        r->decision_time_ns = e->t0_ns;
        ctx.emit("out", std::shared_ptr<const RPeak>(r));
      }
    }
  }

 private:
  std::uint64_t last_ = 0;
  bool seen_ = false;
};
CATHFLOW_REGISTER_NODE(Detector);

class Join final : public Node {
 public:
  static NodeDecl declare() {
    InputDecl frame;
    frame.name = "frame";
    frame.type = "Image2D";
    frame.doc = "frames, newest first when behind";
    frame.capacity = 2;
    frame.when_full = FullPolicy::DropOldest;
    InputDecl r;
    r.name = "rpeak";
    r.type = "RPeak";
    r.doc = "last R-wave";
    r.policy = InputPolicy::Latest;
    r.max_age_s = 2.0;
    InputDecl pose;
    pose.name = "pose";
    pose.type = "Pose";
    pose.doc = "last pose";
    pose.policy = InputPolicy::Latest;
    pose.max_age_s = 0.1;
    return NodeDecl("bench.Join", "Per frame: time since the R-wave and the current pose.")
        .input(std::move(frame))
        .input(std::move(r))
        .input(std::move(pose))
        .output("out", "CardiacPhase", "per-frame phase");
  }
  void process(Context& ctx) override {
    auto img = ctx.in<Image2D>("frame");
    auto r = ctx.in<RPeak>("rpeak");
    auto pose = ctx.in<Pose>("pose");
    std::uint64_t sum = 0;  // touch the frame, as a renderer's upload would
    for (std::size_t k = 0; k < img->pixels.size(); k += 64) sum += img->pixels[k];
    auto ph = std::make_shared<CardiacPhase>();
    ph->time_since_r_ms = static_cast<double>(ctx.trigger().timestamp_ns - r->time_ns) / 1e6;
    ph->phase_count = 20;
    ph->phase_index = static_cast<int>(sum % 20);
    ph->stale = ctx.is_stale("rpeak") || ctx.is_stale("pose") || !pose->valid;
    ctx.emit("out", std::shared_ptr<const CardiacPhase>(ph));
  }
};
CATHFLOW_REGISTER_NODE(Join);

class End final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.End", "Receives the per-frame result.").input("in", "CardiacPhase", "x");
  }
  void process(Context&) override {}
};
CATHFLOW_REGISTER_NODE(End);

Graph make_graph(double seconds) {
  Graph g;
  const json len{{"seconds", seconds}};
  g.add_node("frames", "bench.Frames", len);
  g.add_node("ecg", "bench.Ecg", len);
  g.add_node("poses", "bench.Poses", len);
  g.add_node("window", "bench.WindowLevel");
  g.add_node("rwave", "bench.RWave");
  g.add_node("join", "bench.Join");
  g.add_node("end", "bench.End");
  g.add_link("frames.out", "window.in");
  g.add_link("ecg.out", "rwave.in");
  g.add_link("window.out", "join.frame");
  g.add_link("rwave.out", "join.rpeak");
  g.add_link("poses.out", "join.pose");
  g.add_link("join.out", "end.in");
  return g;
}

double rss_mb() {
  std::ifstream f("/proc/self/statm");
  long total = 0, rss = 0;
  f >> total >> rss;
  return static_cast<double>(rss) * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1048576.0;
}
double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 60.0;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 0;

  // Real time.
  RunOptions o;
  o.live = true;
  o.threads = threads;
  Executor ex(make_graph(seconds), o);
  std::atomic<bool> done{false};
  double first_sum = 0, last_sum = 0, peak = 0;
  int first_n = 0, last_n = 0;
  const auto t_start = std::chrono::steady_clock::now();
  std::thread mem([&] {
    while (!done) {
      const double t =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
      const double m = rss_mb();
      peak = std::max(peak, m);
      if (t >= 1.0 && t < std::min(11.0, seconds)) {
        first_sum += m;
        ++first_n;
      }
      if (t >= seconds - 10.0 && t < seconds && t >= 1.0) {
        last_sum += m;
        ++last_n;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  const double cpu0 = cpu_s();
  RunResult r = ex.run();
  const double cpu = cpu_s() - cpu0;
  done = true;
  mem.join();
  if (r.status != RunStatus::Ok) {
    std::fprintf(stderr, "live run failed: %s\n", r.message.c_str());
    return 1;
  }
  const NodeReport* join = r.node("join");
  const NodeReport* window = r.node("window");
  std::printf(
      "live_pipeline: %.0f s at real time, 30 frames/s 1024x1024x16 bit, 1 kHz ECG, 60 Hz poses\n",
      seconds);
  std::printf(
      "  frames produced %llu, processed by join %llu, dropped %llu (drop_oldest, capacity 2)\n",
      static_cast<unsigned long long>(r.node("frames")->messages_out),
      static_cast<unsigned long long>(join->calls),
      static_cast<unsigned long long>(join->inputs.at(0).drops));
  std::printf(
      "  latency frame timestamp -> join done: p50 %.2f ms, p99 %.2f ms, max %.2f ms (goal p99 <= "
      "20 ms)\n",
      join->latency_ms_p50, join->latency_ms_p99, join->latency_ms_max);
  std::printf("  window/level: p50 %.2f ms, p99 %.2f ms\n", window->latency_ms_p50,
              window->latency_ms_p99);
  std::printf("  CPU time %.2f s over %.1f s wall (%.0f %% of one core)\n", cpu, r.wall_ms / 1e3,
              100.0 * cpu / (r.wall_ms / 1e3));
  std::printf(
      "  memory: first 10 s mean %.1f MiB, last 10 s mean %.1f MiB, peak %.1f MiB (goal: no "
      "growth)\n",
      first_n ? first_sum / first_n : 0.0, last_n ? last_sum / last_n : 0.0, peak);

  // Simulated.
  RunOptions s = o;
  s.clock = ClockKind::Simulated;
  Executor sim(make_graph(seconds), s);
  const auto t0 = std::chrono::steady_clock::now();
  RunResult rs = sim.run();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (rs.status != RunStatus::Ok) {
    std::fprintf(stderr, "simulated run failed: %s\n", rs.message.c_str());
    return 1;
  }
  std::printf(
      "  SimulatedClock: the same %.0f s in %.2f s wall = %.1fx faster than real time, %llu frames "
      "joined, %llu dropped\n",
      seconds, wall, seconds / wall, static_cast<unsigned long long>(rs.node("join")->calls),
      static_cast<unsigned long long>(rs.node("join")->inputs.at(0).drops));
  return 0;
}
