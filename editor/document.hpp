// cathflow/editor/document.hpp — the editor's document: one Graph, its file, a dirty flag and
// undo/redo.
//
// Every edit the editor makes goes through a Document method (add, delete, rename, move, link,
// unlink, param change, paste, layout), which checks legality with core (Graph::can_connect,
// check_param_value), records an undo step (a snapshot of the graph before the edit) and bumps
// the revision. The Document knows nothing about ImGui: tests drive it without a window.
// Positions live in each node's `ui.pos` ([x, y], canvas units), so they are saved with the
// graph exactly as the CLI reads it.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/graph/graph.hpp"
#include "core/graph/graph_io.hpp"

namespace cathflow::editor {

struct Point {
  float x = 0, y = 0;
  bool operator==(const Point&) const = default;
};

/// The node's `ui.pos`, when it has a valid one.
std::optional<Point> node_pos(const NodeInstance& n);
void set_node_pos(NodeInstance& n, Point p);

/// Outcome of an edit: ok, or why it was refused (core's message).
struct EditResult {
  bool ok = true;
  std::string message;
  explicit operator bool() const { return ok; }
  static EditResult refused(std::string m) { return {false, std::move(m)}; }
};

class Document {
 public:
  Document();

  // --- files ------------------------------------------------------------------------------
  /// Opens a graph file. On success the document is replaced (undo history cleared) and the
  /// load problems (if any: parts that could not be loaded) are returned in `problems`; nodes
  /// without positions get an automatic layout. Fails (document unchanged) when the file cannot
  /// be read or parsed or holds nothing loadable.
  EditResult open(const std::filesystem::path& file, std::vector<Problem>* problems = nullptr);
  /// Replaces the document with graph JSON text (recovery files), marked dirty.
  EditResult open_text(const std::string& text, const std::filesystem::path& file_name);
  void reset();  // a new, empty, unnamed document
  /// Atomic save to the current file (throws nothing: refusals carry the reason).
  EditResult save();
  EditResult save_as(const std::filesystem::path& file);
  const std::filesystem::path& file() const { return file_; }
  std::string title() const;  // file name (or "untitled") with a '*' when dirty
  bool dirty() const { return state_id_ != saved_state_id_; }
  /// Load problems of the last open (cleared by the next open).
  const std::vector<Problem>& load_problems() const { return load_problems_; }

  // --- the model --------------------------------------------------------------------------
  const Graph& graph() const { return graph_; }
  /// Increases with every change of the graph (edits, undo, redo, open): views cache on it.
  std::uint64_t revision() const { return revision_; }
  /// Procedure mode: every edit is refused.
  void set_locked(bool locked) { locked_ = locked; }
  bool locked() const { return locked_; }

  // --- edits (each is one undo step) ------------------------------------------------------
  /// Adds a node of a registered type at `pos`; `id` empty = a fresh id from the type's name.
  EditResult add_node(const std::string& type, Point pos, const std::string& id = {},
                      std::string* new_id = nullptr);
  EditResult remove_nodes(const std::vector<std::string>& ids);
  EditResult rename_node(const std::string& id, const std::string& new_id);
  /// Moves to absolute positions (one step for all).
  EditResult move_nodes(const std::vector<std::pair<std::string, Point>>& positions);
  EditResult add_link(const PortRef& from, const PortRef& to);
  EditResult remove_link(const PortRef& from, const PortRef& to);
  /// Sets a param after check_param_value; refused with its message ("expected ..., found ...").
  /// `gesture` non-empty merges consecutive changes with the same gesture key into one undo
  /// step (a slider drag).
  EditResult set_param(const std::string& node, const std::string& param, const json& value,
                       const std::string& gesture = {});
  /// Resets a param to its default (removes it from the node's params).
  EditResult reset_param(const std::string& node, const std::string& param);
  /// The nodes `ids` and the links among them, as graph JSON text (the clipboard format).
  std::string copy(const std::vector<std::string>& ids) const;
  /// Pastes clipboard text: ids made unique, positions shifted by `offset`; the new ids in
  /// `new_ids`.
  EditResult paste(const std::string& text, Point offset,
                   std::vector<std::string>* new_ids = nullptr);
  EditResult duplicate(const std::vector<std::string>& ids, std::vector<std::string>* new_ids);
  /// Layered layout by topological depth (sources left). `only_missing`: place only nodes
  /// without a position.
  EditResult auto_layout(bool only_missing = false);

  // --- undo / redo ------------------------------------------------------------------------
  bool can_undo() const { return !undo_.empty(); }
  bool can_redo() const { return !redo_.empty(); }
  std::string undo_label() const { return undo_.empty() ? "" : undo_.back().label; }
  std::string redo_label() const { return redo_.empty() ? "" : redo_.back().label; }
  bool undo();
  bool redo();
  std::size_t undo_depth() const { return undo_.size(); }

  /// Records the state before an edit that the caller is about to make directly through
  /// `mutable_graph()` (a node drag: positions change every frame, one undo step at the end).
  void begin_direct_edit();
  Graph& mutable_graph() { return graph_; }
  /// Ends a direct edit: pushes the undo step when something changed.
  void end_direct_edit(const std::string& label);

  static constexpr std::size_t kMaxUndo = 500;

 private:
  struct Snapshot {
    Graph graph;
    std::uint64_t state_id = 0;
    std::string label;
    std::string gesture;
  };
  EditResult refuse_if_locked() const;
  void push_undo(std::string label, std::string gesture = {});
  void changed();

  Graph graph_;
  std::filesystem::path file_;
  std::vector<Snapshot> undo_, redo_;
  std::optional<Snapshot> direct_;
  std::vector<Problem> load_problems_;
  std::uint64_t revision_ = 1;
  std::uint64_t next_state_id_ = 1;
  std::uint64_t state_id_ = 0;        // identity of the current graph state
  std::uint64_t saved_state_id_ = 0;  // the state last saved or opened
  bool locked_ = false;
};

/// Layout geometry shared by the canvas and auto layout (canvas units).
struct NodeGeometry {
  static constexpr float kWidth = 200;
  static constexpr float kHeader = 24;
  static constexpr float kTypeRow = 18;
  static constexpr float kRow = 20;
  static constexpr float kFooter = 22;
  static float height(std::size_t inputs, std::size_t outputs) {
    const std::size_t rows = inputs > outputs ? inputs : outputs;
    return kHeader + kTypeRow + kRow * static_cast<float>(rows ? rows : 1) + kFooter;
  }
};

}  // namespace cathflow::editor
