// The executor: maps a validated graph onto a tbb::flow::graph.
//
// [SECTION] Firing   — what a flow node receives: one message, or a gathered bundle
// [SECTION] NodeRt   — per graph node: the node object, its flow node, input gate and counters
// [SECTION] Gate     — input policies: queue inputs matched by sequence, latest sample-and-hold,
//                      collect inputs complete a set before firing
// [SECTION] Context  — the node's view of one firing; emit() keeps the trigger's correlation
// [SECTION] Run      — sources, draining, finish(), failures and stop
//
// Why a gate of our own in front of each multi-input node instead of tbb::flow::join_node: the
// number and policies of inputs are known only at run time, and join_node's key matching needs
// them at compile time. A node with exactly one queue input gets messages straight into its
// function_node, which is the common, fast path.
#include "core/graph/executor.hpp"

#include <tbb/flow_graph.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>

#include "core/sys/tsan.hpp"

namespace cathflow {

std::string_view to_string(NodeState s) {
  switch (s) {
    case NodeState::Idle:
      return "idle";
    case NodeState::Running:
      return "running";
    case NodeState::Done:
      return "done";
    case NodeState::Warning:
      return "warning";
    case NodeState::Error:
      return "error";
  }
  return "?";
}

std::string_view to_string(RunStatus s) {
  switch (s) {
    case RunStatus::Ok:
      return "ok";
    case RunStatus::Error:
      return "error";
    case RunStatus::Stopped:
      return "stopped";
    case RunStatus::Invalid:
      return "invalid";
  }
  return "?";
}

const NodeReport* RunResult::node(std::string_view id) const {
  for (const auto& n : nodes)
    if (n.id == id) return &n;
  return nullptr;
}

json RunResult::to_json() const {
  json j = json::object();
  j["status"] = std::string(to_string(status));
  j["message"] = message;
  j["failed_node"] = failed_node;
  j["wall_ms"] = wall_ms;
  if (!problems.empty()) {
    json p = json::array();
    for (const auto& pr : problems) p.push_back(pr.str());
    j["problems"] = std::move(p);
  }
  json ns = json::object();
  for (const auto& n : nodes) {
    ns[n.id] = json{
        {"type", n.type},
        {"state", std::string(to_string(n.state))},
        {"message", n.message},
        {"calls", n.calls},
        {"messages_in", n.messages_in},
        {"messages_out", n.messages_out},
        {"time_ms_total", n.time_ms_total},
        {"time_ms_max", n.time_ms_max},
        {"errors", n.errors},
        {"rate_hz", n.rate_hz},
        {"latency_ms",
         json{{"p50", n.latency_ms_p50}, {"p99", n.latency_ms_p99}, {"max", n.latency_ms_max}}}};
    json ins = json::object();
    for (const auto& i : n.inputs)
      ins[i.name] = json{{"depth", i.depth}, {"drops", i.drops}, {"stale", i.stale}};
    ns[n.id]["inputs"] = std::move(ins);
  }
  j["nodes"] = std::move(ns);
  return j;
}

namespace {
std::string summarize(const std::vector<Problem>& ps) {
  std::string r;
  for (const auto& p : ps) r += (r.empty() ? "" : "\n") + p.str();
  return r;
}
}  // namespace

GraphInvalid::GraphInvalid(std::vector<Problem> problems)
    : std::runtime_error(summarize(problems)), problems_(std::move(problems)) {}

// [SECTION] Firing ------------------------------------------------------------------------------

namespace {

struct Bundle {
  std::vector<Message> inputs;             // one per declared input (empty when absent)
  std::vector<std::vector<Message>> sets;  // per input: the set, for collect inputs
  std::vector<char> stale;                 // per input
};

// ThreadSanitizer builds only: Debian's libtbb is not instrumented, so TSan cannot see the
// happens-before edges inside it (task spawn -> steal, enqueue -> run, wait_for_all() -> return,
// arena.execute() delegation). The hand-off points are annotated instead: an object handed to TBB
// is released at its own address once constructed (copy or move), and acquired there by the
// thread that runs it, before any of its fields is read; every firing's end releases
// tsan_flow_done, acquired after each wait_for_all(). Nothing of this is compiled into other
// builds.
using sys::tsan_acquire;
using sys::tsan_release;
char tsan_flow_done;  // the sync object of "a firing ended" -> "wait_for_all() returned"
inline void tsan_flow_release() {
  tsan_release(&tsan_flow_done);
}
inline void tsan_flow_acquire() {
  tsan_acquire(&tsan_flow_done);
}

// TBB's task storage is fresh memory to TSan: core/sys/tsan_tbb_memory.cpp.
struct Firing {
  Message single;                  // nodes with one plain queue input
  std::shared_ptr<Bundle> bundle;  // everything else
#if defined(CATHFLOW_TSAN)
  // A firing is copied into a TBB task (or a function_node's queue) by the thread that puts it
  // and read by the worker that runs it: released here, acquired by the flow node's body.
  Firing() = default;
  Firing(Message s, std::shared_ptr<Bundle> b) : single(std::move(s)), bundle(std::move(b)) {
    tsan_release(this);
  }
  Firing(const Firing& o) : single(o.single), bundle(o.bundle) {
    tsan_release(this);
  }
  Firing(Firing&& o) noexcept : single(std::move(o.single)), bundle(std::move(o.bundle)) {
    tsan_release(this);
  }
  Firing& operator=(const Firing& o) {
    single = o.single;
    bundle = o.bundle;
    tsan_release(this);
    return *this;
  }
  Firing& operator=(Firing&& o) noexcept {
    single = std::move(o.single);
    bundle = std::move(o.bundle);
    tsan_release(this);
    return *this;
  }
  // The task holding it is destroyed after the function_node's own bookkeeping (concurrency
  // count, queue), so this orders that bookkeeping before wait_for_all()'s return too.
  ~Firing() {
    tsan_flow_release();
  }
#endif
};

// A functor handed to tbb::task_arena::enqueue()/execute(), annotated like Firing: released at
// its address when copied into TBB's task, acquired when run. Plain pass-through otherwise.
template <class F>
struct Handoff {
  F f;
  explicit Handoff(F fn) : f(std::move(fn)) { tsan_release(this); }
  Handoff(const Handoff& o) : f(o.f) { tsan_release(this); }
  Handoff(Handoff&& o) noexcept : f(std::move(o.f)) { tsan_release(this); }
  Handoff& operator=(const Handoff&) = delete;
  Handoff& operator=(Handoff&&) = delete;
  ~Handoff() = default;
  auto operator()() const {
    tsan_acquire(this);
    return f();
  }
};
template <class F>
Handoff<std::decay_t<F>> handoff(F&& f) {
  return Handoff<std::decay_t<F>>(std::forward<F>(f));
}

// arena.execute(f) may run f on a worker while the caller waits inside libtbb: the caller's state
// is released before, and f's effects are acquired after its return.
// (The sync object is a global, not a capture: the worker must acquire before it reads any.)
char tsan_execute_sync;
template <class F>
void arena_execute(tbb::task_arena& arena, F&& f) {
  const auto body = [&] {
    tsan_acquire(&tsan_execute_sync);
    f();
    tsan_release(&tsan_execute_sync);
  };
  tsan_release(&tsan_execute_sync);  // after the closure is written: the worker reads it
  arena.execute(body);
  tsan_acquire(&tsan_execute_sync);
}

using FlowNode = tbb::flow::function_node<Firing, tbb::flow::continue_msg, tbb::flow::queueing>;

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Per-call timing uses the CPU's time-stamp counter where there is one: reading it costs a few
// ns, against ~20 ns for clock_gettime, and every message pays it at every hop.
#if defined(__x86_64__) || defined(__i386__)
inline std::uint64_t ticks() {
  return __builtin_ia32_rdtsc();
}
double measure_ns_per_tick() {
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t c0 = ticks();
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const std::uint64_t c1 = ticks();
  const double ns =
      std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
  return c1 > c0 ? ns / static_cast<double>(c1 - c0) : 1.0;
}
#else
inline std::uint64_t ticks() {
  return static_cast<std::uint64_t>(steady_ns());
}
double measure_ns_per_tick() {
  return 1.0;
}
#endif
double ns_per_tick() {
  static const double v = measure_ns_per_tick();
  return v;
}
std::int64_t ticks_to_ns(std::uint64_t dt) {
  return static_cast<std::int64_t>(static_cast<double>(dt) * ns_per_tick());
}

}  // namespace

// [SECTION] NodeRt ------------------------------------------------------------------------------

struct Target {
  struct NodeRt* node;
  std::size_t input;
};

struct NodeRt {
  std::string id;
  const NodeDecl* decl = nullptr;
  std::unique_ptr<Node> node;
  Params params;
  std::unique_ptr<FlowNode> flow;
  std::vector<std::vector<Target>> out_targets;  // per output
  std::vector<char> input_connected;             // per input
  bool direct = false;  // one plain queue input: messages go straight to the flow node
  bool parallel = false;

  // Gate state (multi-input or special inputs).
  std::mutex gate_mutex;
  struct Pending {
    std::deque<Message> fifo;                            // plain queue input
    std::map<std::uint64_t, std::vector<Message>> sets;  // collect input: set id -> messages
    std::deque<std::pair<std::uint64_t, std::vector<Message>>> complete;  // completed sets
  };
  std::vector<Pending> pending;         // per input
  std::vector<Message> latest;          // per input (latest policy)
  std::vector<std::int64_t> latest_at;  // arrival time (run clock) per latest input
  std::vector<InputPolicy> policy;      // effective policy per input (link override applied)
  std::size_t queue_inputs = 0;         // connected queue/collect inputs
  // Bounded inputs (capacity > 0): the gate keeps the queue and dispatches at most
  // `max_in_flight` firings at a time, so drop_oldest can apply to what waits.
  std::vector<std::size_t> capacity;  // per input, 0 = unbounded
  std::vector<FullPolicy> when_full;  // per input
  std::vector<std::uint64_t> drops;   // per input (guarded by gate_mutex)
  bool bounded = false;
  std::size_t in_flight = 0, max_in_flight = 1;
  std::condition_variable gate_cv;  // source threads blocked by a full `block` queue

  // Live runs: latency samples (source timestamp -> this node's output), a ring of the last ones.
  std::mutex lat_mutex;
  std::vector<std::int64_t> lat_ring;
  std::size_t lat_next = 0;
  std::int64_t lat_max = 0;
  void record_latency(std::int64_t ns) {
    std::lock_guard lock(lat_mutex);
    if (lat_ring.size() < 8192)
      lat_ring.push_back(ns);
    else
      lat_ring[lat_next++ % lat_ring.size()] = ns;
    lat_max = std::max(lat_max, ns);
  }
  // Live runs: the source's thread and its scheduling state (simulated clock).
  std::thread thread;
  enum class SimState { Running, Waiting, Finished };
  SimState sim_state = SimState::Running;
  std::int64_t sim_request = 0;
  bool sim_granted = false;
  std::uint64_t burst_set = 0;  // the set (id) of the last granted message, 0 = none
  std::int64_t burst_ts = 0;    // and its timestamp

  // Counters, one cache line per worker slot so that parallel firings of the same node do not
  // contend (the last slot is shared, for threads outside the arena).
  struct alignas(64) StatSlot {
    std::atomic<std::uint64_t> calls{0}, msgs_in{0}, msgs_out{0};
    std::atomic<std::int64_t> total_ns{0}, max_ns{0};
  };
  std::unique_ptr<StatSlot[]> slots;
  std::size_t n_slots = 0;
  void init_slots(std::size_t workers) {
    n_slots = workers + 1;
    slots = std::make_unique<StatSlot[]>(n_slots);
  }
  struct SlotRef {
    StatSlot& s;
    bool exclusive;
    void add(std::atomic<std::uint64_t>& a, std::uint64_t v) {
      if (exclusive)
        a.store(a.load(std::memory_order_relaxed) + v, std::memory_order_relaxed);
      else
        a.fetch_add(v, std::memory_order_relaxed);
    }
    void time(std::int64_t dt) {
      if (exclusive)
        s.total_ns.store(s.total_ns.load(std::memory_order_relaxed) + dt,
                         std::memory_order_relaxed);
      else
        s.total_ns.fetch_add(dt, std::memory_order_relaxed);
      std::int64_t prev = s.max_ns.load(std::memory_order_relaxed);
      while (dt > prev && !s.max_ns.compare_exchange_weak(prev, dt, std::memory_order_relaxed)) {
      }
    }
  };
  SlotRef slot() {
    const int i = tbb::this_task_arena::current_thread_index();
    if (i >= 0 && static_cast<std::size_t>(i) + 1 < n_slots) return {slots[i], true};
    return {slots[n_slots - 1], false};
  }
  std::uint64_t sum(std::atomic<std::uint64_t> StatSlot::*f) const {
    std::uint64_t r = 0;
    for (std::size_t i = 0; i < n_slots; ++i) r += (slots[i].*f).load(std::memory_order_relaxed);
    return r;
  }
  std::int64_t sum_time() const {
    std::int64_t r = 0;
    for (std::size_t i = 0; i < n_slots; ++i)
      r += slots[i].total_ns.load(std::memory_order_relaxed);
    return r;
  }
  std::int64_t max_time() const {
    std::int64_t r = 0;
    for (std::size_t i = 0; i < n_slots; ++i)
      r = std::max(r, slots[i].max_ns.load(std::memory_order_relaxed));
    return r;
  }
  // Running while it works. Warning is sticky (as its message, warn() below), so the editor's
  // badge and the CLI show a stalled device; Error is final: a firing that started before the
  // failure stopped the run (a parallel node's other call) must not turn it back into Running.
  void set_running() {
    int s = state.load(std::memory_order_relaxed);
    while (s != static_cast<int>(NodeState::Running) && s != static_cast<int>(NodeState::Warning) &&
           s != static_cast<int>(NodeState::Error))
      if (state.compare_exchange_weak(s, static_cast<int>(NodeState::Running),
                                      std::memory_order_relaxed))
        break;
  }
  std::atomic<int> state{static_cast<int>(NodeState::Idle)};
  std::atomic<double> progress{0};
  std::atomic<std::uint64_t> source_seq{0};
  std::mutex msg_mutex;
  std::string message;
  bool warned = false;
  bool failed = false;
  // on_error = skip: errors are counted and shown, the message is dropped, the run goes on.
  bool skip_errors = false;
  std::atomic<std::uint64_t> errors{0};
  std::atomic<std::uint64_t> consecutive_errors{0};
};

// [SECTION] Impl --------------------------------------------------------------------------------

struct Executor::Impl {
  RunOptions opts;
  Graph graph;
  std::vector<std::unique_ptr<NodeRt>> nodes;  // graph order
  std::vector<NodeRt*> topo;                   // topological order
  std::unordered_map<std::string, NodeRt*> by_id;
  std::unique_ptr<tbb::flow::graph> flow_graph;
  std::atomic<bool> stopping{false};
  std::atomic<bool> stop_requested{false};
  std::mutex fail_mutex;
  std::string failed_node, fail_message;
  // Written by run(), read by reports()/now() from any thread (a monitor, the progress thread).
  std::atomic<std::int64_t> t0{0};
  std::vector<Problem> configure_problems;
  std::atomic<bool> ran{false};
  // The flow graph for stop() from another thread: set once built (flow_graph itself is assigned
  // by the run thread while stop() may read it).
  std::atomic<tbb::flow::graph*> flow_graph_ptr{nullptr};

  // Live runs.
  bool live = false;
  bool simulated = false;
  std::atomic<bool> sources_stop{false};  // sources end; in-flight work still drains
  std::atomic<std::int64_t> sim_now{0};
  std::mutex sim_mutex;
  std::condition_variable sim_cv;
  std::size_t sources_running = 0;  // guarded by sim_mutex

  // Flow nodes unregister from their graph when destroyed: they must go before the graph.
  ~Impl() {
    if (flow_graph) {
      flow_graph->wait_for_all();
      tsan_flow_acquire();
    }
    for (auto& n : nodes) n->flow.reset();
    flow_graph_ptr = nullptr;
    flow_graph.reset();
  }

  std::int64_t now() const { return simulated ? sim_now.load() : steady_ns() - t0; }
  bool pace(NodeRt& n, std::int64_t ts, const SetInfo& set);
  void run_live(tbb::task_arena& arena);
  void source_thread(NodeRt& n);
  void pump(NodeRt& n);

  void fail(NodeRt& n, const std::string& what) {
    {
      std::lock_guard lock(n.msg_mutex);
      n.message = what;
      n.failed = true;
    }
    n.state = static_cast<int>(NodeState::Error);
    {
      std::lock_guard lock(fail_mutex);
      if (failed_node.empty()) {
        failed_node = n.id;
        fail_message = what;
      }
    }
    stopping = true;
    if (flow_graph) flow_graph->cancel();
  }

  // A node's process()/generate() threw. Returns true when the run goes on (on_error = skip).
  // A source that throws kMaxConsecutiveErrors times in a row fails even in skip mode, so a dead
  // device cannot spin a thread forever.
  static constexpr std::uint64_t kMaxConsecutiveErrors = 1000;
  bool on_error(NodeRt& n, const std::string& what, const Message* trigger) {
    if (n.skip_errors) {
      const std::uint64_t total = ++n.errors;
      const std::uint64_t run = ++n.consecutive_errors;
      if (!n.decl->is_source || run < kMaxConsecutiveErrors) {
        std::lock_guard lock(n.msg_mutex);
        if (n.failed) return false;  // already failed (a source's errors in a row): stays so
        n.message =
            std::to_string(total) + " error(s) skipped (on_error = skip); last" +
            (trigger && !trigger->empty() ? " on message seq " + std::to_string(trigger->seq)
                                          : std::string()) +
            ": " + what;
        n.warned = true;
        n.state = static_cast<int>(NodeState::Warning);
        return true;
      }
      fail(n, what + " (" + std::to_string(run) + " errors in a row; giving up)");
      return false;
    }
    ++n.errors;
    fail(n, what);
    return false;
  }

  std::vector<NodeReport> reports() const;
  void deliver(NodeRt& t, std::size_t input, const Message& m);
  void try_fire_locked(NodeRt& t, std::vector<Firing>& out);
  void fire(NodeRt& n, const Firing& f);
  void source_step(NodeRt& n);
  template <class F>
  void with_bypass(F&& body);
  void schedule_source(NodeRt& n);
  void build_flow();
  tbb::task_arena* arena = nullptr;
};

// [SECTION] Context -----------------------------------------------------------------------------

namespace {

class ContextImpl final : public Context {
 public:
  ContextImpl(Executor::Impl& ex, NodeRt& n, const Firing* f) : ex_(ex), n_(n), f_(f) {}

  const std::string& node_id() const override { return n_.id; }
  const Params& params() const override { return n_.params; }
  const std::filesystem::path& out_dir() const override { return ex_.opts.out_dir; }
  const NodeDecl& decl() const override { return *n_.decl; }

  const Message& input(std::size_t i) const override {
    if (i >= n_.decl->inputs.size())
      throw std::out_of_range("node '" + n_.id + "': input index " + std::to_string(i) +
                              " out of range");
    if (f_ == nullptr) return empty_;
    if (!f_->bundle) return i == 0 ? f_->single : empty_;
    return f_->bundle->inputs[i];
  }
  std::span<const Message> input_set(std::size_t i) const override {
    if (f_ && f_->bundle && i < f_->bundle->sets.size()) return f_->bundle->sets[i];
    if (f_ && !f_->bundle && i == 0) return {&f_->single, 1};
    return {};
  }
  bool is_stale(std::size_t i) const override {
    return f_ && f_->bundle && i < f_->bundle->stale.size() && f_->bundle->stale[i];
  }
  const Message& trigger() const override {
    if (f_ == nullptr) return empty_;
    if (!f_->bundle) return f_->single;
    // The first queue input's message, else the first non-empty one.
    for (std::size_t i = 0; i < f_->bundle->inputs.size(); ++i)
      if (n_.policy[i] == InputPolicy::Queue && !f_->bundle->inputs[i].empty())
        return f_->bundle->inputs[i];
    for (std::size_t i = 0; i < f_->bundle->sets.size(); ++i)
      if (!f_->bundle->sets[i].empty()) return f_->bundle->sets[i].front();
    for (const auto& m : f_->bundle->inputs)
      if (!m.empty()) return m;
    return empty_;
  }

  void emit(std::size_t o, Message m) override {
    const Message& t = trigger();
    EmitMeta meta;
    if (!t.empty()) {
      meta.timestamp_ns = t.timestamp_ns;
      meta.seq = t.seq;
      meta.set = t.set;
    } else {
      meta.timestamp_ns = ex_.now();
      meta.seq = n_.source_seq++;
    }
    emit(o, std::move(m), meta);
  }
  void emit(std::size_t o, Message m, const EmitMeta& meta) override {
    if (o >= n_.out_targets.size())
      throw std::out_of_range("node '" + n_.id + "': output index " + std::to_string(o) +
                              " out of range");
    if (m.empty())
      throw std::logic_error("node '" + n_.id + "': emitted an empty message on '" +
                             n_.decl->outputs[o].name + "'");
    // Live sources are paced by the run clock: a message is released at its own timestamp.
    if (ex_.live && f_ == nullptr && n_.decl->is_source &&
        !ex_.pace(n_, meta.timestamp_ns, meta.set))
      return;
    m.timestamp_ns = meta.timestamp_ns;
    m.seq = meta.seq;
    m.set = meta.set;
    m.source = n_.id;
    if (ex_.live && f_ == nullptr) n_.record_latency(ex_.now() - meta.timestamp_ns);
    {
      auto sl = n_.slot();
      sl.add(sl.s.msgs_out, 1);
    }
    for (const Target& t : n_.out_targets[o]) ex_.deliver(*t.node, t.input, m);
  }

  void warn(std::string message) override {
    std::lock_guard lock(n_.msg_mutex);
    if (n_.failed) return;  // the error stays the node's message and state
    n_.message = std::move(message);
    n_.warned = true;
    n_.state.store(static_cast<int>(NodeState::Warning), std::memory_order_relaxed);
  }
  void info(std::string message) override {
    std::lock_guard lock(n_.msg_mutex);
    if (!n_.warned) n_.message = std::move(message);
  }
  void progress(double fraction) override { n_.progress = std::clamp(fraction, 0.0, 1.0); }
  bool stop_requested() const override {
    return ex_.stopping.load(std::memory_order_relaxed) ||
           (n_.decl->is_source && ex_.sources_stop.load(std::memory_order_relaxed));
  }
  std::int64_t now_ns() const override { return ex_.now(); }
  bool is_live() const override { return ex_.live; }
  bool is_connected(std::size_t i) const override {
    return i < n_.input_connected.size() && n_.input_connected[i] != 0;
  }
  json run_summary() const override;
  bool wait_for_ns(std::int64_t ns) override {
    if (ex_.simulated) return !stop_requested();
    const auto until = std::chrono::steady_clock::now() + std::chrono::nanoseconds(ns);
    std::unique_lock lock(ex_.sim_mutex);
    while (!stop_requested()) {
      if (ex_.sim_cv.wait_until(lock, std::min(until, std::chrono::steady_clock::now() +
                                                          std::chrono::milliseconds(20))) ==
              std::cv_status::timeout &&
          std::chrono::steady_clock::now() >= until)
        return !stop_requested();
    }
    return false;
  }

 private:
  Executor::Impl& ex_;
  NodeRt& n_;
  const Firing* f_;
  static inline const Message empty_{};
};

}  // namespace

// [SECTION] Gate --------------------------------------------------------------------------------

namespace {
struct Bypass {
  bool active = false;
  NodeRt* node = nullptr;
  Message msg;
};
thread_local Bypass tl_bypass;
thread_local bool tl_source_thread = false;
}  // namespace

template <class F>
void Executor::Impl::with_bypass(F&& body) {
  if (tl_bypass.active) {
    body();
    return;
  }
  tl_bypass.active = true;
  body();
  while (tl_bypass.node) {
    NodeRt* t = tl_bypass.node;
    Firing f{std::move(tl_bypass.msg), nullptr};
    tl_bypass.node = nullptr;
    tl_bypass.msg = Message{};
    fire(*t, f);
  }
  tl_bypass.active = false;
}

void Executor::Impl::deliver(NodeRt& t, std::size_t input, const Message& m) {
  if (stopping.load(std::memory_order_relaxed)) return;
  {
    auto sl = t.slot();
    sl.add(sl.s.msgs_in, 1);
  }
  if (t.direct && !t.bounded) {
    if (t.parallel && tl_bypass.active) {
      // Task bypass: keep the last message emitted during this firing and run its (parallel,
      // stateless-to-us) target on this thread right after, as tbb::flow does for a function
      // node's return value. Earlier ones are spawned, so fan-out still runs in parallel.
      if (tl_bypass.node) tl_bypass.node->flow->try_put(Firing{std::move(tl_bypass.msg), nullptr});
      tl_bypass.node = &t;
      tl_bypass.msg = m;
      return;
    }
    t.flow->try_put(Firing{m, nullptr});
    return;
  }
  std::vector<Firing> ready;
  {
    std::lock_guard lock(t.gate_mutex);
    const InputDecl& d = t.decl->inputs[input];
    if (t.policy[input] == InputPolicy::Latest) {
      t.latest[input] = m;
      t.latest_at[input] = now();
      if (t.queue_inputs == 0) {
        // Only latest inputs: fire on every arrival once each connected required input has had
        // a value.
        bool all = true;
        for (std::size_t i = 0; i < t.latest.size(); ++i)
          if (t.input_connected[i] && !t.decl->inputs[i].optional && t.latest[i].empty())
            all = false;
        if (all) {
          auto b = std::make_shared<Bundle>();
          b->inputs = t.latest;
          b->sets.resize(t.latest.size());
          b->stale.assign(t.latest.size(), 0);
          ready.push_back(Firing{{}, std::move(b)});
        }
      } else {
        try_fire_locked(t, ready);
      }
    } else if (d.collect_set) {
      auto& p = t.pending[input];
      if (!m.set.in_set()) {
        p.complete.emplace_back(m.seq, std::vector<Message>{m});
      } else {
        auto& v = p.sets[m.set.id];
        v.push_back(m);
        if (static_cast<std::int32_t>(v.size()) >= m.set.size) {
          std::sort(v.begin(), v.end(),
                    [](const Message& a, const Message& b) { return a.set.index < b.set.index; });
          p.complete.emplace_back(m.set.id, std::move(v));
          p.sets.erase(m.set.id);
        }
      }
      try_fire_locked(t, ready);
    } else {
      auto& fifo = t.pending[input].fifo;
      const std::size_t cap = t.capacity[input];
      if (cap > 0 && fifo.size() >= cap) {
        if (t.when_full[input] == FullPolicy::DropOldest) {
          fifo.pop_front();
          ++t.drops[input];
        } else if (tl_source_thread) {
          // `block`: a live source waits for room (workers never block: they would stall the
          // pool; their messages queue beyond the bound instead).
          std::unique_lock<std::mutex> lk(t.gate_mutex, std::adopt_lock);
          t.gate_cv.wait(
              lk, [&] { return fifo.size() < cap || stopping.load() || sources_stop.load(); });
          lk.release();
        }
      }
      fifo.push_back(m);
      try_fire_locked(t, ready);
    }
  }
  for (auto& f : ready) t.flow->try_put(std::move(f));
}

// After a firing of a bounded node: let the next waiting firing through.
void Executor::Impl::pump(NodeRt& n) {
  std::vector<Firing> ready;
  {
    std::lock_guard lock(n.gate_mutex);
    if (n.in_flight > 0) --n.in_flight;
    try_fire_locked(n, ready);
  }
  n.gate_cv.notify_all();
  for (auto& f : ready) n.flow->try_put(std::move(f));
}

// Called with the gate locked: moves every complete firing into `out`.
void Executor::Impl::try_fire_locked(NodeRt& t, std::vector<Firing>& out) {
  const std::size_t n_in = t.decl->inputs.size();
  for (std::size_t i = 0; i < n_in; ++i)
    if (t.input_connected[i] && t.policy[i] == InputPolicy::Latest && !t.decl->inputs[i].optional &&
        t.latest[i].empty())
      return;  // a required latest input has not had a value yet
  for (;;) {
    if (t.bounded && t.in_flight >= t.max_in_flight) return;
    // Key of the oldest waiting item on each queue input.
    std::vector<std::size_t> qs;
    for (std::size_t i = 0; i < n_in; ++i)
      if (t.input_connected[i] && t.policy[i] == InputPolicy::Queue) qs.push_back(i);
    if (qs.empty()) return;
    auto empty_at = [&](std::size_t i) {
      return t.decl->inputs[i].collect_set ? t.pending[i].complete.empty()
                                           : t.pending[i].fifo.empty();
    };
    for (std::size_t i : qs)
      if (empty_at(i)) return;
    // Match by key: with several queue inputs, every input must hold the same key (sequence
    // number, or set id for collect inputs). Choose the smallest head key; inputs whose head is
    // older than any other input's head can never match and are dropped... no: we search each
    // input for the key instead, so out-of-order arrivals still match.
    std::uint64_t key = 0;
    bool have_key = false;
    if (qs.size() == 1) {
      have_key = true;
    } else {
      // Find a key present on every queue input (scan the first input's items in order).
      const std::size_t i0 = qs[0];
      auto key_of = [&](std::size_t i, std::size_t k) -> std::uint64_t {
        return t.decl->inputs[i].collect_set ? t.pending[i].complete[k].first
                                             : t.pending[i].fifo[k].seq;
      };
      auto count_of = [&](std::size_t i) {
        return t.decl->inputs[i].collect_set ? t.pending[i].complete.size()
                                             : t.pending[i].fifo.size();
      };
      for (std::size_t k = 0; k < count_of(i0) && !have_key; ++k) {
        const std::uint64_t cand = key_of(i0, k);
        bool everywhere = true;
        for (std::size_t qi = 1; qi < qs.size() && everywhere; ++qi) {
          bool found = false;
          for (std::size_t kk = 0; kk < count_of(qs[qi]) && !found; ++kk)
            found = key_of(qs[qi], kk) == cand;
          everywhere = found;
        }
        if (everywhere) {
          key = cand;
          have_key = true;
        }
      }
      if (!have_key) return;
    }
    auto b = std::make_shared<Bundle>();
    b->inputs.resize(n_in);
    b->sets.resize(n_in);
    b->stale.assign(n_in, 0);
    for (std::size_t i : qs) {
      auto& p = t.pending[i];
      if (t.decl->inputs[i].collect_set) {
        auto it = qs.size() == 1 ? p.complete.begin()
                                 : std::find_if(p.complete.begin(), p.complete.end(),
                                                [&](auto& c) { return c.first == key; });
        b->sets[i] = std::move(it->second);
        b->inputs[i] = b->sets[i].front();
        p.complete.erase(it);
      } else {
        auto it = qs.size() == 1 ? p.fifo.begin()
                                 : std::find_if(p.fifo.begin(), p.fifo.end(),
                                                [&](auto& m) { return m.seq == key; });
        b->inputs[i] = std::move(*it);
        p.fifo.erase(it);
      }
    }
    // Staleness is judged on the run clock against the held message's own timestamp, so it
    // means the same in real-time and simulated runs.
    const std::int64_t now_ns = now();
    for (std::size_t i = 0; i < n_in; ++i)
      if (t.policy[i] == InputPolicy::Latest) {
        b->inputs[i] = t.latest[i];
        const double max_age = t.decl->inputs[i].max_age_s;
        b->stale[i] = max_age > 0 && t.input_connected[i] &&
                      (t.latest[i].empty() || (now_ns - t.latest[i].timestamp_ns) >
                                                  static_cast<std::int64_t>(max_age * 1e9));
      }
    if (t.bounded) ++t.in_flight;
    out.push_back(Firing{{}, std::move(b)});
  }
}

// [SECTION] Run ---------------------------------------------------------------------------------

void Executor::Impl::fire(NodeRt& n, const Firing& f) {
  if (stopping.load(std::memory_order_relaxed)) return;
  n.set_running();
  ContextImpl ctx(*this, n, &f);
  const std::uint64_t a = ticks();
  try {
    n.node->process(ctx);
    if (n.skip_errors) n.consecutive_errors.store(0, std::memory_order_relaxed);
  } catch (const std::exception& e) {
    on_error(n, e.what(), &ctx.trigger());
  } catch (...) {
    on_error(n, "unknown exception", &ctx.trigger());
  }
  const std::int64_t dt = ticks_to_ns(ticks() - a);
  auto sl = n.slot();
  sl.add(sl.s.calls, 1);
  sl.time(dt);
  // Live runs: latency from the trigger's source timestamp to the end of this firing.
  if (live) {
    const Message& t = ctx.trigger();
    if (!t.empty()) n.record_latency(now() - t.timestamp_ns);
  }
}

// One generate() call per task. The next call is *enqueued* (the arena's FIFO queue), behind the
// downstream work the call just spawned, so a fast source does not flood memory with a whole
// stream before anything downstream runs, and a failure downstream stops it after one batch.
void Executor::Impl::source_step(NodeRt& n) {
  if (!stopping.load(std::memory_order_relaxed)) {
    n.set_running();
    ContextImpl ctx(*this, n, nullptr);
    bool more = false;
    try {
      const std::uint64_t a = ticks();
      with_bypass([&] { more = n.node->generate(ctx); });
      const std::int64_t dt = ticks_to_ns(ticks() - a);
      auto sl = n.slot();
      sl.add(sl.s.calls, 1);
      sl.time(dt);
      if (n.skip_errors) n.consecutive_errors.store(0, std::memory_order_relaxed);
    } catch (const std::exception& e) {
      more = on_error(n, e.what(), nullptr);
    } catch (...) {
      more = on_error(n, "unknown exception", nullptr);
    }
    if (more && !stopping.load(std::memory_order_relaxed)) schedule_source(n);
  }
  tbb::flow::graph* g = flow_graph.get();  // read before the release: ~Impl() resets it
  tsan_flow_release();
  g->release_wait();
}

void Executor::Impl::schedule_source(NodeRt& n) {
  flow_graph->reserve_wait();
  arena->enqueue(handoff([this, np = &n] { source_step(*np); }));
}

void Executor::Impl::build_flow() {
  flow_graph = std::make_unique<tbb::flow::graph>();
  flow_graph_ptr = flow_graph.get();
  for (auto& up : nodes) {
    NodeRt* n = up.get();
    if (!n->decl->is_source) {
      const std::size_t conc =
          n->decl->concurrency == Concurrency::Parallel ? tbb::flow::unlimited : tbb::flow::serial;
      n->flow = std::make_unique<FlowNode>(*flow_graph, conc, [this, n](const Firing& f) {
        tsan_acquire(&f);
        with_bypass([&] { fire(*n, f); });
        if (n->bounded) pump(*n);
        tsan_flow_release();
        return tbb::flow::continue_msg();
      });
    }
  }
}

// [SECTION] Live --------------------------------------------------------------------------------
//
// Each source runs generate() on a thread of its own (device reads may block there; they poll
// with Context::wait_for_ns or are woken by Node::interrupt()), and every message a source emits
// is released at its own timestamp:
// - Realtime: the source thread sleeps until the wall clock reaches the timestamp.
// - Simulated: a conservative scheduler on the run thread releases, one at a time, the waiting
//   source whose next message has the smallest (timestamp, graph order), after the graph has
//   drained the previous one. Outputs are then the same, message for message, at any thread count.

bool Executor::Impl::pace(NodeRt& n, std::int64_t ts, const SetInfo& set) {
  if (!simulated) {
    const auto until = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(t0 + ts));
    std::unique_lock lock(sim_mutex);
    while (std::chrono::steady_clock::now() < until) {
      if (sources_stop || stopping) return false;
      sim_cv.wait_until(
          lock, std::min(until, std::chrono::steady_clock::now() + std::chrono::milliseconds(20)));
    }
    return !(sources_stop || stopping);
  }
  std::unique_lock lock(sim_mutex);
  // A burst: the members of one set (the phases of a cine series) that a source emits at the
  // instant it was granted go out at once, without a drain between them, so they are processed in
  // parallel as in a batch run. Set members are ordered by their index wherever it matters.
  if (set.in_set() && n.burst_set == set.id && n.burst_ts == ts && n.burst_set != 0)
    return !(sources_stop || stopping);
  n.sim_request = ts;
  n.sim_state = NodeRt::SimState::Waiting;
  sim_cv.notify_all();
  sim_cv.wait(lock, [&] { return n.sim_granted || sources_stop || stopping; });
  const bool granted = n.sim_granted;
  n.sim_granted = false;
  n.sim_state = NodeRt::SimState::Running;
  n.burst_set = set.in_set() ? set.id : 0;
  n.burst_ts = ts;
  return granted && !stopping;
}

void Executor::Impl::source_thread(NodeRt& n) {
  tl_source_thread = true;
  n.set_running();
  ContextImpl ctx(*this, n, nullptr);
  for (;;) {
    if (sources_stop || stopping) break;
    bool more = false;
    try {
      const std::uint64_t a = ticks();
      more = n.node->generate(ctx);
      const std::int64_t dt = ticks_to_ns(ticks() - a);
      auto sl = n.slot();
      sl.add(sl.s.calls, 1);
      sl.time(dt);
      if (n.skip_errors) n.consecutive_errors.store(0, std::memory_order_relaxed);
    } catch (const std::exception& e) {
      more = on_error(n, e.what(), nullptr);
    } catch (...) {
      more = on_error(n, "unknown exception", nullptr);
    }
    if (!more) break;
  }
  std::lock_guard lock(sim_mutex);
  n.sim_state = NodeRt::SimState::Finished;
  --sources_running;
  sim_cv.notify_all();
}

void Executor::Impl::run_live(tbb::task_arena& arena) {
  std::vector<NodeRt*> sources;
  for (auto& n : nodes)
    if (n->decl->is_source) sources.push_back(n.get());
  {
    std::lock_guard lock(sim_mutex);
    sources_running = sources.size();
    for (NodeRt* s : sources) s->sim_state = NodeRt::SimState::Running;
  }
  // Source threads deliver into the graph from outside the arena; the graph's own wait context
  // counts the tasks they spawn.
  for (NodeRt* s : sources) s->thread = std::thread([this, s] { source_thread(*s); });
  const std::int64_t limit =
      opts.duration_s > 0 ? static_cast<std::int64_t>(opts.duration_s * 1e9) : 0;
  arena_execute(arena, [&] {
    if (simulated) {
      for (;;) {
        {
          std::unique_lock lock(sim_mutex);
          sim_cv.wait(lock, [&] {
            if (stopping || sources_stop) return true;
            for (NodeRt* s : sources)
              if (s->sim_state == NodeRt::SimState::Running) return false;
            return true;
          });
        }
        flow_graph->wait_for_all();  // drain what the last released message caused
        tsan_flow_acquire();
        std::unique_lock lock(sim_mutex);
        if (stopping || sources_stop || sources_running == 0) break;
        NodeRt* next = nullptr;
        for (NodeRt* s : sources)
          if (s->sim_state == NodeRt::SimState::Waiting &&
              (!next || s->sim_request < next->sim_request))
            next = s;
        if (!next) continue;
        if (limit > 0 && next->sim_request > limit) break;
        sim_now = std::max<std::int64_t>(sim_now, next->sim_request);
        next->sim_granted = true;
        next->sim_state = NodeRt::SimState::Running;
        sim_cv.notify_all();
      }
    } else {
      // The workers carry the graph; this thread only watches the sources and the duration.
      std::unique_lock lock(sim_mutex);
      while (!(stopping || sources_stop || sources_running == 0) && !(limit > 0 && now() >= limit))
        sim_cv.wait_for(lock, std::chrono::milliseconds(5));
    }
  });
  // End of the run: sources stop (woken from any wait), then what is in flight drains.
  sources_stop = true;
  for (NodeRt* s : sources) s->node->interrupt();
  sim_cv.notify_all();
  for (auto& n : nodes) n->gate_cv.notify_all();
  for (NodeRt* s : sources)
    if (s->thread.joinable()) s->thread.join();
}

Executor::Executor(const Graph& graph, RunOptions options) : impl_(std::make_unique<Impl>()) {
  auto problems = graph.validate();
  if (!problems.empty()) throw GraphInvalid(std::move(problems));
  Impl& I = *impl_;
  I.opts = std::move(options);
  I.graph = graph;
  I.live = I.opts.live;
  I.simulated = I.opts.live && I.opts.clock == ClockKind::Simulated;
  auto& reg = NodeRegistry::instance();
  for (const auto& inst : graph.nodes()) {
    auto n = std::make_unique<NodeRt>();
    n->id = inst.id;
    n->decl = reg.find(inst.type);
    n->node = n->decl->factory();
    n->params = Params(*n->decl, inst.params, graph.base_dir());
    for (const auto& [name, dir] : inst.path_base) n->params.set_path_base(name, dir);
    n->skip_errors = n->decl->find_param(kOnErrorParam) != nullptr &&
                     n->params.get_enum(kOnErrorParam) == "skip";
    const std::size_t n_in = n->decl->inputs.size();
    n->out_targets.resize(n->decl->outputs.size());
    n->input_connected.assign(n_in, 0);
    n->pending.resize(n_in);
    n->latest.resize(n_in);
    n->latest_at.assign(n_in, 0);
    for (const auto& in : n->decl->inputs) {
      n->policy.push_back(in.policy);
      n->capacity.push_back(in.collect_set ? 0 : in.capacity);
      n->when_full.push_back(in.when_full);
    }
    n->drops.assign(n_in, 0);
    n->init_slots(
        static_cast<std::size_t>(std::max(I.opts.threads, tbb::info::default_concurrency())));
    I.by_id[n->id] = n.get();
    I.nodes.push_back(std::move(n));
  }
  for (const auto& l : graph.links()) {
    NodeRt* a = I.by_id.at(l.from.node);
    NodeRt* b = I.by_id.at(l.to.node);
    const auto oi = static_cast<std::size_t>(a->decl->output_index(l.from.port));
    const auto ii = static_cast<std::size_t>(b->decl->input_index(l.to.port));
    a->out_targets[oi].push_back(Target{b, ii});
    b->input_connected[ii] = 1;
    if (l.policy) {
      if (*l.policy == "latest") b->policy[ii] = InputPolicy::Latest;
      if (*l.policy == "queue") {
        b->policy[ii] = InputPolicy::Queue;
        b->when_full[ii] = FullPolicy::Block;
      }
      if (*l.policy == "drop_oldest") {
        b->policy[ii] = InputPolicy::Queue;
        b->when_full[ii] = FullPolicy::DropOldest;
        if (b->capacity[ii] == 0) b->capacity[ii] = 1;
      }
    }
    if (l.capacity) b->capacity[ii] = static_cast<std::size_t>(*l.capacity);
  }
  for (auto& n : I.nodes) {
    n->queue_inputs = 0;
    for (std::size_t i = 0; i < n->decl->inputs.size(); ++i)
      if (n->input_connected[i] && n->policy[i] == InputPolicy::Queue) ++n->queue_inputs;
    n->parallel = n->decl->concurrency == Concurrency::Parallel;
    n->bounded = false;
    for (std::size_t i = 0; i < n->decl->inputs.size(); ++i)
      if (n->input_connected[i] && n->policy[i] == InputPolicy::Queue && n->capacity[i] > 0)
        n->bounded = true;
    n->max_in_flight =
        n->parallel
            ? static_cast<std::size_t>(std::max(
                  1, I.opts.threads > 0 ? I.opts.threads : tbb::info::default_concurrency()))
            : 1;
    n->direct = n->decl->inputs.size() == 1 && n->input_connected[0] &&
                n->policy[0] == InputPolicy::Queue && !n->decl->inputs[0].collect_set;
  }
  // Topological order (Kahn), for finish().
  std::unordered_map<NodeRt*, int> indeg;
  for (auto& n : I.nodes) indeg[n.get()] = 0;
  for (auto& n : I.nodes)
    for (auto& ts : n->out_targets)
      for (auto& t : ts) ++indeg[t.node];
  std::deque<NodeRt*> q;
  for (auto& n : I.nodes)
    if (indeg[n.get()] == 0) q.push_back(n.get());
  while (!q.empty()) {
    NodeRt* n = q.front();
    q.pop_front();
    I.topo.push_back(n);
    for (auto& ts : n->out_targets)
      for (auto& t : ts)
        if (--indeg[t.node] == 0) q.push_back(t.node);
  }
  // Configure (bad params that only the node can judge, missing input files ...).
  for (auto& n : I.nodes) {
    try {
      n->node->configure(n->params);
    } catch (const std::exception& e) {
      const NodeInstance* inst = graph.find_node(n->id);
      const std::string at =
          inst && inst->json_index >= 0 ? "/nodes/" + std::to_string(inst->json_index) : "";
      I.configure_problems.push_back(
          Problem{graph.file().string(), at, n->id, "",
                  "node '" + n->id + "' (" + n->decl->type + "): " + e.what()});
      std::lock_guard lock(n->msg_mutex);
      n->message = e.what();
      n->failed = true;
      n->state = static_cast<int>(NodeState::Error);
    }
  }
}

Executor::~Executor() = default;

void Executor::stop() {
  Impl& I = *impl_;
  I.stop_requested = true;
  if (I.live) {
    // Live: sources end (and are woken from device waits); work in flight drains normally.
    I.sources_stop = true;
    for (auto& n : I.nodes)
      if (n->decl->is_source) n->node->interrupt();
    I.sim_cv.notify_all();
    for (auto& n : I.nodes) n->gate_cv.notify_all();
    return;
  }
  I.stopping = true;
  if (tbb::flow::graph* g = I.flow_graph_ptr.load()) g->cancel();
}

Node* Executor::node(std::string_view id) const {
  auto it = impl_->by_id.find(std::string(id));
  return it == impl_->by_id.end() ? nullptr : it->second->node.get();
}

std::vector<NodeReport> Executor::reports() const {
  return impl_->reports();
}

namespace {
json ContextImpl::run_summary() const {
  RunResult r;
  r.status = RunStatus::Ok;
  r.nodes = ex_.reports();
  r.wall_ms = static_cast<double>(steady_ns() - ex_.t0) / 1e6;
  json j = r.to_json();
  json out = json::object();
  out["wall_ms"] = j["wall_ms"];
  out["nodes"] = j["nodes"];
  return out;
}
}  // namespace

std::vector<NodeReport> Executor::Impl::reports() const {
  const Impl* impl_ = this;
  std::vector<NodeReport> r;
  for (auto& n : impl_->nodes) {
    NodeReport nr;
    nr.id = n->id;
    nr.type = n->decl->type;
    nr.state = static_cast<NodeState>(n->state.load());
    {
      std::lock_guard lock(n->msg_mutex);
      nr.message = n->message;
    }
    if (n->slots) {
      nr.calls = n->sum(&NodeRt::StatSlot::calls);
      nr.messages_in = n->sum(&NodeRt::StatSlot::msgs_in);
      nr.messages_out = n->sum(&NodeRt::StatSlot::msgs_out);
      nr.time_ms_total = static_cast<double>(n->sum_time()) / 1e6;
      nr.time_ms_max = static_cast<double>(n->max_time()) / 1e6;
    }
    nr.progress = n->progress;
    nr.errors = n->errors.load(std::memory_order_relaxed);
    {
      std::lock_guard lock(n->lat_mutex);
      if (!n->lat_ring.empty()) {
        std::vector<std::int64_t> v = n->lat_ring;
        std::sort(v.begin(), v.end());
        nr.latency_ms_p50 = static_cast<double>(v[v.size() / 2]) / 1e6;
        nr.latency_ms_p99 =
            static_cast<double>(v[std::min(v.size() - 1, v.size() * 99 / 100)]) / 1e6;
        nr.latency_ms_max = static_cast<double>(n->lat_max) / 1e6;
      }
    }
    {
      std::lock_guard lock(n->gate_mutex);
      const std::int64_t now_ns = impl_->now();
      for (std::size_t i = 0; i < n->decl->inputs.size(); ++i) {
        InputReport ir;
        ir.name = n->decl->inputs[i].name;
        ir.depth = n->pending[i].fifo.size() + n->pending[i].complete.size();
        ir.drops = n->drops[i];
        const double max_age = n->decl->inputs[i].max_age_s;
        ir.stale = n->policy[i] == InputPolicy::Latest && max_age > 0 && n->input_connected[i] &&
                   (n->latest[i].empty() ||
                    now_ns - n->latest[i].timestamp_ns > static_cast<std::int64_t>(max_age * 1e9));
        nr.inputs.push_back(std::move(ir));
      }
    }
    if (impl_->ran) {
      const double secs = static_cast<double>(impl_->now()) / 1e9;
      if (secs > 0)
        nr.rate_hz = static_cast<double>(n->decl->is_source ? nr.messages_out : nr.calls) / secs;
    }
    r.push_back(std::move(nr));
  }
  return r;
}

RunResult Executor::run() {
  Impl& I = *impl_;
  RunResult result;
  if (!I.configure_problems.empty()) {
    result.status = RunStatus::Invalid;
    result.problems = I.configure_problems;
    result.failed_node = I.configure_problems.front().node;
    result.message = summarize(I.configure_problems);
    result.nodes = reports();
    return result;
  }
  if (I.ran) throw std::logic_error("Executor::run() called twice");
  I.ran = true;
  ns_per_tick();  // calibrate before the clock starts
  I.t0 = steady_ns();

  // Progress reporting from a helper thread, never from a worker.
  std::mutex pm;
  std::condition_variable pcv;
  bool done = false;
  std::thread progress;
  if (I.opts.on_progress) {
    progress = std::thread([&] {
      std::unique_lock lock(pm);
      while (!pcv.wait_for(lock, I.opts.progress_interval, [&] { return done; })) {
        lock.unlock();
        I.opts.on_progress(reports());
        lock.lock();
      }
    });
  }

  auto body = [&] {
    if (!I.live) {
      for (auto& n : I.nodes)
        if (n->decl->is_source) I.schedule_source(*n);
    }
    I.flow_graph->wait_for_all();
    tsan_flow_acquire();
    // finish() in topological order; anything a node emits there drains before the next.
    for (NodeRt* n : I.topo) {
      ContextImpl ctx(I, *n, nullptr);
      try {
        n->node->finish(ctx);
      } catch (const std::exception& e) {
        I.fail(*n, e.what());
      } catch (...) {
        I.fail(*n, "unknown exception in finish()");
      }
      I.flow_graph->wait_for_all();
      tsan_flow_acquire();
    }
  };
  // An explicit arena: its size is the thread count asked for (TBB's global_control still caps
  // it), and source steps are enqueued into it.
  // Live runs reserve no slot for the run thread: workers carry the graph while it schedules.
  const int conc = I.opts.threads > 0 ? I.opts.threads : tbb::info::default_concurrency();
  // TBB's pool has hardware - 1 workers by default; a live run wants `conc` of them.
  std::optional<tbb::global_control> workers;
  if (I.live) workers.emplace(tbb::global_control::max_allowed_parallelism, conc + 1);
  // One thread: reserve no slot either. TBB gives an arena of one reserved slot and no worker
  // slot an extra worker as soon as a task is enqueued ("mandatory concurrency"), so a batch run
  // asked for 1 thread would run sources and their parallel_for on 2.
  tbb::task_arena arena(conc, (I.live || conc == 1) ? 0 : 1);
  I.arena = &arena;
  arena_execute(arena, [&] { I.build_flow(); });
  if (I.live) I.run_live(arena);
  arena_execute(arena, body);
  I.arena = nullptr;

  {
    std::lock_guard lock(pm);
    done = true;
  }
  pcv.notify_all();
  if (progress.joinable()) progress.join();

  // Final states, and warnings for messages that never found their match.
  for (auto& n : I.nodes) {
    std::size_t unmatched = 0;
    for (auto& p : n->pending) {
      unmatched += p.fifo.size() + p.complete.size();
      for (auto& [id, v] : p.sets) unmatched += v.size();
    }
    std::lock_guard lock(n->msg_mutex);
    if (n->failed) continue;
    if (unmatched > 0 && !I.stopping) {
      n->message = std::to_string(unmatched) +
                   " input message(s) never completed a firing (unmatched sequence numbers or "
                   "incomplete sets)";
      n->warned = true;
    }
    n->state = static_cast<int>(
        n->warned ? NodeState::Warning
                  : (n->sum(&NodeRt::StatSlot::calls) > 0 || n->sum(&NodeRt::StatSlot::msgs_in) > 0
                         ? NodeState::Done
                         : NodeState::Idle));
  }
  result.wall_ms = static_cast<double>(steady_ns() - I.t0) / 1e6;
  result.nodes = reports();
  if (!I.failed_node.empty()) {
    result.status = RunStatus::Error;
    result.failed_node = I.failed_node;
    result.message = "node '" + I.failed_node + "' failed: " + I.fail_message;
  } else if (I.stop_requested) {
    result.status = RunStatus::Stopped;
    result.message = "stopped on request";
  }
  return result;
}

RunOptions run_options_of(const Graph& graph) {
  RunOptions o;
  const json& extra = graph.extra();
  if (!extra.contains("run") || !extra["run"].is_object()) return o;
  const json& r = extra["run"];
  o.live = r.value("live", false);
  o.clock = r.value("clock", std::string("realtime")) == "simulated" ? ClockKind::Simulated
                                                                     : ClockKind::Realtime;
  o.duration_s = r.value("duration_s", 0.0);
  o.threads = r.value("threads", 0);
  return o;
}

RunResult run_graph(const Graph& graph, RunOptions options) {
  try {
    Executor ex(graph, std::move(options));
    return ex.run();
  } catch (const GraphInvalid& e) {
    RunResult r;
    r.status = RunStatus::Invalid;
    r.problems = e.problems();
    r.message = e.what();
    return r;
  }
}

}  // namespace cathflow
