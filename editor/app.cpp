// cathflow/editor/app.cpp — the editor application: window and frame loop, the fixed panel
// layout with splitters (ImGui 1.86 has no docking), menus with their shortcuts, files,
// autosave and recovery, recent files, procedure mode.
//
// [SECTION] state dir, recent files, recovery
// [SECTION] window and frame loop
// [SECTION] actions
// [SECTION] layout and menus
// [SECTION] modals
// [SECTION] procedure mode
#include "editor/app.hpp"

#define GLFW_INCLUDE_NONE
#define IMGUI_DEFINE_MATH_OPERATORS
#include <GL/gl.h>
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <dlfcn.h>
#include <imgui.h>
#include <imgui_internal.h>
#include <imgui_stdlib.h>
#include <link.h>
#include <stb_image_write.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>

#include "editor/panels.hpp"
#include "editor/script.hpp"
#include "editor/viewers.hpp"

namespace cathflow::editor {

namespace fs = std::filesystem;

// [SECTION] state dir, recent files, recovery ----------------------------------------------------

fs::path default_state_dir() {
  if (const char* e = std::getenv("CATHFLOW_EDITOR_STATE_DIR"); e && *e) return e;
  if (const char* x = std::getenv("XDG_STATE_HOME"); x && *x)
    return fs::path(x) / "cathflow-editor";
  if (const char* h = std::getenv("HOME"); h && *h)
    return fs::path(h) / ".local/state/cathflow-editor";
  return fs::temp_directory_path() / "cathflow-editor";
}

namespace {
std::string now_text() {
  std::time_t t = std::time(nullptr);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S", std::localtime(&t));
  return b;
}
std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

void App::load_recent() {
  recent_.clear();
  std::error_code ec;
  const fs::path f = state_dir_ / "recent.json";
  if (!fs::exists(f, ec)) return;
  try {
    const json j = json::parse(read_all(f));
    if (j.is_array())
      for (const auto& e : j)
        if (e.is_string()) recent_.push_back(e.get<std::string>());
  } catch (const std::exception& e) {
    std::cerr << f.string() << ": ignored, not a JSON list of file names: " << e.what() << "\n";
  }
}

void App::add_recent(const fs::path& p) {
  std::error_code ec;
  const std::string s = fs::absolute(p, ec).lexically_normal().string();
  std::erase(recent_, s);
  recent_.insert(recent_.begin(), s);
  if (recent_.size() > 10) recent_.resize(10);
  try {
    fs::create_directories(state_dir_, ec);
    write_file_atomic(state_dir_ / "recent.json", json(recent_).dump(2) + "\n");
  } catch (const std::exception& e) {
    set_status(std::string("could not save the recent files list: ") + e.what());
  }
}

void App::check_recovery() {
  std::error_code ec;
  const fs::path f = state_dir_ / "recovery.json";
  if (!fs::exists(f, ec)) return;
  try {
    const json j = json::parse(read_all(f));
    if (j.value("format", "") != "cathflow-editor-recovery" || !j.contains("graph"))
      throw std::runtime_error("not a cathflow-editor recovery file");
    recovery_ = Recovery{j.value("file", ""), j.value("time", ""), j["graph"].dump()};
  } catch (const std::exception& e) {
    std::cerr << f.string() << ": unreadable recovery file, left in place: " << e.what() << "\n";
  }
}

EditResult App::accept_recovery() {
  if (!recovery_) return EditResult::refused("no recovery file to restore");
  EditResult r = doc_.open_text(recovery_->graph_text, recovery_->file);
  if (r) {
    set_status("recovered unsaved work autosaved at " + recovery_->time);
    canvas_.frame_all(doc_);
  } else {
    set_status("the recovery file could not be restored: " + r.message);
  }
  recovery_.reset();  // the file stays until the work is saved or discarded
  return r;
}

void App::discard_recovery() {
  recovery_.reset();
  remove_recovery();
}

void App::remove_recovery() {
  std::error_code ec;
  fs::remove(state_dir_ / "recovery.json", ec);
  autosaved_revision_ = 0;
}

void App::autosave_now() {
  last_autosave_ = std::chrono::steady_clock::now();
  if (!doc_.dirty() || procedure_) return;
  json j = json::object();
  j["format"] = "cathflow-editor-recovery";
  j["file"] = doc_.file().string();
  j["time"] = now_text();
  j["graph"] = graph_to_json(doc_.graph());
  try {
    std::error_code ec;
    fs::create_directories(state_dir_, ec);
    write_file_atomic(state_dir_ / "recovery.json", j.dump(1) + "\n");
    autosaved_revision_ = doc_.revision();
  } catch (const std::exception& e) {
    set_status(std::string("autosave failed: ") + e.what());
  }
}

void App::maybe_autosave() {
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_autosave_).count() < options_.autosave_s) return;
  if (doc_.dirty() && doc_.revision() != autosaved_revision_)
    autosave_now();
  else
    last_autosave_ = now;
}

// [SECTION] window and frame loop -----------------------------------------------------------------

App::App(AppOptions options)
    : options_(std::move(options)), viewers_(std::make_unique<ViewerState>()) {
  state_dir_ = options_.state_dir.empty() ? default_state_dir() : options_.state_dir;
  load_recent();
  last_autosave_ = std::chrono::steady_clock::now();
  if (!options_.procedure.empty()) procedure_ = true;
  run_settings.out_dir = (fs::temp_directory_path() / "cathflow-editor-out").string();
}

App::~App() {
  runner_.stop();
  runner_.join();
  shutdown_window();
}

void App::set_status(std::string s) {
  status_ = std::move(s);
  status_time_ = std::chrono::steady_clock::now();
  if (script_) std::cout << "status: " << status_ << std::endl;
}

#if defined(__SANITIZE_ADDRESS__)
// AddressSanitizer builds only. libGL dlopen()s Mesa's DRI driver (swrast_dri.so under Xvfb) and
// dlclose()s it in glfwTerminate(); the blocks the driver keeps in its own globals then lose their
// last reference and LeakSanitizer reports them at exit, with frames it cannot name (the module
// is gone). One more reference to each loaded DRI driver keeps it mapped to the end, as any
// library linked at start-up stays: its globals are roots again and our own leaks still report.
static int keep_dri_driver(dl_phdr_info* info, size_t, void*) {
  if (info->dlpi_name && std::strstr(info->dlpi_name, "_dri.so"))
    dlopen(info->dlpi_name, RTLD_NOW | RTLD_NOLOAD);  // never closed
  return 0;
}
#endif

bool App::init_window() {
  glfwSetErrorCallback([](int code, const char* msg) {
    std::cerr << "cathflow-editor: GLFW error " << code << ": " << msg << "\n";
  });
  if (!glfwInit()) {
    std::cerr << "cathflow-editor: cannot open a window (no display? run under xvfb-run for "
                 "scripted use)\n";
    return false;
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 0);
  if (options_.hidden) glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
  window_ = glfwCreateWindow(options_.width, options_.height, "cathflow editor", nullptr, nullptr);
  if (!window_) {
    std::cerr << "cathflow-editor: cannot create an OpenGL 3 window\n";
    glfwTerminate();
    return false;
  }
  glfwMakeContextCurrent(window_);
#if defined(__SANITIZE_ADDRESS__)
  dl_iterate_phdr(keep_dri_driver, nullptr);
#endif
  glfwSwapInterval(options_.vsync ? 1 : 0);
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;  // the layout is ours; no imgui.ini in the working folder
  ImGui::StyleColorsDark();
  ImGuiStyle& st = ImGui::GetStyle();
  st.WindowRounding = 0;
  st.FrameRounding = 3;
  ImGui_ImplGlfw_InitForOpenGL(window_, true);
  ImGui_ImplOpenGL3_Init("#version 130");
  last_frame_ = std::chrono::steady_clock::now();
  return true;
}

void App::shutdown_window() {
  if (!window_) return;
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window_);
  glfwTerminate();
  window_ = nullptr;
}

void App::update_run_view() {
  if (!runner_.running() && runner_.finished_runs() == seen_runs_ && !run_view_.empty()) return;
  if (runner_.finished_runs() != seen_runs_) {
    if (auto r = runner_.result())
      set_status(
          "run " + std::string(to_string(r->status)) + " in " +
          std::to_string(static_cast<long>(r->wall_ms)) + " ms" +
          (r->failed_node.empty() ? "" : ": node " + r->failed_node + " failed: " + r->message));
    else if (!runner_.error().empty())
      set_status("the run did not start: see the Run tab");
  }
  seen_runs_ = runner_.finished_runs();
  run_view_.clear();
  for (auto& r : runner_.reports()) run_view_[r.id] = r;
}

const std::vector<Problem>& App::problems() {
  if (problems_revision_ != doc_.revision()) {
    problems_ = doc_.load_problems();
    auto v = doc_.graph().validate();
    problems_.insert(problems_.end(), v.begin(), v.end());
    problems_revision_ = doc_.revision();
  }
  return problems_;
}

void App::capture(const fs::path& png) {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  std::vector<unsigned char> px(static_cast<std::size_t>(w) * h * 4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_BACK);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  std::vector<unsigned char> flipped(px.size());
  const std::size_t row = static_cast<std::size_t>(w) * 4;
  for (int y = 0; y < h; ++y)
    std::copy_n(&px[static_cast<std::size_t>(h - 1 - y) * row], row,
                &flipped[static_cast<std::size_t>(y) * row]);
  for (std::size_t i = 3; i < flipped.size(); i += 4) flipped[i] = 255;  // opaque PNG
  std::error_code ec;
  if (png.has_parent_path()) fs::create_directories(png.parent_path(), ec);
  const fs::path tmp = png.string() + ".tmp";
  if (!stbi_write_png(tmp.c_str(), w, h, 4, flipped.data(), static_cast<int>(row))) {
    set_status("screenshot " + png.string() + " could not be written");
    return;
  }
  fs::rename(tmp, png, ec);
  if (ec)
    set_status("screenshot " + png.string() + ": " + ec.message());
  else
    set_status("screenshot " + png.string() + " (" + std::to_string(w) + "x" + std::to_string(h) +
               ")");
}

void App::frame() {
  glfwPollEvents();
  if (glfwWindowShouldClose(window_)) {
    glfwSetWindowShouldClose(window_, GLFW_FALSE);
    request_quit();
  }
  const auto now = std::chrono::steady_clock::now();
  frame_ms_ = std::chrono::duration<double, std::milli>(now - last_frame_).count();
  last_frame_ = now;
  update_run_view();
  const auto t_ui = std::chrono::steady_clock::now();
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  draw_ui();
  if (!canvas_.status()
           .empty()) {  // the canvas's messages (a refused link ...) join the status bar
    set_status(canvas_.status());
    canvas_.set_status("");
  }
  ImGui::Render();
  const auto t_render = std::chrono::steady_clock::now();
  ui_ms_ = std::chrono::duration<double, std::milli>(t_render - t_ui).count();
  vertices_ = ImGui::GetDrawData()->TotalVtxCount;
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  glViewport(0, 0, w, h);
  // The panels' background (see draw_layout): what ImGui's dark WindowBg (0.06, alpha 0.94)
  // over the old clear colour gave, so the panels need not fill it again.
  glClearColor(0.0624f, 0.0624f, 0.063f, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  if (screenshot_) {
    capture(*screenshot_);
    screenshot_.reset();
  }
  glfwSwapBuffers(window_);
  render_ms_ =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_render)
          .count();
  {
    std::string t = (procedure_ ? "cathflow procedure — " : "cathflow editor — ") + doc_.title();
    static std::string last;
    if (t != last) {
      glfwSetWindowTitle(window_, t.c_str());
      last = t;
    }
  }
  maybe_autosave();
  first_frame_ = false;
}

int App::run() {
  if (!init_window()) return 2;
  if (!procedure_) check_recovery();
  if (procedure_) {
    EditResult r = action_open(options_.procedure);
    if (!r) {
      std::cerr << "cathflow-editor: " << r.message << "\n";
      return 2;
    }
    doc_.set_locked(true);
  } else if (!options_.graph.empty()) {
    EditResult r = action_open(options_.graph);
    if (!r) std::cerr << "cathflow-editor: " << r.message << "\n";
  }
  if (!options_.script.empty()) {
    script_ = std::make_unique<Script>();
    std::string err;
    if (!script_->load(options_.script, &err)) {
      std::cerr << err << "\n";
      return 2;
    }
  }
  while (!quit_) {
    if (script_ && !script_->step(*this)) {
      exit_code = script_->exit_code();
      break;
    }
    frame();
  }
  runner_.stop();
  runner_.join();
  if (!doc_.dirty()) remove_recovery();
  return script_ ? script_->exit_code() : exit_code;
}

// [SECTION] actions -----------------------------------------------------------------------------

void App::action_new() {
  if (doc_.locked()) return;
  doc_.reset();
  canvas_.clear_selection();
  canvas_.set_view({0, 0}, 1);
  remove_recovery();
  set_status("new graph");
}

EditResult App::action_open(const fs::path& file) {
  if (doc_.locked() && !doc_.file().empty())
    return EditResult::refused("procedure mode: the graph is locked");
  std::vector<Problem> problems;
  EditResult r = doc_.open(file, &problems);
  if (!r) {
    set_status("open " + file.string() + " failed: " + r.message);
    return r;
  }
  canvas_.clear_selection();
  canvas_.frame_all(doc_);
  {
    // The graph's own "run" section (as `cathflow run` reads it) sets the Run panel.
    const RunOptions ro = run_options_of(doc_.graph());
    if (ro.live) {
      run_settings.simulated = ro.clock == ClockKind::Simulated;
      run_settings.duration_s = ro.duration_s;
    }
    if (ro.threads > 0) run_settings.threads = ro.threads;
  }
  add_recent(file);
  remove_recovery();
  set_status(problems.empty()
                 ? "opened " + file.string()
                 : "opened " + file.string() + " with " + std::to_string(problems.size()) +
                       " load problem(s): see Problems; saving drops what could not be loaded");
  return r;
}

EditResult App::action_save() {
  if (doc_.file().empty()) {
    browser.open("Save graph as", FileBrowser::Mode::Save, fs::current_path() / "graph.json",
                 {".json"});
    browser.purpose = "save_as";
    return EditResult::refused("choose a file name");
  }
  EditResult r = doc_.save();
  if (r) {
    set_status("saved " + doc_.file().string());
    remove_recovery();
  } else {
    set_status("save failed: " + r.message);
  }
  return r;
}

EditResult App::action_save_as(const fs::path& file) {
  EditResult r = doc_.save_as(file);
  if (r) {
    add_recent(file);
    remove_recovery();
    set_status("saved " + file.string() + (r.message.empty() ? "" : " (" + r.message + ")"));
  } else {
    set_status("save failed: " + r.message);
  }
  return r;
}

void App::action_undo() {
  const std::string l = doc_.undo_label();
  if (doc_.undo()) set_status("undid " + l);
}
void App::action_redo() {
  const std::string l = doc_.redo_label();
  if (doc_.redo()) set_status("redid " + l);
}

EditResult App::action_run(bool live, double duration_s) {
  // A graph saved to run live (its "run" section) runs live from "Run" too, as on the CLI.
  if (!live && run_options_of(doc_.graph()).live) {
    live = true;
    duration_s = run_settings.duration_s;
  }
  RunOptions o;
  o.threads = run_settings.threads;
  if (!run_settings.out_dir.empty()) {
    o.out_dir = run_settings.out_dir;
    std::error_code ec;
    fs::create_directories(o.out_dir, ec);
  }
  o.live = live;
  o.clock = run_settings.simulated ? ClockKind::Simulated : ClockKind::Realtime;
  o.duration_s = duration_s;
  o.progress_interval = std::chrono::milliseconds(100);
  Graph g = doc_.graph();
  prepare_run_graph(*this, g);  // viewer taps (never saved)
  if (!runner_.start(g, std::move(o))) {
    set_status(runner_.error());
    return EditResult::refused(runner_.error());
  }
  viewers_->focus_tab = "run";
  set_status(live ? "live run started" : "run started");
  return {};
}

void App::action_stop() {
  if (runner_.running()) {
    runner_.stop();
    set_status("stopping ...");
  }
}

void App::request_quit(bool force) {
  if (force || !doc_.dirty() || procedure_) {
    quit_ = true;
    return;
  }
  confirm_quit_ = true;
}

void App::handle_browser_result(const fs::path& p) {
  const std::string purpose = browser.purpose;
  if (purpose == "open") {
    action_open(p);
  } else if (purpose == "save_as") {
    fs::path f = p;
    if (!f.has_extension()) f += ".json";
    action_save_as(f);
    if (quit_after_save_ && !doc_.dirty()) quit_ = true;
  } else if (purpose == "outdir") {
    run_settings.out_dir = p.string();
  } else if (purpose.rfind("param:", 0) == 0) {
    const std::string ref = purpose.substr(6);
    const auto dot = ref.find('.');
    const std::string node = ref.substr(0, dot), param = ref.substr(dot + 1);
    // Inside the graph's folder: store it relative, so the graph moves with its data.
    std::string value = p.string();
    const fs::path base = doc_.graph().base_dir();
    if (!base.empty()) {
      std::error_code ec;
      const fs::path rel = fs::relative(p, fs::absolute(base), ec);
      if (!ec && !rel.empty() && rel.native().rfind("..", 0) != 0) value = rel.string();
    }
    EditResult r = doc_.set_param(node, param, value);
    if (!r) set_status(r.message);
  }
}

void App::handle_shortcuts() {
  ImGuiIO& io = ImGui::GetIO();
  if (io.WantTextInput || browser.is_open() || confirm_quit_ || recovery_) return;
  const bool ctrl = io.KeyCtrl, shift = io.KeyShift;
  auto pressed = [](int key) { return ImGui::IsKeyPressed(key, false); };
  if (ctrl && pressed(GLFW_KEY_Q)) request_quit();
  if (procedure_) {
    if (pressed(GLFW_KEY_F5))
      shift ? action_stop() : (void)action_run(true, run_settings.duration_s);
    return;
  }
  if (ctrl && pressed(GLFW_KEY_N)) action_new();
  if (ctrl && pressed(GLFW_KEY_O)) {
    browser.open("Open graph", FileBrowser::Mode::Open,
                 doc_.file().empty() ? fs::current_path() : doc_.file(), {".json"});
    browser.purpose = "open";
  }
  if (ctrl && !shift && pressed(GLFW_KEY_S)) action_save();
  if (ctrl && shift && pressed(GLFW_KEY_S)) {
    browser.open("Save graph as", FileBrowser::Mode::Save,
                 doc_.file().empty() ? fs::current_path() / "graph.json" : doc_.file(), {".json"});
    browser.purpose = "save_as";
  }
  if (ctrl && !shift && pressed(GLFW_KEY_Z)) action_undo();
  if ((ctrl && pressed(GLFW_KEY_Y)) || (ctrl && shift && pressed(GLFW_KEY_Z))) action_redo();
  if (ctrl && pressed(GLFW_KEY_A)) canvas_.select_all(doc_);
  if (ctrl && pressed(GLFW_KEY_D)) canvas_.duplicate_selection(doc_);
  if (ctrl && (pressed(GLFW_KEY_C) || pressed(GLFW_KEY_X))) {
    clipboard_ = canvas_.copy_selection(doc_);
    ImGui::SetClipboardText(clipboard_.c_str());
    if (pressed(GLFW_KEY_X)) canvas_.delete_selection(doc_);
  }
  if (ctrl && pressed(GLFW_KEY_V)) {
    const char* t = ImGui::GetClipboardText();
    canvas_.paste(doc_, t && *t ? std::string(t) : clipboard_);
  }
  if (!ctrl && (pressed(GLFW_KEY_DELETE) || pressed(GLFW_KEY_BACKSPACE)))
    canvas_.delete_selection(doc_);
  if (!ctrl && pressed(GLFW_KEY_F)) canvas_.frame_all(doc_);
  if (!ctrl && pressed(GLFW_KEY_L)) {
    doc_.auto_layout(false);
    canvas_.frame_all(doc_);
  }
  if (pressed(GLFW_KEY_F5)) shift ? action_stop() : (void)action_run(false);
}

// [SECTION] layout and menus --------------------------------------------------------------------

void App::draw_menu() {
  if (!ImGui::BeginMainMenuBar()) return;
  const bool editable = !doc_.locked();
  if (ImGui::BeginMenu("File")) {
    if (ImGui::MenuItem("New", "Ctrl+N", false, editable)) action_new();
    if (ImGui::MenuItem("Open ...", "Ctrl+O", false, editable)) {
      browser.open("Open graph", FileBrowser::Mode::Open,
                   doc_.file().empty() ? fs::current_path() : doc_.file(), {".json"});
      browser.purpose = "open";
    }
    if (ImGui::BeginMenu("Open recent", editable && !recent_.empty())) {
      for (const auto& r : std::vector<std::string>(recent_))
        if (ImGui::MenuItem(r.c_str())) action_open(r);
      ImGui::EndMenu();
    }
    if (ImGui::MenuItem("Save", "Ctrl+S", false, editable)) action_save();
    if (ImGui::MenuItem("Save as ...", "Ctrl+Shift+S", false, editable)) {
      browser.open("Save graph as", FileBrowser::Mode::Save,
                   doc_.file().empty() ? fs::current_path() / "graph.json" : doc_.file(),
                   {".json"});
      browser.purpose = "save_as";
    }
    ImGui::Separator();
    if (ImGui::MenuItem("Quit", "Ctrl+Q")) request_quit();
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("Edit")) {
    const std::string u = doc_.can_undo() ? "Undo " + doc_.undo_label() : "Undo";
    const std::string r = doc_.can_redo() ? "Redo " + doc_.redo_label() : "Redo";
    if (ImGui::MenuItem(u.c_str(), "Ctrl+Z", false, editable && doc_.can_undo())) action_undo();
    if (ImGui::MenuItem(r.c_str(), "Ctrl+Y", false, editable && doc_.can_redo())) action_redo();
    ImGui::Separator();
    const bool sel = !canvas_.selection().empty();
    if (ImGui::MenuItem("Cut", "Ctrl+X", false, editable && sel)) {
      clipboard_ = canvas_.copy_selection(doc_);
      ImGui::SetClipboardText(clipboard_.c_str());
      canvas_.delete_selection(doc_);
    }
    if (ImGui::MenuItem("Copy", "Ctrl+C", false, sel)) {
      clipboard_ = canvas_.copy_selection(doc_);
      ImGui::SetClipboardText(clipboard_.c_str());
    }
    if (ImGui::MenuItem("Paste", "Ctrl+V", false, editable)) {
      const char* t = ImGui::GetClipboardText();
      canvas_.paste(doc_, t && *t ? std::string(t) : clipboard_);
    }
    if (ImGui::MenuItem("Duplicate", "Ctrl+D", false, editable && sel))
      canvas_.duplicate_selection(doc_);
    if (ImGui::MenuItem("Delete", "Del", false, editable && sel)) canvas_.delete_selection(doc_);
    if (ImGui::MenuItem("Select all", "Ctrl+A")) canvas_.select_all(doc_);
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("View")) {
    if (ImGui::MenuItem("Frame all", "F")) canvas_.frame_all(doc_);
    if (ImGui::MenuItem("Auto layout", "L", false, editable)) {
      doc_.auto_layout(false);
      canvas_.frame_all(doc_);
    }
    if (ImGui::MenuItem("Zoom in", "wheel"))
      canvas_.zoom_at(1.25f, {canvas_.canvas_to_screen(canvas_.view_center())});
    if (ImGui::MenuItem("Zoom out", "wheel"))
      canvas_.zoom_at(0.8f, {canvas_.canvas_to_screen(canvas_.view_center())});
    if (ImGui::MenuItem("Reset zoom")) canvas_.set_view(canvas_.pan(), 1);
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("Run")) {
    if (ImGui::MenuItem("Run", "F5", false, !runner_.running())) action_run(false);
    if (ImGui::MenuItem("Run live", nullptr, false, !runner_.running()))
      action_run(true, run_settings.duration_s);
    if (ImGui::MenuItem("Stop", "Shift+F5", false, runner_.running())) action_stop();
    ImGui::EndMenu();
  }
  if (ImGui::BeginMenu("Help")) {
    ImGui::TextDisabled(
        "Canvas: wheel zooms about the cursor; middle/right drag or space+drag pans;");
    ImGui::TextDisabled(
        "drag from a port to link (compatible ports light up); drag a linked input to re-route;");
    ImGui::TextDisabled("click/Ctrl+click/box to select; right-click for node actions.");
    ImGui::EndMenu();
  }
  ImGui::EndMainMenuBar();
}

namespace {
// A thin draggable bar between panels; returns the drag delta along its axis.
float splitter(const char* id, ImVec2 pos, ImVec2 size, bool vertical) {
  ImGui::SetNextWindowPos(pos);
  ImGui::SetNextWindowSize(size);
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, {0, 0});
  ImGui::PushStyleVar(ImGuiStyleVar_WindowMinSize, {1, 1});
  ImGui::Begin(id, nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoSavedSettings |
                   ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoBackground);
  ImGui::InvisibleButton("bar", size);
  float d = 0;
  if (ImGui::IsItemHovered() || ImGui::IsItemActive())
    ImGui::SetMouseCursor(vertical ? ImGuiMouseCursor_ResizeEW : ImGuiMouseCursor_ResizeNS);
  if (ImGui::IsItemActive())
    d = vertical ? ImGui::GetIO().MouseDelta.x : ImGui::GetIO().MouseDelta.y;
  ImGui::End();
  ImGui::PopStyleVar(2);
  return d;
}
constexpr ImGuiWindowFlags kPanelFlags =
    ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
    ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoBringToFrontOnFocus;
}  // namespace

void App::draw_status_bar(float y, float w) {
  ImGui::SetNextWindowPos({0, y});
  ImGui::SetNextWindowSize({w, ImGui::GetFrameHeight() + 4});
  ImGui::Begin("##status", nullptr, kPanelFlags | ImGuiWindowFlags_NoDecoration);
  const auto& pr = problems();
  ImGui::Text("%s", doc_.title().c_str());
  ImGui::SameLine();
  ImGui::TextDisabled("| %zu nodes, %zu links | zoom %.0f%% |", doc_.graph().nodes().size(),
                      doc_.graph().links().size(), canvas_.zoom() * 100);
  ImGui::SameLine();
  if (pr.empty())
    ImGui::TextColored({0.4f, 0.85f, 0.5f, 1}, "valid");
  else
    ImGui::TextColored({1, 0.6f, 0.3f, 1}, "%zu problem%s", pr.size(), pr.size() == 1 ? "" : "s");
  ImGui::SameLine();
  ImGui::TextDisabled("| %.1f ms/frame |", frame_ms_);
  ImGui::SameLine();
  ImGui::TextUnformatted(status_.c_str());
  ImGui::End();
}

void App::draw_layout() {
  const ImVec2 ds = ImGui::GetIO().DisplaySize;
  const float top = ImGui::GetFrameHeight();
  const float status_h = ImGui::GetFrameHeight() + 4;
  const float gap = 5;
  palette_w_ = std::clamp(palette_w_, 120.0f, std::max(120.0f, ds.x * 0.4f));
  inspector_w_ = std::clamp(inspector_w_, 160.0f, std::max(160.0f, ds.x * 0.5f));
  bottom_h_ = std::clamp(bottom_h_, 80.0f, std::max(80.0f, ds.y * 0.7f));
  const float body_h = ds.y - top - status_h;
  const float mid_x = palette_w_ + gap;
  const float mid_w = std::max(100.0f, ds.x - palette_w_ - inspector_w_ - 2 * gap);
  const float canvas_h = std::max(100.0f, body_h - bottom_h_ - gap);

  // Fill each pixel once: on Mesa llvmpipe (software, as under Xvfb) every full-window fill
  // costs milliseconds a frame. The clear colour is the panels' background, so the panels draw
  // none (borders stay); the canvas window's background is the canvas's own; the gutters
  // between panels keep their lighter colour as thin rectangles.
  {
    ImDrawList* bg = ImGui::GetBackgroundDrawList();
    const ImU32 gutter = IM_COL32(26, 26, 28, 255);
    bg->AddRectFilled({palette_w_, top}, {palette_w_ + gap, top + body_h}, gutter);
    bg->AddRectFilled({ds.x - inspector_w_ - gap, top}, {ds.x - inspector_w_, top + body_h},
                      gutter);
    bg->AddRectFilled({mid_x, top + canvas_h}, {mid_x + mid_w, top + canvas_h + gap}, gutter);
  }
  ImGui::PushStyleColor(ImGuiCol_WindowBg, IM_COL32(0, 0, 0, 0));

  ImGui::SetNextWindowPos({0, top});
  ImGui::SetNextWindowSize({palette_w_, body_h});
  ImGui::Begin("Palette", nullptr, kPanelFlags);
  draw_palette(*this);
  ImGui::End();

  ImGui::SetNextWindowPos({mid_x, top});
  ImGui::SetNextWindowSize({mid_w, canvas_h});
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, {0, 0});
  ImGui::PushStyleColor(ImGuiCol_WindowBg, kCanvasBackground);
  const std::string title = "Graph: " + doc_.title() + "###canvas";
  ImGui::Begin(title.c_str(), nullptr,
               kPanelFlags | ImGuiWindowFlags_NoScrollbar | ImGuiWindowFlags_NoScrollWithMouse);
  canvas_.draw(doc_, run_view_, !doc_.locked());
  ImGui::End();
  ImGui::PopStyleColor();
  ImGui::PopStyleVar();

  ImGui::SetNextWindowPos({mid_x, top + canvas_h + gap});
  ImGui::SetNextWindowSize({mid_w, body_h - canvas_h - gap});
  ImGui::Begin("##bottom", nullptr, kPanelFlags | ImGuiWindowFlags_NoTitleBar);
  if (ImGui::BeginTabBar("bottom_tabs")) {
    const auto& pr = problems();
    const std::string ptitle = "Problems (" + std::to_string(pr.size()) + ")###problems";
    auto sel = [&](const char* tab) {
      return viewers_->focus_tab == tab ? ImGuiTabItemFlags_SetSelected : 0;
    };
    if (ImGui::BeginTabItem(ptitle.c_str(), nullptr, sel("problems"))) {
      draw_problems(*this);
      ImGui::EndTabItem();
    }
    if (ImGui::BeginTabItem("Run", nullptr, sel("run"))) {
      draw_run_panel(*this);
      ImGui::EndTabItem();
    }
    draw_viewer_tabs(*this);
    viewers_->focus_tab.clear();
    ImGui::EndTabBar();
  }
  ImGui::End();

  ImGui::SetNextWindowPos({ds.x - inspector_w_, top});
  ImGui::SetNextWindowSize({inspector_w_, body_h});
  ImGui::Begin("Inspector", nullptr, kPanelFlags);
  draw_inspector(*this);
  ImGui::End();

  palette_w_ += splitter("##split_left", {palette_w_, top}, {gap, body_h}, true);
  inspector_w_ -= splitter("##split_right", {ds.x - inspector_w_ - gap, top}, {gap, body_h}, true);
  bottom_h_ -= splitter("##split_bottom", {mid_x, top + canvas_h}, {mid_w, gap}, false);
  draw_status_bar(ds.y - status_h, ds.x);
  ImGui::PopStyleColor();
}

// [SECTION] modals ------------------------------------------------------------------------------

void App::draw_modals() {
  if (auto p = browser.draw()) handle_browser_result(*p);
  if (confirm_quit_) {
    ImGui::OpenPopup("Unsaved changes");
    confirm_quit_ = false;
  }
  ImGui::SetNextWindowPos(ImGui::GetIO().DisplaySize * 0.5f, ImGuiCond_Always, {0.5f, 0.5f});
  if (ImGui::BeginPopupModal("Unsaved changes", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    ImGui::Text("%s has unsaved changes.",
                doc_.file().empty() ? "The graph" : doc_.file().filename().c_str());
    ImGui::Text("Save them before closing?");
    if (ImGui::Button("Save", {100, 0})) {
      ImGui::CloseCurrentPopup();
      if (doc_.file().empty()) {
        quit_after_save_ = true;
        action_save();
      } else if (action_save()) {
        quit_ = true;
      }
    }
    ImGui::SameLine();
    if (ImGui::Button("Discard", {100, 0})) {
      ImGui::CloseCurrentPopup();
      remove_recovery();
      quit_ = true;
    }
    ImGui::SameLine();
    if (ImGui::Button("Cancel", {100, 0})) ImGui::CloseCurrentPopup();
    ImGui::EndPopup();
  }
  if (recovery_) ImGui::OpenPopup("Recover unsaved work?");
  ImGui::SetNextWindowPos(ImGui::GetIO().DisplaySize * 0.5f, ImGuiCond_Always, {0.5f, 0.5f});
  if (ImGui::BeginPopupModal("Recover unsaved work?", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    if (!recovery_) {
      ImGui::CloseCurrentPopup();
    } else {
      ImGui::Text("The editor closed with unsaved work (autosaved %s).", recovery_->time.c_str());
      ImGui::Text("Graph: %s", recovery_->file.empty() ? "untitled" : recovery_->file.c_str());
      if (ImGui::Button("Recover", {120, 0})) {
        accept_recovery();
        ImGui::CloseCurrentPopup();
      }
      ImGui::SameLine();
      if (ImGui::Button("Discard", {120, 0})) {
        discard_recovery();
        ImGui::CloseCurrentPopup();
      }
    }
    ImGui::EndPopup();
  }
}

void App::draw_ui() {
  if (procedure_) {
    draw_procedure();
  } else {
    draw_menu();
    draw_layout();
  }
  draw_modals();
  handle_shortcuts();
}

// [SECTION] procedure mode ------------------------------------------------------------------------

void App::draw_procedure() {
  draw_procedure_screen(*this);
}

}  // namespace cathflow::editor
