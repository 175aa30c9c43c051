// cathflow/editor/document.cpp — the editor's document: edits checked by core, undo/redo as a
// stack of graph snapshots (a graph of 500 nodes copies in well under a millisecond, and a
// snapshot cannot drift from the model the way hand-written inverse operations can).
#include "editor/document.hpp"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>

namespace cathflow::editor {

std::optional<Point> node_pos(const NodeInstance& n) {
  if (!n.ui.is_object()) return std::nullopt;
  auto it = n.ui.find("pos");
  if (it == n.ui.end() || !it->is_array() || it->size() != 2 || !(*it)[0].is_number() ||
      !(*it)[1].is_number())
    return std::nullopt;
  return Point{(*it)[0].get<float>(), (*it)[1].get<float>()};
}

void set_node_pos(NodeInstance& n, Point p) {
  if (!n.ui.is_object()) n.ui = json::object();
  // Whole canvas units keep saved files short and diffs quiet.
  n.ui["pos"] =
      json::array({static_cast<long>(std::lround(p.x)), static_cast<long>(std::lround(p.y))});
}

Document::Document() {
  reset();
}

void Document::reset() {
  graph_ = Graph();
  file_.clear();
  undo_.clear();
  redo_.clear();
  direct_.reset();
  load_problems_.clear();
  state_id_ = saved_state_id_ = next_state_id_++;
  changed();
}

EditResult Document::open(const std::filesystem::path& file, std::vector<Problem>* problems) {
  LoadResult r = load_graph(file);
  if (!r.ok() && r.graph.nodes().empty()) {
    std::string msg;
    for (const auto& p : r.problems) msg += (msg.empty() ? "" : "\n") + p.str();
    return EditResult::refused(msg.empty() ? file.string() + ": nothing to load" : msg);
  }
  graph_ = std::move(r.graph);
  file_ = file;
  undo_.clear();
  redo_.clear();
  direct_.reset();
  load_problems_ = r.problems;
  if (problems) *problems = r.problems;
  // Graphs written by hand or by the CLI may lack positions: lay those nodes out.
  const bool any_missing = std::any_of(graph_.nodes().begin(), graph_.nodes().end(),
                                       [](const NodeInstance& n) { return !node_pos(n); });
  state_id_ = next_state_id_++;
  if (any_missing) {
    auto_layout(true);
    undo_.clear();  // the layout is part of opening, not an edit to undo
  }
  saved_state_id_ = state_id_;
  changed();
  return {};
}

EditResult Document::open_text(const std::string& text, const std::filesystem::path& file_name) {
  LoadResult r = graph_from_json_text(text, file_name);
  if (!r.ok() && r.graph.nodes().empty()) {
    std::string msg;
    for (const auto& p : r.problems) msg += (msg.empty() ? "" : "\n") + p.str();
    return EditResult::refused(msg);
  }
  graph_ = std::move(r.graph);
  file_ = file_name;
  undo_.clear();
  redo_.clear();
  direct_.reset();
  load_problems_ = r.problems;
  state_id_ = next_state_id_++;
  saved_state_id_ = 0;  // recovered work is unsaved
  changed();
  return {};
}

EditResult Document::save() {
  if (file_.empty()) return EditResult::refused("the graph has no file yet: use Save As");
  try {
    save_graph(graph_, file_);
  } catch (const std::exception& e) {
    return EditResult::refused(e.what());
  }
  saved_state_id_ = state_id_;
  return {};
}

EditResult Document::save_as(const std::filesystem::path& file) {
  if (file.empty()) return EditResult::refused("no file name given");
  namespace fs = std::filesystem;
  const auto old_file = file_;
  const Graph before = graph_;
  std::error_code ec;
  const fs::path old_base =
      graph_.base_dir().empty() ? fs::current_path(ec) : fs::absolute(graph_.base_dir(), ec);
  const fs::path new_base = fs::absolute(file, ec).parent_path();
  // The CLI resolves relative params against the file's folder. A relative path param that
  // names an existing file or folder from the old folder (and not from the new one) is
  // rewritten so it keeps naming it; output paths (which do not exist yet) are left alone.
  int rebased = 0;
  if (old_base.lexically_normal() != new_base.lexically_normal()) {
    for (auto& n : graph_.nodes()) {
      const NodeDecl* d = NodeRegistry::instance().find(n.type);
      if (!d) continue;
      for (const auto& p : d->params) {
        if (p.type != ParamType::Path) continue;
        const json& v = n.params.contains(p.name) ? n.params[p.name] : p.default_value;
        if (!v.is_string() || v.get<std::string>().empty()) continue;
        const fs::path rel = v.get<std::string>();
        if (rel.is_absolute() || !fs::exists(old_base / rel, ec) || fs::exists(new_base / rel, ec))
          continue;
        n.params[p.name] = (old_base / rel)
                               .lexically_normal()
                               .lexically_relative(new_base.lexically_normal())
                               .string();
        ++rebased;
      }
    }
  }
  graph_.set_file(file);
  graph_.set_base_dir(new_base);
  file_ = file;
  EditResult r = save();
  if (!r) {
    graph_ = before;
    file_ = old_file;
    return r;
  }
  if (rebased > 0)
    r.message = std::to_string(rebased) + " relative path param(s) rewritten for the new folder";
  return r;
}

std::string Document::title() const {
  std::string t = file_.empty() ? std::string("untitled") : file_.filename().string();
  return dirty() ? t + " *" : t;
}

EditResult Document::refuse_if_locked() const {
  if (locked_) return EditResult::refused("the graph is locked (procedure mode): edits are off");
  return {};
}

void Document::changed() {
  ++revision_;
}

void Document::push_undo(std::string label, std::string gesture) {
  if (!gesture.empty() && !undo_.empty() && undo_.back().gesture == gesture && redo_.empty()) {
    // Same gesture (one slider drag): keep the state before the gesture began.
    state_id_ = next_state_id_++;
    changed();
    return;
  }
  undo_.push_back(Snapshot{graph_, state_id_, std::move(label), std::move(gesture)});
  if (undo_.size() > kMaxUndo) undo_.erase(undo_.begin());
  redo_.clear();
  state_id_ = next_state_id_++;
  changed();
}

bool Document::undo() {
  if (undo_.empty() || locked_) return false;
  redo_.push_back(Snapshot{graph_, state_id_, undo_.back().label, {}});
  graph_ = std::move(undo_.back().graph);
  state_id_ = undo_.back().state_id;
  undo_.pop_back();
  changed();
  return true;
}

bool Document::redo() {
  if (redo_.empty() || locked_) return false;
  undo_.push_back(Snapshot{graph_, state_id_, redo_.back().label, {}});
  graph_ = std::move(redo_.back().graph);
  state_id_ = redo_.back().state_id;
  redo_.pop_back();
  changed();
  return true;
}

void Document::begin_direct_edit() {
  if (locked_) return;
  direct_ = Snapshot{graph_, state_id_, {}, {}};
}

void Document::end_direct_edit(const std::string& label) {
  if (!direct_) return;
  Snapshot before = std::move(*direct_);
  direct_.reset();
  if (graph_to_json(before.graph) == graph_to_json(graph_)) return;
  before.label = label;
  undo_.push_back(std::move(before));
  if (undo_.size() > kMaxUndo) undo_.erase(undo_.begin());
  redo_.clear();
  state_id_ = next_state_id_++;
  changed();
}

// --- edits -------------------------------------------------------------------------------------

namespace {
std::string id_base_for(const std::string& type) {
  std::string name = type.substr(type.find('.') == std::string::npos ? 0 : type.find('.') + 1);
  std::string out;
  for (std::size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    if (std::isupper(static_cast<unsigned char>(c))) {
      if (i > 0 && !out.empty() && out.back() != '_') out += '_';
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    } else if (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') {
      out += c;
    }
  }
  return out.empty() ? "node" : out;
}
}  // namespace

EditResult Document::add_node(const std::string& type, Point pos, const std::string& id,
                              std::string* new_id) {
  if (auto r = refuse_if_locked(); !r) return r;
  const NodeDecl* decl = NodeRegistry::instance().find(type);
  if (!decl) {
    std::string msg = "unknown node type '" + type + "'";
    auto near = NodeRegistry::instance().closest(type);
    if (!near.empty()) {
      msg += "; closest:";
      for (auto& n : near) msg += " " + n;
    }
    return EditResult::refused(msg);
  }
  const std::string nid = id.empty() ? graph_.unique_id(id_base_for(type)) : id;
  Graph before = graph_;
  try {
    NodeInstance& n = graph_.add_node(nid, type);
    set_node_pos(n, pos);
  } catch (const std::exception& e) {
    graph_ = std::move(before);
    return EditResult::refused(e.what());
  }
  std::swap(before, graph_);
  push_undo("add " + nid);
  graph_ = std::move(before);
  if (new_id) *new_id = nid;
  return {};
}

EditResult Document::remove_nodes(const std::vector<std::string>& ids) {
  if (auto r = refuse_if_locked(); !r) return r;
  std::vector<std::string> present;
  for (const auto& id : ids)
    if (graph_.find_node(id)) present.push_back(id);
  if (present.empty()) return EditResult::refused("no such node to delete");
  push_undo(present.size() == 1 ? "delete " + present[0]
                                : "delete " + std::to_string(present.size()) + " nodes");
  for (const auto& id : present) graph_.remove_node(id);
  return {};
}

EditResult Document::rename_node(const std::string& id, const std::string& new_id) {
  if (auto r = refuse_if_locked(); !r) return r;
  if (!graph_.find_node(id)) return EditResult::refused("no node '" + id + "'");
  if (id == new_id) return {};
  // Let core judge the id: try it on a scratch graph.
  try {
    Graph probe;
    probe.add_node(new_id, "core.Sink");
  } catch (const std::exception& e) {
    return EditResult::refused(e.what());
  }
  if (graph_.find_node(new_id)) return EditResult::refused("duplicate node id '" + new_id + "'");
  push_undo("rename " + id + " to " + new_id);
  graph_.find_node(id)->id = new_id;
  for (auto& l : graph_.links()) {
    if (l.from.node == id) l.from.node = new_id;
    if (l.to.node == id) l.to.node = new_id;
  }
  return {};
}

EditResult Document::move_nodes(const std::vector<std::pair<std::string, Point>>& positions) {
  if (auto r = refuse_if_locked(); !r) return r;
  for (const auto& [id, p] : positions)
    if (!graph_.find_node(id)) return EditResult::refused("no node '" + id + "'");
  push_undo(positions.size() == 1 ? "move " + positions[0].first : "move nodes");
  for (const auto& [id, p] : positions) set_node_pos(*graph_.find_node(id), p);
  return {};
}

EditResult Document::add_link(const PortRef& from, const PortRef& to) {
  if (auto r = refuse_if_locked(); !r) return r;
  ConnectCheck c = graph_.can_connect(from, to);
  if (!c) return EditResult::refused(c.reason);
  push_undo("link " + from.str() + " -> " + to.str());
  graph_.add_link(from, to);
  return {};
}

EditResult Document::remove_link(const PortRef& from, const PortRef& to) {
  if (auto r = refuse_if_locked(); !r) return r;
  const bool present = std::any_of(graph_.links().begin(), graph_.links().end(),
                                   [&](const Link& l) { return l.from == from && l.to == to; });
  if (!present) return EditResult::refused("no link " + from.str() + " -> " + to.str());
  push_undo("unlink " + from.str() + " -> " + to.str());
  graph_.remove_link(from, to);
  return {};
}

EditResult Document::set_param(const std::string& node, const std::string& param, const json& value,
                               const std::string& gesture) {
  if (auto r = refuse_if_locked(); !r) return r;
  const NodeInstance* n = graph_.find_node(node);
  if (!n) return EditResult::refused("no node '" + node + "'");
  const NodeDecl* decl = NodeRegistry::instance().find(n->type);
  if (!decl) return EditResult::refused("node '" + node + "' has unknown type '" + n->type + "'");
  const ParamDecl* pd = decl->find_param(param);
  if (!pd) {
    std::string names;
    for (const auto& p : decl->params) names += (names.empty() ? "" : ", ") + p.name;
    return EditResult::refused("node '" + node + "' (" + n->type + ") has no param '" + param +
                               "'; params are: " + (names.empty() ? "(none)" : names));
  }
  if (std::string err = check_param_value(*pd, value); !err.empty())
    return EditResult::refused("node '" + node + "' param '" + param + "': " + err);
  if (n->params.contains(param) && n->params[param] == value) return {};
  push_undo("set " + node + "." + param, gesture);
  graph_.set_param(node, param, value);
  return {};
}

EditResult Document::reset_param(const std::string& node, const std::string& param) {
  if (auto r = refuse_if_locked(); !r) return r;
  NodeInstance* n = graph_.find_node(node);
  if (!n) return EditResult::refused("no node '" + node + "'");
  if (!n->params.contains(param)) return {};
  push_undo("reset " + node + "." + param);
  graph_.find_node(node)->params.erase(param);
  return {};
}

std::string Document::copy(const std::vector<std::string>& ids) const {
  std::set<std::string> chosen(ids.begin(), ids.end());
  Graph sub;
  for (const auto& n : graph_.nodes()) {
    if (!chosen.count(n.id)) continue;
    NodeInstance& c = sub.add_node(n.id, n.type, n.params);
    c.ui = n.ui;
    c.doc = n.doc;
  }
  for (const auto& l : graph_.links())
    if (chosen.count(l.from.node) && chosen.count(l.to.node)) sub.links().push_back(l);
  return graph_to_json_text(sub);
}

EditResult Document::paste(const std::string& text, Point offset,
                           std::vector<std::string>* new_ids) {
  if (auto r = refuse_if_locked(); !r) return r;
  LoadResult r = graph_from_json_text(text, "clipboard");
  if (r.graph.nodes().empty()) {
    std::string msg = "the clipboard holds no cathflow graph nodes";
    if (!r.problems.empty()) msg += ": " + r.problems.front().str();
    return EditResult::refused(msg);
  }
  push_undo("paste " + std::to_string(r.graph.nodes().size()) + " nodes");
  std::map<std::string, std::string> renamed;
  std::vector<std::string> added;
  for (const auto& n : r.graph.nodes()) {
    const std::string nid = graph_.unique_id(n.id);
    NodeInstance& c = graph_.add_node(nid, n.type, n.params);
    c.ui = n.ui;
    c.doc = n.doc;
    const Point p = node_pos(n).value_or(Point{0, 0});
    set_node_pos(c, {p.x + offset.x, p.y + offset.y});
    renamed[n.id] = nid;
    added.push_back(nid);
  }
  for (const auto& l : r.graph.links()) {
    PortRef from{renamed[l.from.node], l.from.port}, to{renamed[l.to.node], l.to.port};
    if (graph_.can_connect(from, to)) {
      Link& nl = graph_.add_link(from, to);
      nl.policy = l.policy;
      nl.capacity = l.capacity;
    }
  }
  if (new_ids) *new_ids = added;
  return {};
}

EditResult Document::duplicate(const std::vector<std::string>& ids,
                               std::vector<std::string>* new_ids) {
  if (ids.empty()) return EditResult::refused("nothing selected to duplicate");
  EditResult r = paste(copy(ids), {30, 30}, new_ids);
  if (r && !undo_.empty()) undo_.back().label = "duplicate";
  return r;
}

EditResult Document::auto_layout(bool only_missing) {
  if (auto r = refuse_if_locked(); !r) return r;
  const auto& nodes = graph_.nodes();
  if (nodes.empty()) return {};
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < nodes.size(); ++i) index[nodes[i].id] = i;
  // Longest-path depth (Kahn's order; links to unknown nodes are ignored).
  std::vector<int> depth(nodes.size(), 0), indeg(nodes.size(), 0);
  std::vector<std::vector<std::size_t>> succ(nodes.size()), pred(nodes.size());
  for (const auto& l : graph_.links()) {
    auto a = index.find(l.from.node), b = index.find(l.to.node);
    if (a == index.end() || b == index.end()) continue;
    succ[a->second].push_back(b->second);
    pred[b->second].push_back(a->second);
    ++indeg[b->second];
  }
  std::vector<std::size_t> order, ready;
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (indeg[i] == 0) ready.push_back(i);
  while (!ready.empty()) {
    std::size_t i = ready.front();
    ready.erase(ready.begin());
    order.push_back(i);
    for (auto s : succ[i]) {
      depth[s] = std::max(depth[s], depth[i] + 1);
      if (--indeg[s] == 0) ready.push_back(s);
    }
  }
  for (std::size_t i = 0; i < nodes.size(); ++i)  // cycles (invalid graphs): put them last
    if (std::find(order.begin(), order.end(), i) == order.end()) order.push_back(i);
  int max_depth = 0;
  for (int d : depth) max_depth = std::max(max_depth, d);
  // Columns; within a column, order by the mean row of predecessors (fewer crossings).
  std::vector<std::vector<std::size_t>> columns(static_cast<std::size_t>(max_depth) + 1);
  for (auto i : order) columns[static_cast<std::size_t>(depth[i])].push_back(i);
  std::vector<float> row_of(nodes.size(), 0);
  for (auto& col : columns) {
    std::vector<std::pair<float, std::size_t>> keyed;
    for (std::size_t k = 0; k < col.size(); ++k) {
      const auto i = col[k];
      float key = static_cast<float>(k);
      if (!pred[i].empty()) {
        key = 0;
        for (auto p : pred[i]) key += row_of[p];
        key /= static_cast<float>(pred[i].size());
      }
      keyed.push_back({key, i});
    }
    std::stable_sort(keyed.begin(), keyed.end(),
                     [](auto& a, auto& b) { return a.first < b.first; });
    for (std::size_t k = 0; k < keyed.size(); ++k) {
      col[k] = keyed[k].second;
      row_of[col[k]] = static_cast<float>(k);
    }
  }
  // Placement; with only_missing, new nodes go below what is already placed.
  float y0 = 40;
  if (only_missing) {
    for (const auto& n : nodes)
      if (auto p = node_pos(n)) y0 = std::max(y0, p->y + 160);
  }
  std::vector<std::pair<std::string, Point>> placed;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    float y = y0;
    for (auto i : columns[c]) {
      const NodeDecl* d = NodeRegistry::instance().find(nodes[i].type);
      const float h = d ? NodeGeometry::height(d->inputs.size(), d->outputs.size())
                        : NodeGeometry::height(1, 1);
      if (!only_missing || !node_pos(nodes[i]))
        placed.push_back({nodes[i].id, Point{40 + static_cast<float>(c) * 260, y}});
      y += h + 40;
    }
  }
  if (placed.empty()) return {};
  push_undo("auto layout");
  for (const auto& [id, p] : placed) set_node_pos(*graph_.find_node(id), p);
  return {};
}

}  // namespace cathflow::editor
