// Graph subcommands: list-nodes, validate, run, dot.
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <thread>

#include "cathflow/cli.hpp"
#include "core/graph/executor.hpp"
#include "core/graph/graph_io.hpp"

namespace cathflow::cli {
namespace {

json decl_to_json(const NodeDecl& d) {
  json j = json::object();
  j["type"] = d.type;
  j["category"] = d.category();
  j["version"] = d.version;
  j["doc"] = d.doc;
  j["source"] = d.is_source;
  j["concurrency"] = d.concurrency == Concurrency::Parallel ? "parallel" : "serial";
  json ins = json::array();
  for (const auto& i : d.inputs) {
    json o{{"name", i.name},
           {"type", i.type},
           {"policy", std::string(to_string(i.policy))},
           {"doc", i.doc},
           {"optional", i.optional}};
    if (i.collect_set) o["collect_set"] = true;
    if (i.max_age_s > 0) o["max_age_s"] = i.max_age_s;
    ins.push_back(std::move(o));
  }
  j["inputs"] = std::move(ins);
  json outs = json::array();
  for (const auto& o : d.outputs)
    outs.push_back(json{{"name", o.name}, {"type", o.type}, {"doc", o.doc}});
  j["outputs"] = std::move(outs);
  json ps = json::array();
  for (const auto& p : d.params) {
    json o{
        {"name", p.name}, {"type", std::string(to_string(p.type))}, {"default", p.default_value}};
    if (p.min) o["min"] = *p.min;
    if (p.max) o["max"] = *p.max;
    if (!p.unit.empty()) o["unit"] = p.unit;
    if (!p.choices.empty()) o["choices"] = p.choices;
    o["doc"] = p.doc;
    ps.push_back(std::move(o));
  }
  j["params"] = std::move(ps);
  return j;
}

int list_nodes(bool as_json) {
  auto all = NodeRegistry::instance().all();
  if (as_json) {
    json arr = json::array();
    for (const auto* d : all) arr.push_back(decl_to_json(*d));
    std::cout << arr.dump(2) << "\n";
    return 0;
  }
  for (const auto* d : all) {
    std::cout << d->type << " (v" << d->version << (d->is_source ? ", source" : "") << ")\n  "
              << d->doc << "\n";
    for (const auto& i : d->inputs)
      std::cout << "  in  " << i.name << " : " << i.type << " [" << to_string(i.policy)
                << (i.optional ? ", optional" : "") << (i.collect_set ? ", collects a set" : "")
                << "] " << i.doc << "\n";
    for (const auto& o : d->outputs)
      std::cout << "  out " << o.name << " : " << o.type << "  " << o.doc << "\n";
    for (const auto& p : d->params) {
      std::cout << "  param " << p.name << " : " << to_string(p.type) << " = "
                << p.default_value.dump();
      if (p.min || p.max)
        std::cout << " in [" << (p.min ? json(*p.min).dump() : "-inf") << ", "
                  << (p.max ? json(*p.max).dump() : "inf") << "]";
      if (!p.unit.empty()) std::cout << " " << p.unit;
      if (!p.choices.empty()) {
        std::cout << " {";
        for (std::size_t k = 0; k < p.choices.size(); ++k)
          std::cout << (k ? "|" : "") << p.choices[k];
        std::cout << "}";
      }
      std::cout << "  " << p.doc << "\n";
    }
    std::cout << "\n";
  }
  return 0;
}

void print_problems(const std::vector<Problem>& ps) {
  for (const auto& p : ps) std::cerr << p.str() << "\n";
}

int validate(const std::string& file) {
  auto r = load_and_validate(file);
  if (!r.problems.empty()) {
    print_problems(r.problems);
    std::cerr << file << ": " << r.problems.size() << " problem(s); the graph is not valid\n";
    return 2;
  }
  std::cout << file << ": valid (" << r.graph.nodes().size() << " nodes, " << r.graph.links().size()
            << " links)\n";
  return 0;
}

int dot(const std::string& file) {
  auto r = load_graph(file);
  if (!r.problems.empty()) {
    print_problems(r.problems);
    return 2;
  }
  std::cout << r.graph.dump_dot();
  return 0;
}

struct RunArgs {
  std::string graph;
  std::vector<std::string> sets;
  std::string out;
  std::string report;
  int threads = 0;
  bool live = false;
  double duration = 0;
  bool simulated = false;
  bool realtime = false;
};

// One status line per second in live runs: per node its output rate, latency p99 from the
// source timestamp, and any queue depth, drops or stale input.
void print_live_status(const std::vector<NodeReport>& rs) {
  // Rates over the last interval, from the change of each node's counts.
  static std::map<std::string, std::pair<std::uint64_t, std::chrono::steady_clock::time_point>>
      last;
  const auto now = std::chrono::steady_clock::now();
  std::string line = "[live]";
  for (const auto& r : rs) {
    const std::uint64_t count = std::max(r.calls, r.messages_out);
    double hz = r.rate_hz;
    if (auto it = last.find(r.id); it != last.end()) {
      const double dt = std::chrono::duration<double>(now - it->second.second).count();
      if (dt > 0) hz = static_cast<double>(count - it->second.first) / dt;
    }
    last[r.id] = {count, now};
    char buf[160];
    std::snprintf(buf, sizeof buf, " %s %.1fHz p99 %.1fms", r.id.c_str(), hz, r.latency_ms_p99);
    line += buf;
    for (const auto& in : r.inputs) {
      if (in.depth > 0 || in.drops > 0 || in.stale) {
        std::snprintf(buf, sizeof buf, " [%s depth %zu drops %llu%s]", in.name.c_str(), in.depth,
                      static_cast<unsigned long long>(in.drops), in.stale ? " STALE" : "");
        line += buf;
      }
    }
    line += ";";
  }
  std::fprintf(stderr, "%s\n", line.c_str());
}

// Applies --set NODE.PARAM=VALUE, converting VALUE by the param's declared type.
bool apply_sets(Graph& g, const std::vector<std::string>& sets, const std::string& file) {
  bool ok = true;
  for (const auto& s : sets) {
    const auto eq = s.find('=');
    const auto dot = s.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot > eq) {
      std::cerr << "--set " << s << ": expected NODE.PARAM=VALUE\n";
      ok = false;
      continue;
    }
    const std::string node = s.substr(0, dot), param = s.substr(dot + 1, eq - dot - 1),
                      value = s.substr(eq + 1);
    NodeInstance* n = g.find_node(node);
    if (!n) {
      std::string ids;
      for (const auto& x : g.nodes()) ids += (ids.empty() ? "" : ", ") + x.id;
      std::cerr << "--set " << s << ": " << file << " has no node '" << node
                << "'; nodes are: " << ids << "\n";
      ok = false;
      continue;
    }
    const NodeDecl* d = NodeRegistry::instance().find(n->type);
    const ParamDecl* pd = d ? d->find_param(param) : nullptr;
    if (!pd) {
      std::string names;
      if (d)
        for (const auto& p : d->params) names += (names.empty() ? "" : ", ") + p.name;
      std::cerr << "--set " << s << ": node '" << node << "' (" << n->type << ") has no param '"
                << param << "'; params are: " << (names.empty() ? "(none)" : names) << "\n";
      ok = false;
      continue;
    }
    try {
      n->params[param] = param_value_from_text(*pd, value);
    } catch (const std::exception& e) {
      std::cerr << "--set " << s << ": param '" << param << "' of node '" << node << "' is "
                << to_string(pd->type) << ": " << e.what() << "\n";
      ok = false;
    }
  }
  return ok;
}

int run(const RunArgs& a) {
  auto loaded = load_graph(a.graph);
  if (!loaded.problems.empty()) {
    print_problems(loaded.problems);
    return 2;
  }
  Graph g = std::move(loaded.graph);
  if (!apply_sets(g, a.sets, a.graph)) return 2;
  auto problems = g.validate();
  if (!problems.empty()) {
    print_problems(problems);
    std::cerr << a.graph << ": " << problems.size() << " problem(s); nothing was run\n";
    return 2;
  }
  // The graph's own "run" section gives the defaults; flags override each field.
  RunOptions opts = run_options_of(g);
  if (a.threads > 0) opts.threads = a.threads;
  if (a.simulated && a.realtime) {
    std::cerr << "run: --realtime and --simulated exclude each other\n";
    return 2;
  }
  if (a.live) opts.live = true;
  if ((a.simulated || a.realtime || a.duration > 0) && !opts.live) {
    std::cerr << "run: --realtime, --simulated and --duration need --live (or a graph whose "
                 "\"run\" section has \"live\": true)\n";
    return 2;
  }
  if (a.simulated) opts.clock = ClockKind::Simulated;
  if (a.realtime) opts.clock = ClockKind::Realtime;
  if (a.duration > 0) opts.duration_s = a.duration;
  if (!a.out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) {
      std::cerr << "--out " << a.out << ": cannot create the folder: " << ec.message() << "\n";
      return 2;
    }
    opts.out_dir = std::filesystem::absolute(a.out);
  }
  const bool tty = isatty(STDERR_FILENO);
  if (opts.live) {
    opts.progress_interval = std::chrono::milliseconds(1000);
    opts.on_progress = print_live_status;
  } else if (tty) {
    opts.on_progress = [](const std::vector<NodeReport>& rs) {
      std::size_t done = 0, running = 0;
      std::uint64_t msgs = 0;
      std::string active;
      for (const auto& r : rs) {
        if (r.state == NodeState::Done || r.state == NodeState::Warning) ++done;
        if (r.state == NodeState::Running) {
          ++running;
          if (active.size() < 40) active += (active.empty() ? "" : ",") + r.id;
        }
        msgs += r.messages_out;
      }
      std::fprintf(stderr, "\r[cathflow] %zu/%zu nodes done, %zu running (%s), %llu messages   ",
                   done, rs.size(), running, active.c_str(), static_cast<unsigned long long>(msgs));
      std::fflush(stderr);
    };
  }

  std::unique_ptr<Executor> ex;
  try {
    ex = std::make_unique<Executor>(g, opts);
  } catch (const GraphInvalid& e) {
    print_problems(e.problems());
    return 2;
  }

  // SIGINT/SIGTERM: a dedicated thread waits for them and asks the executor to stop cleanly.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::atomic<bool> finished{false};
  std::atomic<int> got_signal{0};
  std::thread sig_thread([&] {
    while (!finished) {
      timespec ts{0, 100'000'000};
      const int s = sigtimedwait(&set, nullptr, &ts);
      if (s > 0) {
        got_signal = s;
        ex->stop();
      }
    }
  });

  RunResult res = ex->run();
  finished = true;
  sig_thread.join();
  if (tty && !opts.live) std::fprintf(stderr, "\n");

  if (!a.report.empty()) {
    try {
      json rep = res.to_json();
      rep["graph"] = a.graph;
      if (got_signal) rep["signal"] = got_signal.load();
      write_file_atomic(a.report, rep.dump(2) + "\n");
    } catch (const std::exception& e) {
      std::cerr << "--report: " << e.what() << "\n";
    }
  }
  switch (res.status) {
    case RunStatus::Ok: {
      std::cerr << a.graph << ": ok in " << static_cast<long long>(res.wall_ms) << " ms\n";
      for (const auto& n : res.nodes)
        if (n.state == NodeState::Warning)
          std::cerr << "  warning: node '" << n.id << "': " << n.message << "\n";
      return 0;
    }
    case RunStatus::Invalid:
      print_problems(res.problems);
      std::cerr << a.graph << ": nothing was run\n";
      return 2;
    case RunStatus::Error:
      std::cerr << a.graph << ": " << res.message << "\n";
      return 3;
    case RunStatus::Stopped:
      std::cerr << a.graph << ": stopped on request; outputs flushed\n";
      return opts.live ? 0 : 4;  // SIGINT is how a live run normally ends
  }
  return 3;
}

Action setup_list_nodes(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("list-nodes", "List every registered node type with its ports and params");
  auto as_json = std::make_shared<bool>(false);
  cmd->add_flag("--json", *as_json,
                "print a JSON array (type, category, version, doc, inputs, outputs, params)");
  return {cmd, [as_json] { return list_nodes(*as_json); }};
}
CATHFLOW_CLI_COMMAND(setup_list_nodes);

Action setup_validate(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "validate", "Check a graph file: exit 0 if valid, 2 with one message per problem");
  auto file = std::make_shared<std::string>();
  cmd->add_option("GRAPH", *file, "graph file (JSON)")->required();
  return {cmd, [file] { return validate(*file); }};
}
CATHFLOW_CLI_COMMAND(setup_validate);

Action setup_dot(CLI::App& app) {
  auto* cmd = app.add_subcommand("dot", "Print the graph as Graphviz text");
  auto file = std::make_shared<std::string>();
  cmd->add_option("GRAPH", *file, "graph file (JSON)")->required();
  return {cmd, [file] { return dot(*file); }};
}
CATHFLOW_CLI_COMMAND(setup_dot);

Action setup_run(CLI::App& app) {
  auto* cmd = app.add_subcommand("run", "Run a graph headless");
  auto a = std::make_shared<RunArgs>();
  cmd->add_option("GRAPH", a->graph, "graph file (JSON)")->required();
  cmd->add_option("--set", a->sets, "override a param: NODE.PARAM=VALUE (repeatable)");
  cmd->add_option("--out", a->out, "output folder for the nodes' files");
  cmd->add_option("--report", a->report, "write a JSON run report here");
  cmd->add_option("--threads", a->threads, "worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024));
  cmd->add_flag("--live", a->live,
                "live run: sources run until they end, SIGINT/SIGTERM or --duration");
  cmd->add_option("--duration", a->duration,
                  "live runs: stop after this many seconds of run-clock time")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--realtime", a->realtime, "live runs: pace sources by their timestamps (default)");
  cmd->add_flag("--simulated", a->simulated,
                "live runs: as fast as possible, in timestamp order, deterministically");
  return {cmd, [a] { return run(*a); }};
}
CATHFLOW_CLI_COMMAND(setup_run);

}  // namespace
}  // namespace cathflow::cli
