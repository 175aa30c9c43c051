// Live execution: prompt stop of blocked sources, drop-oldest keeping memory bounded, realtime
// pacing, simulated determinism across runs and thread counts, stale latest inputs.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <functional>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "support/test_support.hpp"
#include "support/timing.hpp"
#include "test_nodes.hpp"

using namespace cathflow;

namespace {
double rss_mb() {
  std::ifstream f("/proc/self/statm");
  long pages_total = 0, pages_rss = 0;
  f >> pages_total >> pages_rss;
  return static_cast<double>(pages_rss) * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1048576.0;
}
std::vector<std::string> values(Executor& ex, const char* sink) {
  std::vector<std::string> v;
  for (auto& r : dynamic_cast<SinkNode*>(ex.node(sink))->records())
    v.push_back(std::to_string(r.seq) + ":" + std::to_string(r.timestamp_ns) + ":" + r.value);
  return v;
}
}  // namespace

TEST_CASE("a live source blocked waiting for data stops within 200 ms of stop()") {
  for (const char* how : {"interrupt", "context"}) {
    INFO(how);
    Graph g;
    g.add_node("dev", "test.BlockedSource", json{{"wait", how}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("dev.out", "sink.in");
    RunOptions o;
    o.live = true;
    o.threads = 2;
    Executor ex(g, o);
    std::chrono::steady_clock::time_point asked;
    std::thread stopper([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      asked = std::chrono::steady_clock::now();
      ex.stop();
    });
    auto r = ex.run();
    const auto took = std::chrono::steady_clock::now() - asked;
    stopper.join();
    const double ms = std::chrono::duration<double, std::milli>(took).count();
    INFO("stop took " << ms << " ms");
    REQUIRE(took < std::chrono::milliseconds(200));
    REQUIRE(r.status == RunStatus::Stopped);
  }
}

TEST_CASE("drop_oldest keeps memory bounded under a slow consumer, and counts the drops") {
  // 300 payloads of 2 MiB (600 MiB in all) arrive at once at a consumer that needs 2 ms each.
  Graph g;
  g.add_node("frames", "test.Flood", json{{"count", 300}, {"bytes", 2 << 20}});
  // Sanitizers slow the producer down (2 MiB allocations) more than the sleeping consumer: slower
  // still there, so that the consumer still falls behind and messages are dropped.
  g.add_node("slow", "test.SlowSerial", json{{"ms", test::kSanitizerBuild ? 20.0 : 2.0}});
  auto& l = g.add_link("frames.out", "slow.in");
  l.policy = "drop_oldest";
  l.capacity = 2;
  RunOptions o;
  o.live = true;
  o.threads = 2;
  Executor ex(g, o);
  const double before = rss_mb();
  double peak = before;
  std::atomic<bool> done{false};
  std::thread sampler([&] {
    while (!done) {
      peak = std::max(peak, rss_mb());
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  auto r = ex.run();
  done = true;
  sampler.join();
  REQUIRE(r.status == RunStatus::Ok);
  const NodeReport* slow = r.node("slow");
  const std::uint64_t drops = slow->inputs.at(0).drops;
  INFO("rss before " << before << " MiB, peak " << peak << " MiB, drops " << drops << ", processed "
                     << slow->calls);
  REQUIRE(drops > 0);
  REQUIRE(slow->calls + drops == 300);  // every message is either processed or counted dropped
  CATHFLOW_REQUIRE_TIMING(peak - before < 64.0);  // a few payloads in flight, not 600 MiB
}

TEST_CASE("the realtime clock paces sources by their timestamps") {
  Graph g;
  g.add_node("tick", "test.Ticker", json{{"count", 1000}, {"period_ms", 10.0}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("tick.out", "sink.in");
  RunOptions o;
  o.live = true;
  o.duration_s = 0.3;
  Executor ex(g, o);
  const auto t0 = std::chrono::steady_clock::now();
  auto r = ex.run();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  REQUIRE(r.status == RunStatus::Ok);
  const auto n = r.node("sink")->messages_in;
  INFO("messages " << n << " in " << secs << " s");
  REQUIRE(n >= 25);
  REQUIRE(secs >= 0.28);
  // How promptly the 0.3 s duration ends the run (a sanitizer build's waits overshoot by 0.5 s).
  CATHFLOW_REQUIRE_TIMING(n <= 32);
  CATHFLOW_REQUIRE_TIMING(secs < 1.0);
  // Sanity only (the machine may be loaded): bench/live_pipeline measures latency properly.
  CATHFLOW_REQUIRE_TIMING(r.node("tick")->latency_ms_p99 < 250.0);
}

TEST_CASE("simulated runs are deterministic across runs and thread counts") {
  auto make = [] {
    Graph g;
    g.add_node("frames", "test.Ticker", json{{"count", 300}, {"period_ms", 33.5}});
    g.add_node("ecg", "test.Ticker", json{{"count", 1000}, {"period_ms", 10.0}, {"start_ms", 1.0}});
    g.add_node("join", "test.LatestJoin");
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("frames.out", "join.frame");
    g.add_link("ecg.out", "join.held");
    g.add_link("join.out", "sink.in");
    return g;
  };
  std::vector<std::vector<std::string>> outs;
  for (int threads : {1, 2, 2, 1}) {
    RunOptions o;
    o.live = true;
    o.clock = ClockKind::Simulated;
    o.threads = threads;
    Executor ex(make(), o);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = ex.run();
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5));  // not real time
    outs.push_back(values(ex, "sink"));
  }
  // Frame 0 (t = 0) waits until the latest input has had a value (the ECG sample at 1 ms).
  REQUIRE(outs[0].size() == 300);
  REQUIRE(outs[0][0] == "0:0:0");
  for (std::size_t i = 1; i < outs.size(); ++i) REQUIRE(outs[i] == outs[0]);
  // The held value is the newest ECG sample at each frame's time: frame 3 at 100.5 ms -> sample 9
  // (91 ms).
  REQUIRE(outs[0][3] == "3:100500000:3009");
}

TEST_CASE("a latest input older than its max age is marked stale") {
  Graph g;
  g.add_node("frames", "test.Ticker", json{{"count", 20}, {"period_ms", 10.0}});
  g.add_node("ecg", "test.Ticker", json{{"count", 3}, {"period_ms", 10.0}});
  g.add_node("probe", "test.StaleProbe");
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("frames.out", "probe.frame");
  g.add_link("ecg.out", "probe.held");
  g.add_link("probe.out", "sink.in");
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  Executor ex(g, o);
  REQUIRE(ex.run().status == RunStatus::Ok);
  auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
  REQUIRE(recs.size() == 20);
  // No ECG yet at frame 0 (same timestamp, the frame source comes first): stale. The ECG stops
  // at 20 ms; with a 50 ms max age, frames from 80 ms on see it stale again.
  std::map<std::uint64_t, std::string> by_seq;
  for (auto& r : recs) by_seq[r.seq] = r.value;
  REQUIRE(by_seq[0] == "1");
  REQUIRE(by_seq[1] == "0");
  REQUIRE(by_seq[7] == "0");
  REQUIRE(by_seq[8] == "1");
  REQUIRE(by_seq[19] == "1");
}

TEST_CASE("simulated runs release a set emitted at one instant at once, processed in parallel") {
  Graph g;
  g.add_node("set", "test.ShuffledSet", json{{"n", 8}});
  g.add_node("probe", "test.ConcurrencyProbe", json{{"ms", 40}});
  g.add_node("collect", "test.SetCollector");
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("set.out", "probe.in");
  g.add_link("probe.out", "collect.in");
  g.add_link("collect.sum", "sink.in");
  cathflow::test::g_probe_max = 0;
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = 2;
  Executor ex(g, o);
  auto r = ex.run();
  REQUIRE(r.status == RunStatus::Ok);
  REQUIRE(values(ex, "sink") == std::vector<std::string>{"0:0:28"});  // seq 0, t 0: 0 + ... + 7
  // Without the burst rule each member waited for the graph to drain: never two at once.
  REQUIRE(cathflow::test::g_probe_max.load() >= 2);
}
