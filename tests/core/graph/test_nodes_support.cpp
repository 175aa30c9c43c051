// Node types used only by the core tests: a thrower, a set collector, a shuffled set source, a
// queue+latest join, and a node with enum and vec3 params.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>

#include "core/sys/parallel.hpp"
#include "test_nodes.hpp"

namespace cathflow::test {

NodeDecl SetCollector::declare() {
  return NodeDecl("test.SetCollector", "Collects a set of Int; emits the sum.")
      .collect_input("in", "Int", "the set")
      .output("sum", "Int", "sum of the set");
}

void SetCollector::process(Context& ctx) {
  std::vector<std::int64_t> v;
  std::int64_t sum = 0;
  for (const Message& m : ctx.input_set("in")) {
    v.push_back(*m.as<std::int64_t>());
    sum += v.back();
  }
  {
    std::lock_guard l(m_);
    firings_.push_back(v);
  }
  ctx.emit("sum", std::make_shared<const std::int64_t>(sum));
}
CATHFLOW_REGISTER_NODE(SetCollector);

namespace {

class Thrower final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Thrower", "Forwards Int; throws when it sees `at`.")
        .input("in", "Int", "numbers")
        .output("out", "Int", "numbers")
        .param(ParamDecl::integer("at", 5, "value that throws"))
        .param(ParamDecl::integer("every", 0, "also throw on every Nth value (0 = never)")
                   .range(0, 1e9))
        .parallel();
  }
  void configure(const Params& p) override {
    at_ = p.get_int("at");
    every_ = p.get_int("every");
  }
  void process(Context& ctx) override {
    const auto v = *ctx.in<std::int64_t>("in");
    if (v == at_ || (every_ > 0 && v % every_ == every_ - 1))
      throw std::runtime_error("boom at value " + std::to_string(v));
    ctx.emit("out", ctx.input(0));
  }

 private:
  std::int64_t at_ = 5, every_ = 0;
};
CATHFLOW_REGISTER_NODE(Thrower);

// Two overlapping calls: value 0 throws once value 1's call has started; value 1's call warns
// after the failure. (The node's final state must stay Error, with the error's message.)
class FailThenWarn final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.FailThenWarn", "Value 0 throws; value 1 warns after that failure.")
        .input("in", "Int", "numbers")
        .param(ParamDecl::integer("unused", 0, "no parameter is needed").range(0, 1))
        .parallel();
  }
  void configure(const Params&) override {
    second_started = false;
    thrown = false;
  }
  void process(Context& ctx) override {
    const auto v = *ctx.in<std::int64_t>("in");
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    if (v == 0) {
      while (!second_started && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      const bool overlapped = second_started;
      thrown = true;
      throw std::runtime_error(std::string("boom at value 0 ") +
                               (overlapped ? "(overlapping)" : "(alone)"));
    }
    if (v == 1) {
      second_started = true;
      while (!thrown && std::chrono::steady_clock::now() < until)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the failure is recorded
      ctx.warn("a warning after the failure");
    }
  }
  static inline std::atomic<bool> second_started{false}, thrown{false};
};
CATHFLOW_REGISTER_NODE(FailThenWarn);

// Emits 1 when its optional input has a link in the graph, else 0 (Context::is_connected).
class ConnectedProbe final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.ConnectedProbe", "Reports whether its optional input is linked.")
        .input("in", "Int", "trigger")
        .optional_input("opt", "Int", "maybe linked")
        .output("out", "Int", "1 when `opt` is linked, else 0");
  }
  void process(Context& ctx) override {
    ctx.emit("out", std::make_shared<const std::int64_t>(ctx.is_connected("opt") ? 1 : 0));
  }
};
CATHFLOW_REGISTER_NODE(ConnectedProbe);

class ShuffledSet final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.ShuffledSet", "Emits values 0..n-1 as one set, in shuffled order.")
        .source()
        .output("out", "Int", "values")
        .param(ParamDecl::integer("n", 20, "set size").range(1, 100000))
        .param(ParamDecl::integer("seed", 7, "shuffle seed"));
  }
  void configure(const Params& p) override {
    n_ = static_cast<int>(p.get_int("n"));
    seed_ = static_cast<unsigned>(p.get_int("seed"));
  }
  bool generate(Context& ctx) override {
    std::vector<int> order(n_);
    for (int i = 0; i < n_; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(seed_));
    for (int i : order) {
      EmitMeta meta{ctx.now_ns(), static_cast<std::uint64_t>(i), SetInfo{42, i, n_}};
      ctx.emit("out", std::make_shared<const std::int64_t>(i), meta);
    }
    return false;
  }

 private:
  int n_ = 20;
  unsigned seed_ = 7;
};
CATHFLOW_REGISTER_NODE(ShuffledSet);

}  // namespace
std::atomic<int> g_probe_max{0};
namespace {
// Parallel; records how many of its firings ran at the same time (each takes `ms`).
std::atomic<int> g_probe_now{0};
class ConcurrencyProbe final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.ConcurrencyProbe", "Forwards Int after `ms`; counts overlap.")
        .input("in", "Int", "numbers")
        .output("out", "Int", "numbers")
        .param(ParamDecl::integer("ms", 30, "time per message").range(0, 10000))
        .parallel();
  }
  void configure(const Params& p) override { ms_ = p.get_int("ms"); }
  void process(Context& ctx) override {
    const int now = ++g_probe_now;
    int prev = g_probe_max.load();
    while (now > prev && !g_probe_max.compare_exchange_weak(prev, now)) {
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(ms_));
    --g_probe_now;
    ctx.emit("out", ctx.input(0));
  }

 private:
  std::int64_t ms_ = 30;
};
CATHFLOW_REGISTER_NODE(ConcurrencyProbe);

}  // namespace
std::atomic<int> g_source_threads{0};
namespace {
// A source whose generate() runs a tbb::parallel_for (as io.Phantom renders phases): records how
// many distinct threads ran its bodies, so a test can check RunOptions::threads bounds it.
class ParallelSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.ParallelSource", "Emits `count` Ints, each after a parallel_for.")
        .output("out", "Int", "numbers")
        .param(ParamDecl::integer("count", 4, "messages").range(1, 1000))
        .source();
  }
  void configure(const Params& p) override {
    count_ = p.get_int("count");
    next_ = 0;
    g_source_threads = 0;
  }
  bool generate(Context& ctx) override {
    std::mutex m;
    cathflow::sys::parallel_for(0, 32, [&](int) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      std::lock_guard l(m);
      ids_.insert(std::this_thread::get_id());
    });
    g_source_threads = static_cast<int>(ids_.size());
    ctx.emit("out", std::make_shared<const std::int64_t>(next_));
    return ++next_ < count_;
  }

 private:
  std::int64_t count_ = 4, next_ = 0;
  std::set<std::thread::id> ids_;
};
CATHFLOW_REGISTER_NODE(ParallelSource);

class LatestJoin final : public Node {
 public:
  static NodeDecl declare() {
    InputDecl mesh;
    mesh.name = "held";
    mesh.type = "Int";
    mesh.doc = "sample-and-hold value";
    mesh.policy = InputPolicy::Latest;
    return NodeDecl("test.LatestJoin", "Emits frame * 1000 + the held value.")
        .input("frame", "Int", "per-frame values")
        .input(std::move(mesh))
        .output("out", "Int", "combined");
  }
  void process(Context& ctx) override {
    ctx.emit("out", std::make_shared<const std::int64_t>(*ctx.in<std::int64_t>("frame") * 1000 +
                                                         *ctx.in<std::int64_t>("held")));
  }
};
CATHFLOW_REGISTER_NODE(LatestJoin);

class Modes final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Modes", "Has enum, vec3 and ranged float params; does nothing.")
        .source()
        .param(ParamDecl::choice("mode", "fixed", {"fixed", "otsu"}, "mode"))
        .param(ParamDecl::vec3("seed_point", {0, 0, 0}, "a point").with_unit("mm"))
        .param(ParamDecl::real("level", 0.5, "level").range(0, 1));
  }
};
CATHFLOW_REGISTER_NODE(Modes);

}  // namespace
}  // namespace cathflow::test

// ---- live-execution test nodes -------------------------------------------------------------
namespace cathflow::test {
namespace {

class Ticker final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Ticker", "Emits i at timestamp start + i * period, count times.")
        .source()
        .output("out", "Int", "ticks")
        .param(ParamDecl::integer("count", 10, "ticks").range(0, 1e9))
        .param(ParamDecl::real("period_ms", 10, "spacing").with_unit("ms"))
        .param(ParamDecl::real("start_ms", 0, "first timestamp").with_unit("ms"));
  }
  void configure(const Params& p) override {
    count_ = p.get_int("count");
    period_ = p.get_float("period_ms");
    start_ = p.get_float("start_ms");
  }
  bool generate(Context& ctx) override {
    if (i_ >= count_) return false;
    EmitMeta meta{static_cast<std::int64_t>((start_ + period_ * static_cast<double>(i_)) * 1e6),
                  static_cast<std::uint64_t>(i_),
                  {}};
    ctx.emit("out", std::make_shared<const std::int64_t>(i_), meta);
    ++i_;
    return i_ < count_;
  }

 private:
  std::int64_t count_ = 10, i_ = 0;
  double period_ = 10, start_ = 0;
};
CATHFLOW_REGISTER_NODE(Ticker);

/// Emits big frames (a vector of bytes carried as a String payload) at timestamp 0: all due at
/// once, to flood a slow consumer.
class Flood final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Flood", "Emits `count` payloads of `bytes` bytes, all due at once.")
        .source()
        .output("out", "String", "big payloads")
        .param(ParamDecl::integer("count", 100, "payloads").range(0, 1e9))
        .param(ParamDecl::integer("bytes", 1 << 20, "bytes per payload").range(0, 1e9));
  }
  void configure(const Params& p) override {
    count_ = p.get_int("count");
    bytes_ = static_cast<std::size_t>(p.get_int("bytes"));
  }
  bool generate(Context& ctx) override {
    if (i_ >= count_) return false;
    EmitMeta meta{0, static_cast<std::uint64_t>(i_), {}};
    ctx.emit("out", std::make_shared<const std::string>(bytes_, static_cast<char>('a' + i_ % 26)),
             meta);
    ++i_;
    return i_ < count_;
  }

 private:
  std::int64_t count_ = 0, i_ = 0;
  std::size_t bytes_ = 0;
};
CATHFLOW_REGISTER_NODE(Flood);

/// A serial consumer that takes `ms` per message.
class SlowSerial final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.SlowSerial", "Takes `ms` per message, one at a time.")
        .input("in", "Any", "messages")
        .param(ParamDecl::real("ms", 5, "time per message").with_unit("ms"));
  }
  void configure(const Params& p) override { ms_ = p.get_float("ms"); }
  void process(Context& ctx) override {
    std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(ms_));
    ++seen_;
  }
  std::atomic<int> seen_{0};

 private:
  double ms_ = 5;
};
CATHFLOW_REGISTER_NODE(SlowSerial);

/// A source that blocks "waiting for device data" that never arrives: either on its own
/// condition variable (woken by interrupt()) or through Context::wait_for_ns.
class BlockedSource final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.BlockedSource", "Blocks waiting for data that never comes.")
        .source()
        .output("out", "Int", "never")
        .param(ParamDecl::choice("wait", "interrupt", {"interrupt", "context"}, "how it waits"));
  }
  void configure(const Params& p) override { use_ctx_ = p.get_enum("wait") == "context"; }
  bool generate(Context& ctx) override {
    if (use_ctx_) return ctx.wait_for_ns(3600LL * 1000000000LL);  // an hour
    std::unique_lock lock(m_);
    cv_.wait(lock, [&] { return interrupted_; });
    return false;
  }
  void interrupt() override {
    std::lock_guard lock(m_);
    interrupted_ = true;
    cv_.notify_all();
  }

 private:
  bool use_ctx_ = false;
  std::mutex m_;
  std::condition_variable cv_;
  bool interrupted_ = false;
};
CATHFLOW_REGISTER_NODE(BlockedSource);

/// Emits 1 when its held input is stale, else 0, for each frame.
class StaleProbe final : public Node {
 public:
  static NodeDecl declare() {
    InputDecl held;
    held.name = "held";
    held.type = "Int";
    held.doc = "sample-and-hold value that goes stale after 50 ms";
    held.policy = InputPolicy::Latest;
    held.max_age_s = 0.05;
    held.optional = true;
    return NodeDecl("test.StaleProbe", "Emits 1 when `held` is stale, else 0.")
        .input("frame", "Int", "frames")
        .input(std::move(held))
        .output("out", "Int", "staleness per frame");
  }
  void process(Context& ctx) override {
    ctx.emit("out", std::make_shared<const std::int64_t>(ctx.is_stale("held") ? 1 : 0));
  }
};
CATHFLOW_REGISTER_NODE(StaleProbe);

}  // namespace
}  // namespace cathflow::test
