// cathflow/editor/canvas.hpp — the node canvas, drawn on an ImDrawList with our own pan/zoom
// transform.
//
// Shows the Document's graph: a grid, nodes (title, category colour, ports coloured by port
// type, state badge and last run time from the latest run), links as Bézier curves, a minimap.
// Edits go through the Document (which asks core whether they are legal): dragging from a port
// makes a link — compatible ports light up while dragging and an incompatible target shows
// core's reason at the cursor; click/box selection, move, delete, duplicate, copy/paste (graph
// JSON), frame-all, automatic layout. Only what is on screen is drawn (culling), and text is
// skipped when it would be too small to read, so hundreds of nodes stay smooth.
//
// Model ids are strings; the canvas never derives ImGui ids from them.
#pragma once

#include <imgui.h>

#include <map>
#include <optional>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/graph/executor.hpp"
#include "editor/document.hpp"

namespace cathflow::editor {

/// Latest run state per node id (empty when nothing has run).
using RunView = std::unordered_map<std::string, NodeReport>;

ImU32 category_color(const std::string& category);
/// The canvas background. The window hosting Canvas::draw must have it as its WindowBg (the
/// canvas does not fill it again: on a software renderer a second full fill costs frames).
constexpr ImU32 kCanvasBackground = IM_COL32(30, 30, 34, 255);
ImU32 port_type_color(const std::string& type);
ImU32 state_color(NodeState s);

class Canvas {
 public:
  /// Draws the canvas filling the rest of the current window and handles its mouse input
  /// (when `interactive`; procedure mode draws without edits).
  void draw(Document& doc, const RunView& run, bool interactive = true);

  // --- view -------------------------------------------------------------------------------
  float zoom() const { return zoom_; }
  Point pan() const { return pan_; }
  void set_view(Point pan, float zoom);
  /// Zooms by `factor` about a screen point (the mouse wheel does this about the cursor).
  void zoom_at(float factor, ImVec2 screen_point);
  void frame_all(const Document& doc);
  void center_on(const Document& doc, const std::string& id);
  Point screen_to_canvas(ImVec2 s) const;
  ImVec2 canvas_to_screen(Point p) const;
  /// Centre of the visible area in canvas units (where new nodes go).
  Point view_center() const;

  // --- selection and actions (menus, shortcuts and the script call these) ------------------
  const std::set<std::string>& selection() const { return selection_; }
  std::vector<std::string> selection_vector() const {
    return {selection_.begin(), selection_.end()};
  }
  void select(const std::vector<std::string>& ids, bool add = false);
  void select_all(const Document& doc);
  void clear_selection();
  EditResult delete_selection(Document& doc);
  EditResult duplicate_selection(Document& doc);
  std::string copy_selection(const Document& doc) const;
  EditResult paste(Document& doc, const std::string& text);

  /// The drag-to-link gesture without a mouse (script mode, tests): starts a drag at `from`,
  /// targets `to` and releases — the same code path as a real drag and drop.
  EditResult link_by_drag(Document& doc, const PortRef& from, const PortRef& to);
  /// Holds a link drag from `from` with the cursor on `to` (drawn with lit ports and, when
  /// refused, core's reason at the cursor) until release_preview().
  void preview_link_drag(const PortRef& from, const PortRef& to);
  EditResult release_preview(Document& doc);

  /// Last message worth showing in the status bar (a refused link, a refused paste ...).
  const std::string& status() const { return status_; }
  void set_status(std::string s) { status_ = std::move(s); }

  // Figures of the last frame (bench, tests).
  int drawn_nodes() const { return drawn_nodes_; }
  int drawn_links() const { return drawn_links_; }
  ImVec2 size() const { return size_; }

 private:
  struct PortPos {
    ImVec2 screen;
    const std::string* type = nullptr;
  };
  struct NodeLayout {
    const NodeInstance* node = nullptr;
    const NodeDecl* decl = nullptr;
    Point pos;  // canvas units
    float height = 0;
    ImVec2 min, max;  // screen
    bool visible = false;
  };
  void build_layout(const Document& doc);
  ImVec2 input_port(const NodeLayout& l, std::size_t i) const;
  ImVec2 output_port(const NodeLayout& l, std::size_t i) const;
  // Hit tests (screen space).
  int node_at(ImVec2 s) const;
  std::optional<std::pair<PortRef, bool>> port_at(ImVec2 s) const;  // (port, is_output)
  std::optional<std::pair<PortRef, PortRef>> link_at(const Document& doc, ImVec2 s) const;
  const ConnectCheck& check_for(const Document& doc, const PortRef& other);
  void draw_grid(ImDrawList* dl);
  void draw_links(ImDrawList* dl, const Document& doc);
  void draw_nodes(ImDrawList* dl, const Document& doc, const RunView& run);
  void draw_drag(ImDrawList* dl, const Document& doc);
  bool draw_minimap(ImDrawList* dl, const Document& doc, bool interactive);
  void handle_input(Document& doc, bool hovered);
  EditResult finish_link_drag(Document& doc, const std::optional<PortRef>& target);
  void context_menu(Document& doc);

  Point pan_{0, 0};  // canvas units added before scaling
  float zoom_ = 1.0f;
  ImVec2 origin_{0, 0}, size_{0, 0};
  std::vector<NodeLayout> layout_;
  std::unordered_map<std::string, std::size_t> index_;

  std::set<std::string> selection_;
  std::optional<std::pair<PortRef, PortRef>> selected_link_;

  enum class Mode { None, MoveNodes, BoxSelect, Pan, LinkDrag, Minimap };
  Mode mode_ = Mode::None;
  ImVec2 press_pos_{0, 0};
  std::vector<std::pair<std::string, Point>> move_start_;
  bool moved_ = false;
  // Link drag: the anchor port and whether it is an output; results of can_connect per port.
  PortRef drag_anchor_;
  bool drag_from_output_ = true;
  std::unordered_map<std::string, ConnectCheck> drag_checks_;
  std::uint64_t drag_revision_ = 0;
  std::optional<ImVec2> forced_cursor_;  // scripted drags
  std::optional<PortRef> forced_target_;
  std::string context_node_;
  std::string status_;
  bool want_frame_all_ = false;
  int drawn_nodes_ = 0, drawn_links_ = 0;
};

}  // namespace cathflow::editor
