// bench/graph_overhead — what the graph machinery costs per message per hop.
//
// A 10-node chain (a source, 8 pass-through nodes, a counting sink: 9 hops) pushing 100,000
// messages through cathflow's executor, against a hand-wired tbb::flow chain of the same shape in
// the same run: function_nodes with the same concurrency passing an envelope of the same size
// (shared payload pointer, timestamp, sequence, source id). Prints ns per message per hop for
// both and the ratio (goal: <= 1.2, and < 2 us per hop on a 2-core machine).
//
// Usage: bench_graph_overhead [messages=100000] [repeats=7] [threads=0 (all)]
#include <tbb/flow_graph.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "core/graph/executor.hpp"

using namespace cathflow;

namespace {

std::atomic<std::uint64_t> g_count{0};

class CountSink final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("bench.Count", "Counts the messages it receives (benchmark only).")
        .parallel()
        .input("in", "Any", "anything");
  }
  void process(Context&) override { g_count.fetch_add(1, std::memory_order_relaxed); }
};
CATHFLOW_REGISTER_NODE(CountSink);

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

constexpr int kPassThrough = 8;  // + source + sink = 10 nodes, 9 hops
constexpr int kHops = kPassThrough + 1;

double run_cathflow(std::uint64_t n, int threads) {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", n}});
  std::string prev = "src.out";
  for (int i = 0; i < kPassThrough; ++i) {
    std::string id = "p";  // (built in two steps: GCC 12 warns falsely on "p" + to_string)
    id += std::to_string(i);
    g.add_node(id, "core.PassThrough");
    g.add_link(prev, id + ".in");
    prev = id + ".out";
  }
  g.add_node("sink", "bench.Count");
  g.add_link(prev, "sink.in");
  RunOptions o;
  o.threads = threads;
  Executor ex(g, o);
  g_count = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto r = ex.run();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (r.status != RunStatus::Ok || g_count != n) {
    std::fprintf(stderr, "cathflow run failed: %s (%llu of %llu)\n", r.message.c_str(),
                 static_cast<unsigned long long>(g_count.load()),
                 static_cast<unsigned long long>(n));
    std::exit(1);
  }
  return s;
}

// The peer: the same envelope through hand-wired function_nodes.
struct Envelope {
  std::shared_ptr<const void> payload;
  const void* type = nullptr;
  std::int64_t timestamp_ns = 0;
  std::uint64_t seq = 0;
  const char* source = nullptr;
  std::int64_t set[2] = {0, 0};
};

double run_tbb(std::uint64_t n, int threads) {
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  double s = 0;
  arena.execute([&] {
    tbb::flow::graph g;
    using F = tbb::flow::function_node<Envelope, Envelope>;
    std::vector<std::unique_ptr<F>> chain;
    for (int i = 0; i < kPassThrough; ++i)
      chain.push_back(
          std::make_unique<F>(g, tbb::flow::unlimited, [](const Envelope& e) { return e; }));
    std::atomic<std::uint64_t> count{0};
    tbb::flow::function_node<Envelope, tbb::flow::continue_msg> sink(
        g, tbb::flow::unlimited, [&](const Envelope&) {
          count.fetch_add(1, std::memory_order_relaxed);
          return tbb::flow::continue_msg();
        });
    for (int i = 0; i + 1 < kPassThrough; ++i) tbb::flow::make_edge(*chain[i], *chain[i + 1]);
    tbb::flow::make_edge(*chain.back(), sink);
    const auto t0 = std::chrono::steady_clock::now();
    for (std::uint64_t i = 0; i < n; ++i) {
      Envelope e;
      e.payload = std::make_shared<const std::int64_t>(static_cast<std::int64_t>(i));
      e.seq = i;
      e.timestamp_ns = static_cast<std::int64_t>(i);
      e.source = "src";
      chain.front()->try_put(e);
    }
    g.wait_for_all();
    s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (count != n) {
      std::fprintf(stderr, "tbb chain lost messages\n");
      std::exit(1);
    }
  });
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const std::uint64_t n = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 100000;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 7;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 0;
  std::vector<double> ours, peer;
  run_cathflow(n / 10, threads);  // warm-up
  run_tbb(n / 10, threads);
  for (int r = 0; r < repeats; ++r) {
    ours.push_back(run_cathflow(n, threads));
    peer.push_back(run_tbb(n, threads));
  }
  const double per = 1e9 / (static_cast<double>(n) * kHops);
  const double a = median(ours) * per, b = median(peer) * per;
  std::printf(
      "graph_overhead: %llu messages through a 10-node chain (%d hops), %d repeats, threads=%s\n",
      static_cast<unsigned long long>(n), kHops, repeats,
      threads > 0 ? std::to_string(threads).c_str() : "all");
  std::printf("  %-28s %10.1f ns/message/hop  (median of %d)\n", "cathflow executor", a, repeats);
  std::printf("  %-28s %10.1f ns/message/hop  (median of %d)\n", "hand-wired tbb::flow chain", b,
              repeats);
  std::printf("  ratio cathflow / tbb::flow: %.2f (goal <= 1.2); cathflow per hop %s 2 us\n", a / b,
              a < 2000 ? "<" : ">=");
  return 0;
}
