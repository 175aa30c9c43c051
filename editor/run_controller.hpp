// cathflow/editor/run_controller.hpp — runs the document's graph on a worker thread.
//
// The UI thread never runs the graph: start() copies the graph and hands it to a worker thread
// that builds an Executor (validation and configure happen there too) and runs it, batch or
// live. The executor's on_progress callback and the final result are copied under a mutex; the
// UI reads snapshots each frame. stop() asks the executor to stop from the UI thread. The
// finished Executor is kept until the next run so viewers can look at what its nodes hold.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/graph/executor.hpp"

namespace cathflow::editor {

class RunController {
 public:
  RunController() = default;
  ~RunController();
  RunController(const RunController&) = delete;
  RunController& operator=(const RunController&) = delete;

  /// Starts a run of a copy of `graph`. Returns false (with `error()`) when a run is going on.
  bool start(const Graph& graph, RunOptions options);
  /// Requests a stop (returns at once; the worker drains and finishes).
  void stop();
  bool running() const { return running_.load(); }
  /// Waits for the worker (tests, script `wait-run`, closing the window).
  void join();

  /// The latest per-node reports (progress while running, the final ones after).
  std::vector<NodeReport> reports() const;
  /// The result of the last finished run, if any.
  std::optional<RunResult> result() const;
  /// Why the last run could not start (invalid graph: one problem per line), or empty.
  std::string error() const;
  /// Seconds since the current (or last) run started.
  double elapsed_s() const;
  /// Runs finished since the controller was made (views refresh when it changes).
  std::uint64_t finished_runs() const { return finished_.load(); }
  /// The executor of the last run (alive until the next start), for viewers. Null when none.
  std::shared_ptr<Executor> executor() const;

 private:
  void worker(Graph graph, RunOptions options);

  mutable std::mutex mutex_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_requested_{false};
  std::atomic<std::uint64_t> finished_{0};
  std::shared_ptr<Executor> executor_;
  std::vector<NodeReport> reports_;
  std::optional<RunResult> result_;
  std::string error_;
  std::chrono::steady_clock::time_point started_{}, ended_{};
};

}  // namespace cathflow::editor
