// cathflow/core/graph/executor.hpp — runs a graph on a tbb::flow::graph.
//
// One flow node per graph node, with the node's declared concurrency; inputs gather messages by
// their policies (queue inputs matched by sequence number, latest inputs sample-and-hold,
// collect inputs fire once per complete set). Exceptions are caught at the node boundary: the
// node ends in `error` with its message, the run is cancelled cleanly, and the result names the
// node. Per-node counters: calls, messages in/out, total and maximum time.
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/graph/graph.hpp"

namespace cathflow {

enum class NodeState { Idle, Running, Done, Warning, Error };
std::string_view to_string(NodeState s);

/// Live state of one input (live runs).
struct InputReport {
  std::string name;
  std::size_t depth = 0;    // messages waiting
  std::uint64_t drops = 0;  // dropped by drop_oldest (per link: an input takes one link)
  bool stale = false;       // latest input older than its max age
};

struct NodeReport {
  std::string id;
  std::string type;
  NodeState state = NodeState::Idle;
  std::string message;
  std::uint64_t calls = 0;
  std::uint64_t messages_in = 0;
  std::uint64_t messages_out = 0;
  double time_ms_total = 0;
  double time_ms_max = 0;
  double progress = 0;       // 0..1 when the node reports it
  std::uint64_t errors = 0;  // exceptions thrown by the node (skipped ones with on_error = skip)
  // Live runs: output rate and latency from the source timestamp to this node's output.
  double rate_hz = 0;
  double latency_ms_p50 = 0, latency_ms_p99 = 0, latency_ms_max = 0;
  std::vector<InputReport> inputs;
};

enum class RunStatus { Ok, Error, Stopped, Invalid };
std::string_view to_string(RunStatus s);

struct RunResult {
  RunStatus status = RunStatus::Ok;
  std::string failed_node;        // first node that failed
  std::string message;            // its message, or the validation summary
  std::vector<Problem> problems;  // when Invalid
  std::vector<NodeReport> nodes;  // in graph order
  double wall_ms = 0;

  const NodeReport* node(std::string_view id) const;
  /// The `--report` JSON: {status, message, failed_node, wall_ms, nodes: {id: {...}}}.
  json to_json() const;
};

enum class ClockKind {
  Realtime,   // sources are paced by their messages' timestamps against the wall clock
  Simulated,  // as fast as possible, in timestamp order across sources, deterministically
};

struct RunOptions {
  int threads = 0;                // 0 = TBB's default
  std::filesystem::path out_dir;  // `--out`
  /// Live run: each source runs on its own thread until it ends, stop() or `duration_s`;
  /// sources are paced by `clock`; the report has rates, latencies, queue depths and drops.
  bool live = false;
  ClockKind clock = ClockKind::Realtime;
  double duration_s = 0;  // live runs: stop after this much run-clock time (0 = until stop())
  /// Called from a helper thread about every `progress_interval` while the run goes on.
  std::function<void(const std::vector<NodeReport>&)> on_progress;
  std::chrono::milliseconds progress_interval{500};
};

/// The run options a graph file asks for in its "run" section ({"live": true, "clock":
/// "simulated", "duration_s": 12, "threads": 2}); defaults where it has none. The CLI and the
/// editor start from these and let flags override each field.
RunOptions run_options_of(const Graph& graph);

class Executor {
 public:
  /// Validates the graph and instantiates and configures its nodes. Throws GraphInvalid with the
  /// problems when the graph is invalid (nothing is run).
  explicit Executor(const Graph& graph, RunOptions options = {});
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  /// Runs to completion (batch), or until stop() or a node failure. Never throws for node errors.
  RunResult run();
  /// Requests a prompt stop (safe from any thread or a signal-handling thread).
  void stop();
  /// Snapshot of the node reports while running or after.
  std::vector<NodeReport> reports() const;
  /// The live node object (for tests and the editor's viewers), nullptr when unknown.
  Node* node(std::string_view id) const;

  struct Impl;  // implementation detail (executor.cpp)

 private:
  std::unique_ptr<Impl> impl_;
};

class GraphInvalid : public std::runtime_error {
 public:
  explicit GraphInvalid(std::vector<Problem> problems);
  const std::vector<Problem>& problems() const { return problems_; }

 private:
  std::vector<Problem> problems_;
};

/// Convenience: build an Executor and run; returns Invalid with problems instead of throwing.
RunResult run_graph(const Graph& graph, RunOptions options = {});

}  // namespace cathflow
