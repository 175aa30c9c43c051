// bench/soak — a simulated one-hour procedure (30 frames/s, 1 kHz ECG, 60 Hz tracking) replayed as
// fast as possible on the simulated clock: prints, every simulated minute, resident memory, open
// file descriptors and the frame latency (emission -> join, wall clock) of that minute, then
// whether memory, descriptors and latency stayed flat and whether every frame is accounted for
// (joined + dropped by the bounded queue = emitted). No peer: the figures are the result.
//
// Usage: bench_soak [minutes=60] [frame_size=256] [threads=0]
// Exit status 1 when memory grows by more than 16 MB (after the first 2 minutes), descriptors
// change, the p99 latency of the last 5 minutes exceeds 3x that of minutes 3-7 (plus 5 ms), or
// frames are unaccounted for.
#include <cstdio>
#include <cstdlib>

#include "bench/soak/soak_graph.hpp"

using namespace cathflow;

int main(int argc, char** argv) {
  const double minutes = argc > 1 ? std::atof(argv[1]) : 60;
  const int size = argc > 2 ? std::atoi(argv[2]) : 256;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 0;
  std::printf(
      "soak: %.0f simulated minutes, %dx%d 16-bit frames at 30/s, 1 kHz ECG, 60 Hz poses, "
      "simulated clock, threads=%d (the machine may be shared: wall times vary)\n",
      minutes, size, size, threads);
  const soak::SoakResult r = soak::run(minutes * 60, size, threads);
  std::printf("%6s %9s %5s %9s %8s %8s %10s %10s %10s %8s\n", "minute", "rss_MB", "fds", "frames",
              "rpeaks", "poses", "p50_ms", "p99_ms", "max_ms", "wall_s");
  for (const auto& m : r.minutes)
    std::printf("%6d %9.1f %5d %9llu %8llu %8llu %10.2f %10.2f %10.2f %8.1f\n", m.minute, m.rss_mb,
                m.open_fds, static_cast<unsigned long long>(m.frames),
                static_cast<unsigned long long>(m.rpeaks), static_cast<unsigned long long>(m.poses),
                m.lat_p50_ms, m.lat_p99_ms, m.lat_max_ms, m.wall_s);
  const std::uint64_t joined = r.minutes.empty() ? 0 : r.minutes.back().frames;
  std::printf("run: status %s in %.1f s wall = %.0fx faster than real time\n",
              std::string(to_string(r.run.status)).c_str(), r.wall_s, minutes * 60 / r.wall_s);
  std::printf("frames: %llu emitted, %llu joined, %llu dropped (bounded queue, run report) -> %s\n",
              static_cast<unsigned long long>(r.frames_emitted),
              static_cast<unsigned long long>(joined),
              static_cast<unsigned long long>(r.frame_drops),
              joined + r.frame_drops == r.frames_emitted ? "all accounted for" : "UNACCOUNTED");
  std::printf("poses: %llu emitted\n", static_cast<unsigned long long>(r.poses_emitted));
  bool ok = r.run.status == RunStatus::Ok && joined + r.frame_drops == r.frames_emitted;
  if (r.minutes.size() >= 8) {
    const auto& a = r.minutes[2];
    const auto& b = r.minutes.back();
    double p99_early = 0, p99_late = 0;
    for (std::size_t i = 2; i < 7; ++i) p99_early = std::max(p99_early, r.minutes[i].lat_p99_ms);
    for (std::size_t i = r.minutes.size() - 5; i < r.minutes.size(); ++i)
      p99_late = std::max(p99_late, r.minutes[i].lat_p99_ms);
    const bool mem_flat = b.rss_mb - a.rss_mb <= 16;
    const bool fds_flat = a.open_fds == b.open_fds;
    const bool lat_flat = p99_late <= 3 * p99_early + 5;
    std::printf(
        "flat: rss %.1f -> %.1f MB (%s), fds %d -> %d (%s), p99 early %.2f ms, late %.2f "
        "ms (%s)\n",
        a.rss_mb, b.rss_mb, mem_flat ? "flat" : "GROWS", a.open_fds, b.open_fds,
        fds_flat ? "flat" : "CHANGES", p99_early, p99_late, lat_flat ? "flat" : "GROWS");
    ok = ok && mem_flat && fds_flat && lat_flat;
  }
  return ok ? 0 : 1;
}
