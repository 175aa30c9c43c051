// cathflow/editor/run_controller.cpp — the worker thread behind the Run panel.
#include "editor/run_controller.hpp"

namespace cathflow::editor {

RunController::~RunController() {
  stop();
  join();
}

bool RunController::start(const Graph& graph, RunOptions options) {
  if (running_.load()) {
    std::lock_guard lk(mutex_);
    error_ = "a run is already going on: stop it first";
    return false;
  }
  join();  // the previous worker has finished; reap it
  {
    std::lock_guard lk(mutex_);
    error_.clear();
    result_.reset();
    reports_.clear();
    executor_.reset();  // the previous run's nodes are released here, on the UI thread's request
    started_ = std::chrono::steady_clock::now();
    ended_ = {};
  }
  stop_requested_ = false;
  running_ = true;
  thread_ = std::thread(&RunController::worker, this, graph, std::move(options));
  return true;
}

void RunController::worker(Graph graph, RunOptions options) {
  auto user_progress = options.on_progress;
  options.on_progress = [this, user_progress](const std::vector<NodeReport>& r) {
    {
      std::lock_guard lk(mutex_);
      reports_ = r;
    }
    if (user_progress) user_progress(r);
  };
  std::shared_ptr<Executor> ex;
  try {
    ex = std::make_shared<Executor>(graph, std::move(options));
    {
      std::lock_guard lk(mutex_);
      executor_ = ex;
    }
    if (stop_requested_.load()) ex->stop();
    RunResult r = ex->run();
    std::lock_guard lk(mutex_);
    reports_ = r.nodes;
    result_ = std::move(r);
  } catch (const GraphInvalid& e) {
    std::string msg;
    for (const auto& p : e.problems()) msg += (msg.empty() ? "" : "\n") + p.str();
    std::lock_guard lk(mutex_);
    error_ = "the graph is not valid, nothing was run:\n" + msg;
  } catch (const std::exception& e) {
    std::lock_guard lk(mutex_);
    error_ = std::string("the run could not start: ") + e.what();
  }
  {
    std::lock_guard lk(mutex_);
    ended_ = std::chrono::steady_clock::now();
  }
  ++finished_;
  running_ = false;
}

void RunController::stop() {
  stop_requested_ = true;
  std::lock_guard lk(mutex_);
  if (executor_ && running_.load()) executor_->stop();
}

void RunController::join() {
  if (thread_.joinable()) thread_.join();
}

std::vector<NodeReport> RunController::reports() const {
  std::lock_guard lk(mutex_);
  return reports_;
}

std::optional<RunResult> RunController::result() const {
  std::lock_guard lk(mutex_);
  return result_;
}

std::string RunController::error() const {
  std::lock_guard lk(mutex_);
  return error_;
}

double RunController::elapsed_s() const {
  std::lock_guard lk(mutex_);
  if (started_ == std::chrono::steady_clock::time_point{}) return 0;
  const auto end =
      ended_ == std::chrono::steady_clock::time_point{} ? std::chrono::steady_clock::now() : ended_;
  return std::chrono::duration<double>(end - started_).count();
}

std::shared_ptr<Executor> RunController::executor() const {
  std::lock_guard lk(mutex_);
  return executor_;
}

}  // namespace cathflow::editor
