// cathflow/core/graph/graph.hpp — the graph model: nodes, links, params, and the rules of what
// is legal. The editor, the JSON loader and the C++ API all go through this model; the view never
// decides legality itself (can_connect() and validate() do).
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/graph/node.hpp"

namespace cathflow {

/// "node.port"
struct PortRef {
  std::string node;
  std::string port;

  static std::optional<PortRef> parse(std::string_view text);  // "a.b" (first '.' splits)
  std::string str() const { return node + "." + port; }
  bool operator==(const PortRef&) const = default;
};

struct NodeInstance {
  std::string id;
  std::string type;
  json params = json::object();  // as given (validated separately)
  json ui = json::object();      // editor data (position ...), kept verbatim
  std::string doc;               // optional note on this node in this graph
  int json_index = -1;           // position in the file's "nodes" array, -1 if made in code
  /// Path params whose relative value resolves against another folder than the graph file's:
  /// values given with `cathflow run --set` resolve against the shell's current directory.
  /// Not saved with the graph.
  std::map<std::string, std::filesystem::path> path_base;
};

struct Link {
  PortRef from;                       // an output
  PortRef to;                         // an input
  std::optional<std::string> policy;  // per-link override: "queue", "latest", "drop_oldest"
  std::optional<int> capacity;        // per-link queue bound (queue and drop_oldest)
  int json_index = -1;
};

/// One problem found by validation or loading: where, what was expected, what was found.
struct Problem {
  std::string file;       // graph file, may be empty for graphs built in code
  std::string json_path;  // JSON pointer, e.g. "/links/3/to"
  std::string node;       // node id when relevant
  std::string item;       // port or param name when relevant
  std::string message;    // the full sentence: expected ..., found ...

  /// "file: /path: message"
  std::string str() const;
};

/// Result of can_connect: ok, or the reason it is refused.
struct ConnectCheck {
  bool ok = false;
  std::string reason;
  explicit operator bool() const { return ok; }
};

class Graph {
 public:
  static constexpr int kFormatVersion = 1;

  // Nodes
  /// Adds a node; throws std::invalid_argument for an empty or duplicate id.
  NodeInstance& add_node(std::string id, std::string type, json params = json::object());
  /// Removes a node and every link touching it. Returns false when there is no such node.
  bool remove_node(std::string_view id);
  NodeInstance* find_node(std::string_view id);
  const NodeInstance* find_node(std::string_view id) const;
  const std::vector<NodeInstance>& nodes() const { return nodes_; }
  std::vector<NodeInstance>& nodes() { return nodes_; }
  /// A fresh id "base", "base_2", "base_3" ... not used by any node.
  std::string unique_id(std::string_view base) const;
  /// Sets one param value (not checked here; validate() checks it).
  void set_param(std::string_view node, std::string_view param, json value);

  // Links
  ConnectCheck can_connect(const PortRef& from, const PortRef& to) const;
  /// Adds a link after can_connect(); throws std::invalid_argument with the reason if refused.
  Link& add_link(const PortRef& from, const PortRef& to);
  Link& add_link(std::string_view from, std::string_view to);
  bool remove_link(const PortRef& from, const PortRef& to);
  const std::vector<Link>& links() const { return links_; }
  std::vector<Link>& links() { return links_; }

  /// Every problem of the graph (empty when valid).
  std::vector<Problem> validate() const;

  /// Graphviz text.
  std::string dump_dot() const;

  // Where the graph came from: relative paths in params resolve against base_dir().
  const std::filesystem::path& file() const { return file_; }
  std::filesystem::path base_dir() const;
  void set_file(std::filesystem::path f) { file_ = std::move(f); }
  void set_base_dir(std::filesystem::path d) { base_dir_ = std::move(d); }

  // Top-level extra fields (e.g. "doc") are kept verbatim through load and save.
  json& extra() { return extra_; }
  const json& extra() const { return extra_; }

 private:
  std::string where(const NodeInstance& n) const;
  std::vector<NodeInstance> nodes_;
  std::vector<Link> links_;
  std::filesystem::path file_;
  std::filesystem::path base_dir_;
  json extra_ = json::object();
};

/// Checks one param value against its declaration; returns an empty string when fine, else
/// "expected ..., found ...".
std::string check_param_value(const ParamDecl& decl, const json& value);

/// Converts a command-line text (`--set node.param=TEXT`) to the JSON value the param's type
/// wants; throws std::invalid_argument with "expected ..., found ..." when it cannot.
json param_value_from_text(const ParamDecl& decl, std::string_view text);

}  // namespace cathflow
