// The graph model and its rules: can_connect() and validate() are the only judges of what is
// legal; the JSON loader, the CLI and the editor all ask them.
#include "core/graph/graph.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace cathflow {

namespace {

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string r;
  for (const auto& s : v) r += (r.empty() ? "" : sep) + s;
  return r;
}

std::string input_names(const NodeDecl& d) {
  std::vector<std::string> v;
  for (auto& i : d.inputs) v.push_back(i.name);
  return v.empty() ? "(none)" : join(v);
}
std::string output_names(const NodeDecl& d) {
  std::vector<std::string> v;
  for (auto& o : d.outputs) v.push_back(o.name);
  return v.empty() ? "(none)" : join(v);
}
std::string param_names(const NodeDecl& d) {
  std::vector<std::string> v;
  for (auto& p : d.params) v.push_back(p.name);
  return v.empty() ? "(none)" : join(v);
}

std::string short_json(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

std::string json_kind(const json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean " + v.dump();
  if (v.is_number_integer()) return "an integer " + v.dump();
  if (v.is_number_float()) return "a number " + v.dump();
  if (v.is_string()) return "a string " + short_json(v);
  if (v.is_array()) return "an array " + short_json(v);
  return "an object " + short_json(v);
}

std::string format_number(double x) {
  std::ostringstream o;
  o << x;
  return o.str();
}

bool valid_id(std::string_view id) {
  if (id.empty()) return false;
  for (char c : id)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

}  // namespace

std::optional<PortRef> PortRef::parse(std::string_view text) {
  const auto dot = text.find('.');
  if (dot == std::string_view::npos || dot == 0 || dot + 1 >= text.size()) return std::nullopt;
  return PortRef{std::string(text.substr(0, dot)), std::string(text.substr(dot + 1))};
}

std::string Problem::str() const {
  std::string r;
  if (!file.empty()) r += file + ": ";
  if (!json_path.empty()) r += json_path + ": ";
  return r + message;
}

// --- nodes -------------------------------------------------------------------------------------

NodeInstance& Graph::add_node(std::string id, std::string type, json params) {
  if (!valid_id(id))
    throw std::invalid_argument("node id '" + id +
                                "' is not valid: expected letters, digits, '_' or '-'");
  if (find_node(id)) throw std::invalid_argument("duplicate node id '" + id + "'");
  NodeInstance n;
  n.id = std::move(id);
  n.type = std::move(type);
  n.params = params.is_null() ? json::object() : std::move(params);
  nodes_.push_back(std::move(n));
  return nodes_.back();
}

bool Graph::remove_node(std::string_view id) {
  auto it = std::find_if(nodes_.begin(), nodes_.end(), [&](auto& n) { return n.id == id; });
  if (it == nodes_.end()) return false;
  nodes_.erase(it);
  std::erase_if(links_, [&](const Link& l) { return l.from.node == id || l.to.node == id; });
  return true;
}

NodeInstance* Graph::find_node(std::string_view id) {
  for (auto& n : nodes_)
    if (n.id == id) return &n;
  return nullptr;
}
const NodeInstance* Graph::find_node(std::string_view id) const {
  for (auto& n : nodes_)
    if (n.id == id) return &n;
  return nullptr;
}

std::string Graph::unique_id(std::string_view base) const {
  std::string b(base.empty() ? "node" : base);
  if (!find_node(b)) return b;
  for (int i = 2;; ++i) {
    std::string c = b + "_" + std::to_string(i);
    if (!find_node(c)) return c;
  }
}

void Graph::set_param(std::string_view node, std::string_view param, json value) {
  NodeInstance* n = find_node(node);
  if (!n) throw std::invalid_argument("no node '" + std::string(node) + "'");
  n->params[std::string(param)] = std::move(value);
}

std::filesystem::path Graph::base_dir() const {
  if (!base_dir_.empty()) return base_dir_;
  if (!file_.empty()) return file_.parent_path();
  return {};
}

// --- links -------------------------------------------------------------------------------------

ConnectCheck Graph::can_connect(const PortRef& from, const PortRef& to) const {
  const NodeInstance* a = find_node(from.node);
  if (!a) return {false, "no node '" + from.node + "'"};
  const NodeInstance* b = find_node(to.node);
  if (!b) return {false, "no node '" + to.node + "'"};
  const NodeDecl* da = NodeRegistry::instance().find(a->type);
  if (!da) return {false, "node '" + a->id + "' has unknown type '" + a->type + "'"};
  const NodeDecl* db = NodeRegistry::instance().find(b->type);
  if (!db) return {false, "node '" + b->id + "' has unknown type '" + b->type + "'"};
  const OutputDecl* out = da->find_output(from.port);
  if (!out) {
    if (da->find_input(from.port))
      return {false, "'" + from.str() + "' is an input; a link starts at an output (outputs are: " +
                         output_names(*da) + ")"};
    return {false, "node '" + a->id + "' has no output '" + from.port +
                       "'; outputs are: " + output_names(*da)};
  }
  const InputDecl* in = db->find_input(to.port);
  if (!in) {
    if (db->find_output(to.port))
      return {false, "'" + to.str() + "' is an output; a link ends at an input (inputs are: " +
                         input_names(*db) + ")"};
    return {false,
            "node '" + b->id + "' has no input '" + to.port + "'; inputs are: " + input_names(*db)};
  }
  if (!PortTypeRegistry::compatible(out->type, in->type))
    return {false, "type mismatch: output '" + from.str() + "' is " + out->type + ", input '" +
                       to.str() + "' expects " + in->type};
  if (from.node == to.node) return {false, "a node cannot link to itself ('" + from.node + "')"};
  for (const auto& l : links_)
    if (l.to == to)
      return {false, "input '" + to.str() + "' already has a link from '" + l.from.str() +
                         "'; an input takes one link"};
  // Would this close a cycle? (is from.node reachable from to.node)
  std::set<std::string> seen;
  std::function<bool(const std::string&)> reaches = [&](const std::string& n) {
    if (n == from.node) return true;
    if (!seen.insert(n).second) return false;
    for (const auto& l : links_)
      if (l.from.node == n && reaches(l.to.node)) return true;
    return false;
  };
  if (reaches(to.node))
    return {false, "link " + from.str() + " -> " + to.str() + " would make a cycle"};
  return {true, {}};
}

Link& Graph::add_link(const PortRef& from, const PortRef& to) {
  const ConnectCheck c = can_connect(from, to);
  if (!c)
    throw std::invalid_argument("cannot link " + from.str() + " -> " + to.str() + ": " + c.reason);
  links_.push_back(Link{from, to, std::nullopt, std::nullopt, -1});
  return links_.back();
}

Link& Graph::add_link(std::string_view from, std::string_view to) {
  auto f = PortRef::parse(from);
  auto t = PortRef::parse(to);
  if (!f)
    throw std::invalid_argument("link source '" + std::string(from) + "': expected 'node.port'");
  if (!t)
    throw std::invalid_argument("link target '" + std::string(to) + "': expected 'node.port'");
  return add_link(*f, *t);
}

bool Graph::remove_link(const PortRef& from, const PortRef& to) {
  const auto n = std::erase_if(links_, [&](const Link& l) { return l.from == from && l.to == to; });
  return n > 0;
}

// --- params ------------------------------------------------------------------------------------

std::string check_param_value(const ParamDecl& d, const json& v) {
  auto range_msg = [&](double x) -> std::string {
    if ((d.min && x < *d.min) || (d.max && x > *d.max)) {
      std::string lo = d.min ? format_number(*d.min) : "-inf";
      std::string hi = d.max ? format_number(*d.max) : "inf";
      return "expected a value in [" + lo + ", " + hi + "]" + (d.unit.empty() ? "" : " " + d.unit) +
             ", found " + format_number(x);
    }
    return {};
  };
  switch (d.type) {
    case ParamType::Bool:
      if (!v.is_boolean()) return "expected a boolean (true or false), found " + json_kind(v);
      return {};
    case ParamType::Int: {
      if (v.is_number_float()) {
        const double x = v.get<double>();
        if (std::floor(x) != x) return "expected an integer, found " + json_kind(v);
        return range_msg(x);
      }
      if (!v.is_number_integer()) return "expected an integer, found " + json_kind(v);
      return range_msg(static_cast<double>(v.get<std::int64_t>()));
    }
    case ParamType::Float: {
      if (!v.is_number()) return "expected a number, found " + json_kind(v);
      const double x = v.get<double>();
      if (!std::isfinite(x)) return "expected a finite number, found " + json_kind(v);
      return range_msg(x);
    }
    case ParamType::String:
      if (!v.is_string()) return "expected a string, found " + json_kind(v);
      return {};
    case ParamType::Path:
      if (!v.is_string()) return "expected a path (a string), found " + json_kind(v);
      return {};
    case ParamType::Enum: {
      if (!v.is_string())
        return "expected one of " + join(d.choices) + " (a string), found " + json_kind(v);
      const auto s = v.get<std::string>();
      if (std::find(d.choices.begin(), d.choices.end(), s) == d.choices.end())
        return "expected one of " + join(d.choices) + ", found \"" + s + "\"";
      return {};
    }
    case ParamType::Vec3: {
      if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
          !v[2].is_number())
        return "expected an array of 3 numbers [x, y, z], found " + json_kind(v);
      for (int i = 0; i < 3; ++i) {
        if (auto m = range_msg(v[i].get<double>()); !m.empty()) return m;
      }
      return {};
    }
  }
  return {};
}

json param_value_from_text(const ParamDecl& d, std::string_view text) {
  const std::string s(text);
  auto fail = [&](const std::string& what) -> json {
    throw std::invalid_argument("expected " + what + ", found '" + s + "'");
  };
  switch (d.type) {
    case ParamType::Bool:
      if (s == "true" || s == "1" || s == "yes" || s == "on") return true;
      if (s == "false" || s == "0" || s == "no" || s == "off") return false;
      return fail("true or false");
    case ParamType::Int: {
      try {
        std::size_t pos = 0;
        const long long x = std::stoll(s, &pos);
        if (pos != s.size()) return fail("an integer");
        return json(static_cast<std::int64_t>(x));
      } catch (const std::logic_error&) {
        return fail("an integer");
      }
    }
    case ParamType::Float: {
      try {
        std::size_t pos = 0;
        const double x = std::stod(s, &pos);
        if (pos != s.size()) return fail("a number");
        return json(x);
      } catch (const std::logic_error&) {
        return fail("a number");
      }
    }
    case ParamType::String:
    case ParamType::Path:
    case ParamType::Enum:
      return json(s);
    case ParamType::Vec3: {
      std::string t = s;
      if (!t.empty() && t.front() == '[') t = t.substr(1);
      if (!t.empty() && t.back() == ']') t.pop_back();
      std::replace(t.begin(), t.end(), ',', ' ');
      std::istringstream in(t);
      double a, b, c;
      std::string rest;
      if (!(in >> a >> b >> c) || (in >> rest)) return fail("three numbers X,Y,Z");
      return json::array({a, b, c});
    }
  }
  return json(s);
}

// --- validation --------------------------------------------------------------------------------

std::string Graph::where(const NodeInstance& n) const {
  return n.json_index >= 0 ? "/nodes/" + std::to_string(n.json_index) : std::string();
}

std::vector<Problem> Graph::validate() const {
  std::vector<Problem> out;
  const std::string file = file_.empty() ? std::string() : file_.string();
  auto add = [&](std::string path, std::string node, std::string item, std::string msg) {
    out.push_back(Problem{file, std::move(path), std::move(node), std::move(item), std::move(msg)});
  };
  auto& reg = NodeRegistry::instance();

  std::map<std::string, const NodeDecl*> decls;
  for (const auto& n : nodes_) {
    const NodeDecl* d = reg.find(n.type);
    decls[n.id] = d;
    const std::string at = where(n);
    if (!valid_id(n.id))
      add(at.empty() ? at : at + "/id", n.id, "",
          "node id '" + n.id + "' is not valid: expected letters, digits, '_' or '-'");
    if (!d) {
      add(at.empty() ? at : at + "/type", n.id, "",
          "node '" + n.id + "': unknown node type '" + n.type +
              "'; closest known types: " + join(reg.closest(n.type)));
      continue;
    }
    if (!n.params.is_object()) {
      add(at.empty() ? at : at + "/params", n.id, "",
          "node '" + n.id + "': params: expected an object, found " + json_kind(n.params));
      continue;
    }
    for (auto it = n.params.begin(); it != n.params.end(); ++it) {
      const std::string ppath = at.empty() ? at : at + "/params/" + it.key();
      const ParamDecl* pd = d->find_param(it.key());
      if (!pd) {
        add(ppath, n.id, it.key(),
            "node '" + n.id + "' (" + n.type + ") has no param '" + it.key() +
                "'; params are: " + param_names(*d));
        continue;
      }
      if (auto m = check_param_value(*pd, it.value()); !m.empty())
        add(ppath, n.id, it.key(), "node '" + n.id + "' param '" + it.key() + "': " + m);
    }
  }

  // Links.
  std::map<std::string, std::size_t> into;  // "node.port" -> link index
  for (std::size_t li = 0; li < links_.size(); ++li) {
    const Link& l = links_[li];
    const std::string at = l.json_index >= 0 ? "/links/" + std::to_string(l.json_index) : "";
    const std::string lname = "link " + l.from.str() + " -> " + l.to.str();
    const NodeInstance* a = find_node(l.from.node);
    const NodeInstance* b = find_node(l.to.node);
    bool ends_ok = true;
    if (!a) {
      add(at.empty() ? at : at + "/from", l.from.node, l.from.port,
          lname + ": no node '" + l.from.node + "'");
      ends_ok = false;
    }
    if (!b) {
      add(at.empty() ? at : at + "/to", l.to.node, l.to.port,
          lname + ": no node '" + l.to.node + "'");
      ends_ok = false;
    }
    if (!ends_ok) continue;
    const NodeDecl* da = decls[a->id];
    const NodeDecl* db = decls[b->id];
    const OutputDecl* out = nullptr;
    const InputDecl* in = nullptr;
    if (da) {
      out = da->find_output(l.from.port);
      if (!out)
        add(at.empty() ? at : at + "/from", a->id, l.from.port,
            da->find_input(l.from.port)
                ? lname + ": '" + l.from.str() + "' is an input; a link starts at an output (" +
                      "outputs are: " + output_names(*da) + ")"
                : "node '" + a->id + "' has no output '" + l.from.port +
                      "'; outputs are: " + output_names(*da));
    }
    if (db) {
      in = db->find_input(l.to.port);
      if (!in)
        add(at.empty() ? at : at + "/to", b->id, l.to.port,
            db->find_output(l.to.port)
                ? lname + ": '" + l.to.str() + "' is an output; a link ends at an input (" +
                      "inputs are: " + input_names(*db) + ")"
                : "node '" + b->id + "' has no input '" + l.to.port +
                      "'; inputs are: " + input_names(*db));
    }
    if (out && in && !PortTypeRegistry::compatible(out->type, in->type))
      add(at, b->id, l.to.port,
          lname + ": type mismatch: output '" + l.from.str() + "' is " + out->type + ", input '" +
              l.to.str() + "' expects " + in->type);
    if (l.from.node == l.to.node) add(at, a->id, "", lname + ": a node cannot link to itself");
    if (l.policy && *l.policy != "queue" && *l.policy != "latest" && *l.policy != "drop_oldest")
      add(at.empty() ? at : at + "/policy", b->id, l.to.port,
          lname + ": policy: expected one of queue, latest, drop_oldest, found \"" + *l.policy +
              "\"");
    const std::string key = l.to.str();
    if (auto it = into.find(key); it != into.end()) {
      const Link& first = links_[it->second];
      const std::string first_at =
          first.json_index >= 0 ? " (/links/" + std::to_string(first.json_index) + ")" : "";
      add(at, b->id, l.to.port,
          lname + ": input '" + key + "' already has a link from '" + first.from.str() + "'" +
              first_at + "; an input takes one link");
    } else {
      into.emplace(key, li);
    }
  }

  // Required inputs.
  for (const auto& n : nodes_) {
    const NodeDecl* d = decls[n.id];
    if (!d) continue;
    for (const auto& in : d->inputs) {
      if (in.optional) continue;
      if (!into.count(n.id + "." + in.name))
        add(where(n), n.id, in.name,
            "node '" + n.id + "' (" + n.type + "): required input '" + in.name + "' (" + in.type +
                ") is not connected");
    }
  }

  // Cycles (DFS with colours; report each cycle once by its node sequence).
  std::map<std::string, std::vector<std::string>> succ;
  for (const auto& l : links_)
    if (find_node(l.from.node) && find_node(l.to.node)) succ[l.from.node].push_back(l.to.node);
  std::map<std::string, int> colour;  // 0 white, 1 grey, 2 black
  std::vector<std::string> stack;
  std::set<std::set<std::string>> reported;
  std::function<void(const std::string&)> dfs = [&](const std::string& u) {
    colour[u] = 1;
    stack.push_back(u);
    for (const auto& v : succ[u]) {
      if (colour[v] == 1) {
        auto it = std::find(stack.begin(), stack.end(), v);
        std::vector<std::string> cyc(it, stack.end());
        std::set<std::string> key(cyc.begin(), cyc.end());
        if (reported.insert(key).second) {
          cyc.push_back(v);
          const NodeInstance* vn = find_node(v);
          add(vn ? where(*vn) : "", v, "",
              "cycle: " + join(cyc, " -> ") + " (graphs must be acyclic)");
        }
      } else if (colour[v] == 0) {
        dfs(v);
      }
    }
    stack.pop_back();
    colour[u] = 2;
  };
  for (const auto& n : nodes_)
    if (colour[n.id] == 0) dfs(n.id);

  return out;
}

// --- Graphviz ----------------------------------------------------------------------------------

std::string Graph::dump_dot() const {
  auto q = [](const std::string& s) {
    std::string r = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') r += '\\';
      r += c;
    }
    return r + "\"";
  };
  std::ostringstream o;
  o << "digraph cathflow {\n  rankdir=LR;\n  node [shape=box, style=rounded, "
       "fontname=\"Helvetica\"];\n";
  for (const auto& n : nodes_) {
    // The label keeps Graphviz's own "\\n" line break, so it is assembled from escaped parts.
    std::string label = q(n.id);
    label.pop_back();
    label += "\\n" + q(n.type).substr(1);
    o << "  " << q(n.id) << " [label=" << label << "];\n";
  }
  for (const auto& l : links_) {
    std::string type;
    if (const auto* a = find_node(l.from.node))
      if (const auto* d = NodeRegistry::instance().find(a->type))
        if (const auto* out = d->find_output(l.from.port)) type = out->type;
    o << "  " << q(l.from.node) << " -> " << q(l.to.node)
      << " [label=" << q(l.from.port + " -> " + l.to.port + (type.empty() ? "" : " (" + type + ")"))
      << (l.policy && *l.policy == "latest" ? ", style=dashed" : "") << "];\n";
  }
  o << "}\n";
  return o.str();
}

}  // namespace cathflow
