// The executor: chains, diamonds, fan-out without copies, failures, sets, latest inputs, stop,
// counters — at 1 and 2 TBB threads.
#include "core/graph/executor.hpp"

#include <tbb/global_control.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

#include "core/nodes/basic_nodes.hpp"
#include "test_nodes.hpp"

using namespace cathflow;

namespace {

std::vector<std::int64_t> sorted_values(const Executor& ex, const char* sink) {
  auto* s = dynamic_cast<SinkNode*>(ex.node(sink));
  REQUIRE(s);
  std::vector<std::int64_t> v;
  for (auto& r : s->records()) v.push_back(std::stoll(r.value));
  std::sort(v.begin(), v.end());
  return v;
}

Graph diamond(int n) {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", n}});
  g.add_node("x2", "core.Scale", json{{"factor", 2}});
  g.add_node("x3", "core.Scale", json{{"factor", 3}});
  g.add_node("add", "core.Add");
  g.add_node("sink", "core.Sink");
  g.add_link("src.out", "x2.in");
  g.add_link("src.out", "x3.in");
  g.add_link("x2.out", "add.a");
  g.add_link("x3.out", "add.b");
  g.add_link("add.sum", "sink.in");
  return g;
}

}  // namespace

TEST_CASE("a chain runs to completion and counts messages") {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 5}});
  g.add_node("x", "core.Scale", json{{"factor", 3}});
  g.add_node("sink", "core.Sink");
  g.add_link("src.out", "x.in");
  g.add_link("x.out", "sink.in");
  Executor ex(g);
  auto r = ex.run();
  REQUIRE(r.status == RunStatus::Ok);
  REQUIRE(sorted_values(ex, "sink") == std::vector<std::int64_t>{0, 3, 6, 9, 12});
  const NodeReport* x = r.node("x");
  REQUIRE(x->calls == 5);
  REQUIRE(x->messages_in == 5);
  REQUIRE(x->messages_out == 5);
  REQUIRE(x->state == NodeState::Done);
  REQUIRE(r.node("src")->messages_out == 5);
  REQUIRE(r.node("sink")->messages_in == 5);
  REQUIRE(x->time_ms_total >= x->time_ms_max);
  // Correlation: outputs keep the source's sequence numbers and set.
  auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
  for (auto& rec : recs) {
    REQUIRE(rec.set_size == 5);
    REQUIRE(static_cast<std::int64_t>(rec.seq) * 3 == std::stoll(rec.value));
    REQUIRE(rec.source == "x");
  }
}

TEST_CASE("a diamond joins its branches by sequence number, at 1 and 2 threads") {
  std::vector<std::int64_t> expected;
  for (int i = 0; i < 200; ++i) expected.push_back(5 * i);
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    INFO("threads " << threads);
    Executor ex(diamond(200));
    auto r = ex.run();
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(sorted_values(ex, "sink") == expected);
    REQUIRE(r.node("add")->calls == 200);
    REQUIRE(r.node("add")->state == NodeState::Done);
  }
}

TEST_CASE("RunOptions::threads runs in an arena of that size with the same outputs") {
  std::vector<std::int64_t> one, two;
  {
    RunOptions o;
    o.threads = 1;
    Executor ex(diamond(500), o);
    REQUIRE(ex.run().status == RunStatus::Ok);
    one = sorted_values(ex, "sink");
  }
  {
    RunOptions o;
    o.threads = 2;
    Executor ex(diamond(500), o);
    REQUIRE(ex.run().status == RunStatus::Ok);
    two = sorted_values(ex, "sink");
  }
  REQUIRE(one == two);
  REQUIRE(one.size() == 500);
}

TEST_CASE("RunOptions::threads bounds a batch source's own parallel_for: 1 thread means one") {
  // TBB gives an arena of one reserved slot an extra worker once a task is enqueued (mandatory
  // concurrency); the executor must not let that turn --threads 1 into two threads.
  Graph g;
  g.add_node("src", "test.ParallelSource", json{{"count", 4}});
  g.add_node("sink", "core.Sink");
  g.add_link("src.out", "sink.in");
  for (int threads : {1, 2}) {
    INFO("threads " << threads);
    RunOptions o;
    o.threads = threads;
    Executor ex(g, o);
    REQUIRE(ex.run().status == RunStatus::Ok);
    if (threads == 1)
      CHECK(test::g_source_threads.load() == 1);
    else
      CHECK(test::g_source_threads.load() <= 2);
  }
}

TEST_CASE("fan-out shares the payload: the same pointer reaches every branch") {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 50}});
  g.add_node("p", "core.PassThrough");
  g.add_node("s1", "core.Sink", json{{"keep_payloads", 100}});
  g.add_node("s2", "core.Sink", json{{"keep_payloads", 100}});
  g.add_link("src.out", "p.in");
  g.add_link("p.out", "s1.in");
  g.add_link("p.out", "s2.in");
  Executor ex(g);
  REQUIRE(ex.run().status == RunStatus::Ok);
  auto a = dynamic_cast<SinkNode*>(ex.node("s1"))->records();
  auto b = dynamic_cast<SinkNode*>(ex.node("s2"))->records();
  REQUIRE(a.size() == 50);
  REQUIRE(b.size() == 50);
  std::map<std::uint64_t, const void*> by_seq;
  for (auto& r : a) by_seq[r.seq] = r.payload;
  for (auto& r : b) REQUIRE(by_seq.at(r.seq) == r.payload);
}

TEST_CASE("a node's failure is final: a warning from its other call after it keeps state Error") {
  // Both calls of the parallel node run at once: one throws, the other warns 100 ms later.
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 2}, {"batch", 2}});
  g.add_node("f", "test.FailThenWarn");
  g.add_link("src.out", "f.in");
  RunOptions o;
  o.threads = 2;
  Executor ex(g, o);
  const RunResult r = ex.run();
  REQUIRE(r.status == RunStatus::Error);
  REQUIRE(r.failed_node == "f");
  REQUIRE(r.message == "node 'f' failed: boom at value 0 (overlapping)");
  REQUIRE(r.node("f")->state == NodeState::Error);
  REQUIRE(r.node("f")->message == "boom at value 0 (overlapping)");
}

TEST_CASE("a throwing node ends in error, names itself, and the run stops cleanly") {
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Graph g;
    // A source that would run for hours if the failure did not stop it.
    g.add_node("src", "core.Counter", json{{"count", 1000000000000LL}, {"batch", 64}});
    g.add_node("t", "test.Thrower", json{{"at", 5}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("src.out", "t.in");
    g.add_link("t.out", "sink.in");
    Executor ex(g);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = ex.run();
    const auto dt = std::chrono::steady_clock::now() - t0;
    REQUIRE(r.status == RunStatus::Error);
    REQUIRE(r.failed_node == "t");
    REQUIRE(r.message == "node 't' failed: boom at value 5");
    REQUIRE(r.node("t")->state == NodeState::Error);
    REQUIRE(r.node("t")->message == "boom at value 5");
    // The others stopped early: far fewer than all messages went through.
    REQUIRE(r.node("src")->messages_out < 1000000000000ULL);
    REQUIRE(r.node("sink")->messages_in <= r.node("src")->messages_out);
    REQUIRE(r.node("src")->state != NodeState::Error);
    REQUIRE(dt < std::chrono::seconds(10));
    REQUIRE(r.to_json()["status"] == "error");
  }
}

TEST_CASE("on_error = skip counts each error on the node, drops that message and goes on") {
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Graph g;
    g.add_node("src", "core.Counter", json{{"count", 1000}});
    g.add_node("t", "test.Thrower", json{{"at", -1}, {"every", 100}, {"on_error", "skip"}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("src.out", "t.in");
    g.add_link("t.out", "sink.in");
    Executor ex(g);
    auto r = ex.run();
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(r.node("t")->errors == 10);
    REQUIRE(r.node("t")->state == NodeState::Warning);
    REQUIRE_THAT(r.node("t")->message,
                 Catch::Contains("10 error(s) skipped") && Catch::Contains("boom at value"));
    REQUIRE(r.node("sink")->messages_in == 990);
    REQUIRE(r.to_json()["nodes"]["t"]["errors"] == 10);
  }
}

TEST_CASE("on_error = stop (the default) stops at the first error and counts it") {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 1000}});
  g.add_node("t", "test.Thrower", json{{"at", -1}, {"every", 100}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("src.out", "t.in");
  g.add_link("t.out", "sink.in");
  auto r = run_graph(g);
  REQUIRE(r.status == RunStatus::Error);
  REQUIRE(r.failed_node == "t");
  // Thrower is a parallel node: firings already running may throw too before the stop lands.
  REQUIRE(r.node("t")->errors >= 1);
  REQUIRE(r.node("t")->errors <= 10);
  REQUIRE_THAT(r.message,
               Catch::StartsWith("node 't' failed: boom at value ") && Catch::EndsWith("99"));
}

TEST_CASE("every node type has the on_error param, and a bad value is refused by validation") {
  for (const NodeDecl* d : NodeRegistry::instance().all()) {
    const ParamDecl* p = d->find_param(kOnErrorParam);
    REQUIRE(p != nullptr);
    REQUIRE(p->choices == std::vector<std::string>{"stop", "skip"});
  }
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 3}, {"on_error", "ignore"}});
  const auto problems = g.validate();
  REQUIRE(problems.size() == 1);
  REQUIRE_THAT(problems[0].str(), Catch::Contains("on_error") && Catch::Contains("skip"));
}

TEST_CASE("Context::is_connected tells a linked optional input from an unlinked one") {
  for (bool linked : {false, true}) {
    Graph g;
    g.add_node("src", "core.Counter", json{{"count", 3}});
    g.add_node("p", "test.ConnectedProbe");
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("src.out", "p.in");
    if (linked) g.add_link("src.out", "p.opt");
    g.add_link("p.out", "sink.in");
    Executor ex(g);
    REQUIRE(ex.run().status == RunStatus::Ok);
    const auto v = sorted_values(ex, "sink");
    REQUIRE(v == std::vector<std::int64_t>(3, linked ? 1 : 0));
  }
}

TEST_CASE("a collector receiving a set of 20 out of order fires exactly once with all 20") {
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Graph g;
    g.add_node("src", "test.ShuffledSet", json{{"n", 20}, {"seed", 3 + threads}});
    g.add_node("slow", "core.Sleep", json{{"ms", 1.0}});  // parallel: reorders further
    g.add_node("c", "test.SetCollector");
    g.add_link("src.out", "slow.in");
    g.add_link("slow.out", "c.in");
    Executor ex(g);
    auto r = ex.run();
    REQUIRE(r.status == RunStatus::Ok);
    auto f = dynamic_cast<test::SetCollector*>(ex.node("c"))->firings();
    REQUIRE(f.size() == 1);
    std::vector<std::int64_t> want(20);
    for (int i = 0; i < 20; ++i) want[i] = i;
    REQUIRE(f[0] == want);  // ordered by set index
    REQUIRE(r.node("c")->calls == 1);
    REQUIRE(r.node("c")->messages_in == 20);
  }
}

TEST_CASE("latest inputs hold their value; the node waits until it has had one") {
  Graph g;
  g.add_node("frames", "core.Counter", json{{"count", 30}});
  g.add_node("held", "core.Counter", json{{"count", 1}, {"start", 7}});
  g.add_node("j", "test.LatestJoin");
  g.add_node("sink", "core.Sink");
  g.add_link("frames.out", "j.frame");
  g.add_link("held.out", "j.held");
  g.add_link("j.out", "sink.in");
  Executor ex(g);
  REQUIRE(ex.run().status == RunStatus::Ok);
  auto v = sorted_values(ex, "sink");
  REQUIRE(v.size() == 30);
  for (int i = 0; i < 30; ++i) REQUIRE(v[i] == i * 1000 + 7);
}

TEST_CASE("a link may override an input's policy") {
  // The held value comes through a link marked "latest" into a queue input: with the override
  // the frames do not wait for matching sequence numbers.
  Graph g;
  g.add_node("a", "core.Counter", json{{"count", 10}});
  g.add_node("b", "core.Counter", json{{"count", 1}, {"start", 100}});
  g.add_node("add", "core.Add");
  g.add_node("sink", "core.Sink");
  g.add_link("a.out", "add.a");
  g.add_link("b.out", "add.b").policy = "latest";
  g.add_link("add.sum", "sink.in");
  Executor ex(g);
  REQUIRE(ex.run().status == RunStatus::Ok);
  auto v = sorted_values(ex, "sink");
  REQUIRE(v.size() == 10);
  REQUIRE(v.front() == 100);
  REQUIRE(v.back() == 109);
}

TEST_CASE("unmatched queue messages are reported as a warning on the node") {
  Graph g;
  g.add_node("a", "core.Counter", json{{"count", 5}});
  g.add_node("b", "core.Counter", json{{"count", 3}});
  g.add_node("add", "core.Add");
  g.add_node("sink", "core.Sink");
  g.add_link("a.out", "add.a");
  g.add_link("b.out", "add.b");
  g.add_link("add.sum", "sink.in");
  Executor ex(g);
  auto r = ex.run();
  REQUIRE(r.status == RunStatus::Ok);
  REQUIRE(r.node("add")->calls == 3);
  REQUIRE(r.node("add")->state == NodeState::Warning);
  REQUIRE(r.node("add")->message.find("2 input message(s) never completed") == 0);
}

TEST_CASE("stop() ends a long run promptly with status stopped") {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 1000000}, {"batch", 16}});
  g.add_node("slow", "core.Sleep", json{{"ms", 5.0}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("src.out", "slow.in");
  g.add_link("slow.out", "sink.in");
  Executor ex(g);
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ex.stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  auto r = ex.run();
  stopper.join();
  REQUIRE(r.status == RunStatus::Stopped);
  REQUIRE(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5));
  REQUIRE(r.to_json()["status"] == "stopped");
}

TEST_CASE("an invalid graph is refused before anything runs") {
  Graph g;
  g.add_node("x", "core.Scale");
  REQUIRE_THROWS_AS(Executor(g), GraphInvalid);
  auto r = run_graph(g);
  REQUIRE(r.status == RunStatus::Invalid);
  REQUIRE(r.problems.size() == 1);
  REQUIRE(r.message.find("required input 'in' (Int) is not connected") != std::string::npos);
}

TEST_CASE("progress callbacks come from a helper thread while the run goes on") {
  Graph g;
  g.add_node("src", "core.Counter", json{{"count", 40}, {"batch", 1}});
  g.add_node("slow", "core.Sleep", json{{"ms", 5.0}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("src.out", "slow.in");
  g.add_link("slow.out", "sink.in");
  RunOptions o;
  o.threads = 1;
  std::atomic<int> calls{0};
  o.progress_interval = std::chrono::milliseconds(20);
  o.on_progress = [&](const std::vector<NodeReport>& rs) {
    REQUIRE(rs.size() == 3);
    ++calls;
  };
  Executor ex(g, o);
  REQUIRE(ex.run().status == RunStatus::Ok);
  REQUIRE(calls > 0);
}

TEST_CASE("the report JSON has the documented keys") {
  Executor ex(diamond(3));
  auto j = ex.run().to_json();
  REQUIRE(j["status"] == "ok");
  for (const char* k :
       {"state", "message", "calls", "messages_in", "messages_out", "time_ms_total", "time_ms_max"})
    REQUIRE(j["nodes"]["add"].contains(k));
  REQUIRE(j["nodes"]["add"]["calls"] == 3);
}
