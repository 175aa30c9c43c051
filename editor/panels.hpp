// cathflow/editor/panels.hpp — the editor's side panels, generated from core's declarations.
//
// - Palette: every registered node type by category, searchable over type id and doc;
//   double-click adds at the view centre, drag onto the canvas adds where dropped.
// - Inspector: the selected node's id, type, doc, ports (with their docs) and params — widgets
//   chosen from each ParamDecl (slider with range and unit, enum combo, checkbox, vec3, path
//   field with a file browser); a value core's check_param_value refuses is not applied and
//   its message is shown under the field.
// - Problems: load problems plus Graph::validate() for the whole graph; click selects the node.
// - Run: batch or live run on a worker thread, stop, per-node state and progress.
#pragma once

#include <string>

namespace cathflow::editor {

class App;

void draw_palette(App& app);
void draw_inspector(App& app);
void draw_problems(App& app);
void draw_run_panel(App& app);

/// Adds a node of `type` at the view centre (palette double-click), selecting it.
void add_node_at_view_centre(App& app, const std::string& type);

}  // namespace cathflow::editor
