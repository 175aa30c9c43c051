// cathflow/editor/app.hpp — the editor application: window, layout, menus, files, autosave.
//
// App owns the Document, the Canvas, the RunController and the panels' state, and runs the
// GLFW/ImGui frame loop. Every user action (menu item, shortcut, script command) is one App or
// Canvas method, so scripted runs (`--script FILE`) drive the same code as a person does.
//
// Files and safety: open/save/save-as write graph JSON atomically (core's save_graph); the
// title shows a '*' when dirty and closing unsaved work asks first; every `autosave_s` seconds
// unsaved work is written to <state dir>/recovery.json, offered back at the next start (after a
// crash) and removed once the work is saved or discarded; <state dir>/recent.json keeps the
// recent files. The state dir is --state-dir, $CATHFLOW_EDITOR_STATE_DIR,
// $XDG_STATE_HOME/cathflow-editor or ~/.local/state/cathflow-editor.
#pragma once

#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "editor/canvas.hpp"
#include "editor/document.hpp"
#include "editor/file_browser.hpp"
#include "editor/run_controller.hpp"

struct GLFWwindow;

namespace cathflow::editor {

class Script;
struct ViewerState;

struct AppOptions {
  std::filesystem::path graph;      // open at start
  std::filesystem::path script;     // --script: run these commands, then exit
  std::filesystem::path procedure;  // --procedure: locked graph, procedure layout
  std::filesystem::path state_dir;  // empty: the default (see above)
  double autosave_s = 30;
  int width = 1600, height = 1000;
  bool vsync = true;
  bool hidden = false;  // no visible window (benchmarks)
};

std::filesystem::path default_state_dir();

class App {
 public:
  explicit App(AppOptions options);
  ~App();
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  /// Creates the window and runs until quit; returns the process exit code.
  int run();

  // --- for the frame loop, the script and the benchmark ------------------------------------
  bool init_window();
  void shutdown_window();
  /// One frame: events, UI, render (and a pending screenshot), swap.
  void frame();
  bool should_quit() const { return quit_; }

  // --- actions (menus, shortcuts, script) -------------------------------------------------
  void action_new();
  EditResult action_open(const std::filesystem::path& file);
  EditResult action_save();
  EditResult action_save_as(const std::filesystem::path& file);
  void action_undo();
  void action_redo();
  EditResult action_run(bool live, double duration_s = 0);
  void action_stop();
  /// Asks to quit: with unsaved work, the confirmation dialog opens instead (unless `force`).
  void request_quit(bool force = false);
  /// Writes the recovery file now (when there is unsaved work).
  void autosave_now();
  /// Saves the next rendered frame as a PNG (atomically).
  void request_screenshot(std::filesystem::path png) { screenshot_ = std::move(png); }
  /// The recovery dialog's buttons.
  EditResult accept_recovery();
  void discard_recovery();
  bool recovery_offered() const { return recovery_.has_value(); }

  Document& doc() { return doc_; }
  Canvas& canvas() { return canvas_; }
  RunController& runner() { return runner_; }
  const RunView& run_view() const { return run_view_; }
  const std::vector<Problem>& problems();
  const std::filesystem::path& state_dir() const { return state_dir_; }
  const std::vector<std::string>& recent() const { return recent_; }
  std::string& clipboard() { return clipboard_; }
  void set_status(std::string s);
  const std::string& status() const { return status_; }
  bool procedure_mode() const { return procedure_; }
  GLFWwindow* window() const { return window_; }
  double last_frame_ms() const { return frame_ms_; }
  /// Split of the last frame: building the UI (our code + ImGui, CPU) and rendering it (GL
  /// draw + swap; with Mesa llvmpipe this is software rasterisation).
  double last_ui_ms() const { return ui_ms_; }
  double last_render_ms() const { return render_ms_; }
  int last_vertex_count() const { return vertices_; }
  const AppOptions& options() const { return options_; }
  /// Run settings shown in the Run panel.
  struct RunSettings {
    int threads = 0;
    std::string out_dir;
    bool simulated = false;
    double duration_s = 0;
  } run_settings;
  FileBrowser browser;
  ViewerState& viewers() { return *viewers_; }
  int exit_code = 0;

 private:
  void draw_ui();
  void draw_menu();
  void draw_layout();
  void draw_status_bar(float y, float w);
  void draw_modals();
  void draw_procedure();
  void handle_shortcuts();
  void handle_browser_result(const std::filesystem::path& p);
  void update_run_view();
  void maybe_autosave();
  void remove_recovery();
  void load_recent();
  void add_recent(const std::filesystem::path& p);
  void check_recovery();
  void capture(const std::filesystem::path& png);

  AppOptions options_;
  Document doc_;
  Canvas canvas_;
  RunController runner_;
  RunView run_view_;
  std::unique_ptr<ViewerState> viewers_;
  std::unique_ptr<Script> script_;
  GLFWwindow* window_ = nullptr;
  std::filesystem::path state_dir_;
  std::vector<std::string> recent_;
  std::string clipboard_;
  std::string status_;
  std::chrono::steady_clock::time_point status_time_{};
  std::vector<Problem> problems_;
  std::uint64_t problems_revision_ = 0;
  std::uint64_t seen_runs_ = 0;
  std::optional<std::filesystem::path> screenshot_;
  struct Recovery {
    std::string file, time, graph_text;
  };
  std::optional<Recovery> recovery_;
  bool confirm_quit_ = false;
  bool quit_after_save_ = false;
  bool quit_ = false;
  bool procedure_ = false;
  std::chrono::steady_clock::time_point last_autosave_{};
  std::uint64_t autosaved_revision_ = 0;
  double frame_ms_ = 0, ui_ms_ = 0, render_ms_ = 0;
  int vertices_ = 0;
  std::chrono::steady_clock::time_point last_frame_{};
  // Panel sizes (the splitters move them).
  float palette_w_ = 250, inspector_w_ = 340, bottom_h_ = 250;
  bool first_frame_ = true;
};

}  // namespace cathflow::editor
