// Graph files: parsing with every structural problem reported, version upgrades, a diff-friendly
// stable serialisation (one line per node and per link), and atomic saving.
#include "core/graph/graph_io.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

namespace cathflow {

namespace {

std::string kind(const json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "a number " + v.dump();
  if (v.is_string()) return "a string " + v.dump();
  if (v.is_array()) return "an array";
  return "an object";
}

// Line and column of a byte offset, for JSON syntax errors.
std::pair<int, int> line_col(const std::string& text, std::size_t byte) {
  int line = 1, col = 1;
  for (std::size_t i = 0; i < text.size() && i + 1 < byte; ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

void upgrade_v0(json& j) {
  // Version 0 (the prototype format): nodes had "name", "kind" and "pos"; links were "edges"
  // with "src" and "dst".
  if (j.contains("nodes") && j["nodes"].is_array()) {
    for (auto& n : j["nodes"]) {
      if (!n.is_object()) continue;
      json m = json::object();
      if (n.contains("name")) m["id"] = n["name"];
      if (n.contains("kind")) m["type"] = n["kind"];
      m["params"] = n.contains("params") ? n["params"] : json::object();
      if (n.contains("pos")) m["ui"] = json{{"pos", n["pos"]}};
      for (auto it = n.begin(); it != n.end(); ++it)
        if (it.key() != "name" && it.key() != "kind" && it.key() != "params" && it.key() != "pos")
          m[it.key()] = it.value();
      n = std::move(m);
    }
  }
  if (j.contains("edges")) {
    json links = json::array();
    if (j["edges"].is_array())
      for (auto& e : j["edges"]) {
        if (!e.is_object()) {
          links.push_back(e);
          continue;
        }
        json l = json::object();
        if (e.contains("src")) l["from"] = e["src"];
        if (e.contains("dst")) l["to"] = e["dst"];
        links.push_back(std::move(l));
      }
    j.erase("edges");
    j["links"] = std::move(links);
  }
  j["version"] = 1;
}

// Compact JSON with a space after ':' and ',' — one node or link per line stays readable.
void dump_compact(const json& v, std::string& out) {
  if (v.is_object()) {
    out += '{';
    bool first = true;
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (!first) out += ", ";
      first = false;
      out += json(it.key()).dump();
      out += ": ";
      dump_compact(it.value(), out);
    }
    out += '}';
  } else if (v.is_array()) {
    out += '[';
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i) out += ", ";
      dump_compact(v[i], out);
    }
    out += ']';
  } else {
    out += v.dump();
  }
}

const std::set<std::string> kTopKeys = {"format", "version", "doc", "run",
                                        "nodes",  "links",   "ui",  "meta"};
const std::set<std::string> kRunKeys = {"live", "clock", "duration_s", "threads"};
const std::set<std::string> kNodeKeys = {"id", "type", "params", "ui", "doc"};
const std::set<std::string> kLinkKeys = {"from", "to", "policy", "capacity"};

std::string key_list(const std::set<std::string>& keys, std::initializer_list<const char*> order) {
  std::string r;
  for (const char* k : order)
    if (keys.count(k)) r += (r.empty() ? "" : ", ") + std::string(k);
  return r;
}

}  // namespace

const std::vector<UpgradeStep>& graph_upgrade_steps() {
  static const std::vector<UpgradeStep> steps = {
      {0, "nodes: name/kind/pos -> id/type/ui.pos; edges {src,dst} -> links {from,to}", upgrade_v0},
  };
  return steps;
}

LoadResult graph_from_json_text(const std::string& text, const std::filesystem::path& file) {
  LoadResult r;
  const std::string fname = file.string();
  r.graph.set_file(file);
  auto add = [&](std::string path, std::string msg, std::string node = {}, std::string item = {}) {
    r.problems.push_back(
        Problem{fname, std::move(path), std::move(node), std::move(item), std::move(msg)});
  };

  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    auto [line, col] = line_col(text, e.byte);
    std::string what = e.what();
    if (auto p = what.find("syntax error"); p != std::string::npos) what = what.substr(p);
    add("", "JSON syntax error at line " + std::to_string(line) + ", column " +
                std::to_string(col) + ": " + what);
    return r;
  } catch (const json::exception& e) {
    // e.g. out_of_range 406: a number too large for a double (found by tests/fuzz/graph).
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    add("", "invalid JSON: " + what);
    return r;
  }
  if (!j.is_object()) {
    add("", "expected a JSON object with format, version, nodes and links, found " + kind(j));
    return r;
  }
  if (!j.contains("format")) {
    add("/format", "missing \"format\": expected \"cathflow-graph\"");
  } else if (!j["format"].is_string() || j["format"] != "cathflow-graph") {
    add("/format", "expected \"cathflow-graph\", found " + kind(j["format"]));
  }
  if (!j.contains("version")) {
    add("/version", "missing \"version\": expected an integer (this cathflow writes version " +
                        std::to_string(Graph::kFormatVersion) + ")");
    return r;
  }
  if (!j["version"].is_number_integer()) {
    add("/version", "expected an integer, found " + kind(j["version"]));
    return r;
  }
  const int version = j["version"].get<int>();
  r.file_version = version;
  if (version > Graph::kFormatVersion) {
    add("/version",
        "format version " + std::to_string(version) + " is newer than this cathflow supports (" +
            std::to_string(Graph::kFormatVersion) + "); use a newer cathflow to open this file");
    return r;
  }
  if (version < 0) {
    add("/version", "expected a version between 0 and " + std::to_string(Graph::kFormatVersion) +
                        ", found " + std::to_string(version));
    return r;
  }
  for (int v = version; v < Graph::kFormatVersion; ++v) {
    bool applied = false;
    for (const auto& step : graph_upgrade_steps())
      if (step.from_version == v) {
        step.apply(j);
        applied = true;
      }
    if (!applied) {
      add("/version", "no upgrade step from version " + std::to_string(v));
      return r;
    }
  }

  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!kTopKeys.count(it.key()))
      add("/" + it.key(), "unknown top-level key '" + it.key() + "'; keys are: " +
                              key_list(kTopKeys, {"format", "version", "doc", "run", "nodes",
                                                  "links", "ui", "meta"}));
    else if (it.key() == "doc" || it.key() == "ui" || it.key() == "meta")
      r.graph.extra()[it.key()] = it.value();
  }
  // "run": how the graph runs by default (command-line flags override each field).
  if (j.contains("run")) {
    const json& run = j["run"];
    const std::size_t before = r.problems.size();
    if (!run.is_object()) {
      add("/run", "run: expected an object {live, clock, duration_s, threads}, found " + kind(run));
    } else {
      for (auto it = run.begin(); it != run.end(); ++it) {
        const std::string at = "/run/" + it.key();
        const json& v = it.value();
        if (!kRunKeys.count(it.key()))
          add(at, "run: unknown key '" + it.key() + "'; keys are: " +
                      key_list(kRunKeys, {"live", "clock", "duration_s", "threads"}));
        else if (it.key() == "live" && !v.is_boolean())
          add(at, "run.live: expected true or false, found " + kind(v));
        else if (it.key() == "clock" && !(v.is_string() && (v == "realtime" || v == "simulated")))
          add(at, "run.clock: expected \"realtime\" or \"simulated\", found " + v.dump());
        else if (it.key() == "duration_s" && !(v.is_number() && v.get<double>() >= 0))
          add(at, "run.duration_s: expected a number of seconds >= 0, found " + v.dump());
        else if (it.key() == "threads" && !(v.is_number_integer() && v.get<int>() >= 0))
          add(at, "run.threads: expected an integer >= 0, found " + v.dump());
      }
      if (r.problems.size() == before && (run.contains("clock") || run.contains("duration_s")) &&
          !run.value("live", false))
        add("/run", "run: clock and duration_s apply to live runs only; add \"live\": true");
    }
    if (r.problems.size() == before) r.graph.extra()["run"] = run;
  }

  // Nodes.
  if (!j.contains("nodes")) {
    add("/nodes", "missing \"nodes\": expected an array of nodes");
  } else if (!j["nodes"].is_array()) {
    add("/nodes", "expected an array of nodes, found " + kind(j["nodes"]));
  } else {
    std::map<std::string, int> first_at;
    const auto& nodes = j["nodes"];
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      const std::string at = "/nodes/" + std::to_string(i);
      const json& n = nodes[i];
      if (!n.is_object()) {
        add(at, "expected a node object {\"id\", \"type\", \"params\"}, found " + kind(n));
        continue;
      }
      bool ok = true;
      if (!n.contains("id") || !n["id"].is_string() || n["id"].get<std::string>().empty()) {
        add(at + "/id", n.contains("id") ? "expected a non-empty string id, found " + kind(n["id"])
                                         : "missing node \"id\"");
        ok = false;
      }
      if (!n.contains("type") || !n["type"].is_string()) {
        add(at + "/type",
            n.contains("type")
                ? "expected a node type string such as \"core.Counter\", found " + kind(n["type"])
                : "missing node \"type\"");
        ok = false;
      }
      const std::string id =
          n.contains("id") && n["id"].is_string() ? n["id"].get<std::string>() : "";
      for (auto it = n.begin(); it != n.end(); ++it)
        if (!kNodeKeys.count(it.key()))
          add(at + "/" + it.key(),
              "node '" + id + "': unknown key '" + it.key() +
                  "'; keys are: " + key_list(kNodeKeys, {"id", "type", "params", "ui", "doc"}),
              id);
      if (n.contains("params") && !n["params"].is_object()) {
        add(at + "/params",
            "node '" + id + "': params: expected an object, found " + kind(n["params"]), id);
        ok = false;
      }
      if (n.contains("ui") && !n["ui"].is_object()) {
        add(at + "/ui", "node '" + id + "': ui: expected an object, found " + kind(n["ui"]), id);
        ok = false;
      }
      if (!ok) continue;
      if (auto f = first_at.find(id); f != first_at.end()) {
        add(at + "/id",
            "duplicate node id '" + id + "' (first defined at /nodes/" + std::to_string(f->second) +
                ")",
            id);
        continue;
      }
      first_at[id] = static_cast<int>(i);
      NodeInstance inst;
      inst.id = id;
      inst.type = n["type"].get<std::string>();
      inst.params = n.contains("params") ? n["params"] : json::object();
      inst.ui = n.contains("ui") ? n["ui"] : json::object();
      if (n.contains("doc")) {
        if (n["doc"].is_string())
          inst.doc = n["doc"].get<std::string>();
        else
          add(at + "/doc", "node '" + id + "': doc: expected a string, found " + kind(n["doc"]),
              id);
      }
      inst.json_index = static_cast<int>(i);
      r.graph.nodes().push_back(std::move(inst));
    }
  }

  // Links.
  if (j.contains("links")) {
    if (!j["links"].is_array()) {
      add("/links", "expected an array of links, found " + kind(j["links"]));
    } else {
      const auto& links = j["links"];
      for (std::size_t i = 0; i < links.size(); ++i) {
        const std::string at = "/links/" + std::to_string(i);
        const json& l = links[i];
        if (!l.is_object()) {
          add(at,
              "expected a link object {\"from\": \"node.output\", \"to\": \"node.input\"}, found " +
                  kind(l));
          continue;
        }
        for (auto it = l.begin(); it != l.end(); ++it)
          if (!kLinkKeys.count(it.key()))
            add(at + "/" + it.key(),
                "unknown link key '" + it.key() + "'; keys are: from, to, policy, capacity");
        Link link;
        link.json_index = static_cast<int>(i);
        bool ok = true;
        for (const char* end : {"from", "to"}) {
          if (!l.contains(end)) {
            add(at + "/" + end, std::string("missing \"") + end + "\": expected \"node.port\"");
            ok = false;
            continue;
          }
          if (!l[end].is_string()) {
            add(at + "/" + end, std::string("expected \"node.port\", found ") + kind(l[end]));
            ok = false;
            continue;
          }
          auto ref = PortRef::parse(l[end].get<std::string>());
          if (!ref) {
            add(at + "/" + end, "expected \"node.port\", found " + l[end].dump());
            ok = false;
            continue;
          }
          (std::string(end) == "from" ? link.from : link.to) = *ref;
        }
        if (l.contains("policy")) {
          if (!l["policy"].is_string()) {
            add(at + "/policy",
                "expected one of queue, latest, drop_oldest, found " + kind(l["policy"]));
            ok = false;
          } else {
            link.policy = l["policy"].get<std::string>();
          }
        }
        if (l.contains("capacity")) {
          if (!l["capacity"].is_number_integer() || l["capacity"].get<long long>() < 1 ||
              l["capacity"].get<long long>() > 1000000) {
            add(at + "/capacity",
                "expected a queue capacity between 1 and 1000000, found " + kind(l["capacity"]));
            ok = false;
          } else {
            link.capacity = l["capacity"].get<int>();
          }
        }
        if (ok) r.graph.links().push_back(std::move(link));
      }
    }
  }
  return r;
}

LoadResult load_graph(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    LoadResult r;
    r.graph.set_file(file);
    r.problems.push_back(Problem{file.string(), "", "", "",
                                 std::string("cannot open graph file: ") + std::strerror(errno)});
    return r;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return graph_from_json_text(ss.str(), file);
}

LoadResult load_and_validate(const std::filesystem::path& file) {
  LoadResult r = load_graph(file);
  // A file that could not be parsed far enough to have a meaning gives only its load problems.
  const bool fatal = std::any_of(r.problems.begin(), r.problems.end(), [](const Problem& p) {
    return p.json_path.empty() || p.json_path == "/version" || p.json_path == "/nodes";
  });
  if (!fatal) {
    auto more = r.graph.validate();
    r.problems.insert(r.problems.end(), more.begin(), more.end());
  }
  return r;
}

json graph_to_json(const Graph& g) {
  json j = json::object();
  j["format"] = "cathflow-graph";
  j["version"] = Graph::kFormatVersion;
  if (g.extra().contains("doc")) j["doc"] = g.extra()["doc"];
  if (g.extra().contains("run")) j["run"] = g.extra()["run"];
  json nodes = json::array();
  for (const auto& n : g.nodes()) {
    json o = json::object();
    o["id"] = n.id;
    o["type"] = n.type;
    o["params"] = n.params.is_null() ? json::object() : n.params;
    if (!n.doc.empty()) o["doc"] = n.doc;
    if (n.ui.is_object() && !n.ui.empty()) o["ui"] = n.ui;
    nodes.push_back(std::move(o));
  }
  j["nodes"] = std::move(nodes);
  json links = json::array();
  for (const auto& l : g.links()) {
    json o = json::object();
    o["from"] = l.from.str();
    o["to"] = l.to.str();
    if (l.policy) o["policy"] = *l.policy;
    if (l.capacity) o["capacity"] = *l.capacity;
    links.push_back(std::move(o));
  }
  j["links"] = std::move(links);
  for (const char* k : {"ui", "meta"})
    if (g.extra().contains(k)) j[k] = g.extra()[k];
  return j;
}

std::string graph_to_json_text(const Graph& g) {
  const json j = graph_to_json(g);
  std::string out = "{\n";
  bool first = true;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!first) out += ",\n";
    first = false;
    out += "  " + json(it.key()).dump() + ": ";
    if ((it.key() == "nodes" || it.key() == "links") && it.value().is_array()) {
      if (it.value().empty()) {
        out += "[]";
        continue;
      }
      out += "[\n";
      for (std::size_t i = 0; i < it.value().size(); ++i) {
        out += "    ";
        dump_compact(it.value()[i], out);
        out += i + 1 < it.value().size() ? ",\n" : "\n";
      }
      out += "  ]";
    } else {
      dump_compact(it.value(), out);
    }
  }
  out += "\n}\n";
  return out;
}

void write_file_atomic(const std::filesystem::path& file, const std::string& contents) {
  static std::atomic<unsigned> counter{0};
  const auto dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  const auto tmp = dir / ("." + file.filename().string() + ".tmp." + std::to_string(getpid()) +
                          "." + std::to_string(counter++));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw std::runtime_error(file.string() + ": cannot write (creating a temporary file in " +
                             dir.string() + " failed: " + std::strerror(errno) + ")");
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      throw std::runtime_error(file.string() + ": write failed: " + std::strerror(e) +
                               " (the previous file, if any, is unchanged)");
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(file.string() + ": write failed: " + std::strerror(e) +
                             " (the previous file, if any, is unchanged)");
  }
  if (::rename(tmp.c_str(), file.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(file.string() + ": cannot replace the file: " + std::strerror(e));
  }
}

void save_graph(const Graph& g, const std::filesystem::path& file) {
  write_file_atomic(file, graph_to_json_text(g));
}

}  // namespace cathflow
