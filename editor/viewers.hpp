// cathflow/editor/viewers.hpp — the viewers docked in the editor's bottom panel, and the
// procedure screen.
//
// Viewers show what a run produced. When the editor starts a run it adds, to the run's copy of
// the graph only (never to the document or the saved file), one `editor.Tap` node on every
// output whose type a viewer can show; a tap holds the newest messages (shared payloads, no
// copies) while the run's Executor lives, so views keep working after a batch run ends.
// - Slice view: a Volume slice by phase, with the ContourStack contours of that slice; the
//   points of a segmentation.ManualContour node (its `contours` param, pixel coordinates) are
//   drawn and edited here — click adds, drag moves, right-click deletes — each change one
//   undoable param edit; a snake contour can be copied in to be corrected by hand.
// - Mesh view: a MeshSeries (or per-phase Mesh outputs) shaded in 3-D, drag to rotate, phase
//   slider and play at the acquisition's timing.
// - Overlay view: the newest XrayFrame with the current phase's mesh projected by the
//   Projection, and the ECG strip under it.
// - Volume curve: enclosed volume per phase over the cardiac cycle (EDV, ESV, EF).
// - Procedure screen (--procedure): locked graph, large start/stop, the overlay full screen
//   with the status of ECG, frames and tracking.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/graph/graph.hpp"

namespace cathflow::editor {

class App;

struct ViewerState {
  /// Bring a bottom tab forward next frame: problems, run, slice, mesh, overlay, curve.
  std::string focus_tab;
  // Output port ("node.port") -> tap node id in the current run.
  std::map<std::string, std::string> taps;
  // Chosen sources ("node.port", empty = the first available).
  std::string volume_src, contour_src, mesh_src, frame_src, ecg_src;
  // Slice view.
  int slice = -1, phase = 0;
  std::string manual_node;
  std::string label = "lv_endo";
  int drag_point = -1;
  int gesture = 0;
  std::string slice_status;
  unsigned int slice_tex = 0;
  const void* slice_tex_for = nullptr;
  int slice_tex_slice = -1, slice_tex_w = 0, slice_tex_h = 0;
  // Mesh view.
  float yaw = 0.7f, pitch = -0.5f;
  int mesh_phase = 0;
  bool play = false;
  double play_clock_ms = 0;
  // Overlay view.
  unsigned int frame_tex = 0;
  const void* frame_tex_for = nullptr;
  int frame_w = 0, frame_h = 0;
};

/// Adds the viewer taps to a run's copy of the graph and records them in the app's state.
void prepare_run_graph(App& app, Graph& run_graph);
/// The viewer tabs (inside the bottom panel's tab bar).
void draw_viewer_tabs(App& app);
/// The full-window procedure screen.
void draw_procedure_screen(App& app);

/// Port types the viewers can show (taps are added on outputs of these types).
bool is_viewable_type(const std::string& port_type);

}  // namespace cathflow::editor
