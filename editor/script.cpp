// cathflow/editor/script.cpp — the scripted mode's parser and commands.
#include "editor/script.hpp"

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "editor/app.hpp"
#include "editor/viewers.hpp"

namespace cathflow::editor {

namespace {

struct Token {
  std::string text;
  std::size_t start = 0;
};

std::vector<Token> tokenize(const std::string& line) {
  std::vector<Token> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i >= line.size() || line[i] == '#') break;
    Token t;
    t.start = i;
    if (line[i] == '"') {
      ++i;
      while (i < line.size() && line[i] != '"') {
        if (line[i] == '\\' && i + 1 < line.size()) ++i;
        t.text += line[i++];
      }
      if (i >= line.size()) throw std::invalid_argument("unterminated \"...\"");
      ++i;
    } else {
      while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i])))
        t.text += line[i++];
    }
    out.push_back(std::move(t));
  }
  return out;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

PortRef port(const std::string& text) {
  auto p = PortRef::parse(text);
  if (!p) throw std::invalid_argument("expected NODE.PORT, found '" + text + "'");
  return *p;
}

float number(const std::string& text) {
  try {
    std::size_t used = 0;
    const float v = std::stof(text, &used);
    if (used != text.size()) throw std::invalid_argument("");
    return v;
  } catch (...) {
    throw std::invalid_argument("expected a number, found '" + text + "'");
  }
}

std::string result(const EditResult& r) {
  return r ? "" : r.message;
}

}  // namespace

bool Script::load(const std::filesystem::path& file, std::string* error) {
  std::ifstream in(file);
  if (!in) {
    if (error) *error = file.string() + ": cannot open the script";
    return false;
  }
  file_ = file;
  std::string text;
  int n = 0;
  while (std::getline(in, text)) {
    ++n;
    std::vector<Token> t;
    try {
      t = tokenize(text);
    } catch (const std::exception& e) {
      if (error) *error = file.string() + ":" + std::to_string(n) + ": " + e.what();
      return false;
    }
    if (t.empty()) continue;
    Line l;
    l.number = n;
    l.text = text;
    for (auto& k : t) l.words.push_back(k.text);
    lines_.push_back(std::move(l));
  }
  frames_left_ = 3;  // let the layout settle before the first command
  return true;
}

bool Script::step(App& app) {
  if (finished_) return false;
  if (frames_left_ > 0) {
    --frames_left_;
    return true;
  }
  if (waiting_run_) {
    if (app.runner().running() && now_s() < wait_deadline_s_) return true;
    waiting_run_ = false;
    const Line& l = lines_[next_ - 1];
    if (app.runner().running()) {
      std::cout << file_.string() << ":" << l.number
                << ": wait-run: refused: the run did not finish in time" << std::endl;
      exit_code_ = 1;
    } else {
      auto r = app.runner().result();
      std::cout << file_.string() << ":" << l.number << ": wait-run: ok ("
                << (r ? std::string(to_string(r->status))
                      : std::string("not started: ") + app.runner().error())
                << ")" << std::endl;
    }
    return true;
  }
  if (next_ >= lines_.size() || app.should_quit()) {
    finished_ = true;
    return false;
  }
  const Line& l = lines_[next_++];
  // The raw text from the 4th word on (set-param values may hold spaces and quotes).
  std::string rest;
  try {
    auto toks = tokenize(l.text);
    const bool expect = !toks.empty() && toks[0].text == "expect-fail";
    const std::size_t k = expect ? 4 : 3;
    if (toks.size() > k) {
      rest = l.text.substr(toks[k].start);
      while (!rest.empty() && std::isspace(static_cast<unsigned char>(rest.back())))
        rest.pop_back();
      if (toks.size() == k + 1) rest = toks[k].text;  // one (possibly quoted) word
    }
  } catch (...) {
  }
  const std::string where = file_.string() + ":" + std::to_string(l.number) + ": ";
  std::string cmd_text;
  for (const auto& w : l.words) cmd_text += (cmd_text.empty() ? "" : " ") + w;
  if (cmd_text.size() > 120) cmd_text = cmd_text.substr(0, 117) + "...";
  try {
    const bool expect_fail = l.words[0] == "expect-fail";
    std::vector<std::string> w = l.words;
    if (expect_fail) {
      w.erase(w.begin());
      if (w.empty()) throw std::invalid_argument("expect-fail needs a command");
    }
    const std::string refusal = execute(app, w, rest);
    if (expect_fail) {
      if (refusal.empty()) {
        std::cout << where << cmd_text << ": FAILED: expected a refusal, but it succeeded"
                  << std::endl;
        exit_code_ = 1;
      } else {
        std::cout << where << cmd_text << ": ok (refused as expected: " << refusal << ")"
                  << std::endl;
      }
    } else if (refusal.empty()) {
      std::cout << where << cmd_text << ": ok" << std::endl;
    } else {
      std::cout << where << cmd_text << ": refused: " << refusal << std::endl;
      exit_code_ = 1;
    }
  } catch (const std::invalid_argument& e) {
    std::cerr << where << cmd_text << ": bad script line: " << e.what() << std::endl;
    exit_code_ = 2;
    finished_ = true;
    return false;
  }
  return true;
}

std::string Script::execute(App& app, const std::vector<std::string>& w, const std::string& rest) {
  Document& doc = app.doc();
  Canvas& canvas = app.canvas();
  const std::string& c = w[0];
  auto need = [&](std::size_t lo, std::size_t hi, const char* usage) {
    if (w.size() - 1 < lo || w.size() - 1 > hi)
      throw std::invalid_argument(std::string("usage: ") + usage);
  };
  if (c == "open") {
    need(1, 1, "open PATH");
    return result(app.action_open(w[1]));
  }
  if (c == "new") {
    need(0, 0, "new");
    app.action_new();
    return "";
  }
  if (c == "save") {
    need(0, 1, "save [PATH]");
    if (w.size() == 2) return result(app.action_save_as(w[1]));
    if (doc.file().empty()) return "the graph has no file yet: give save a PATH";
    return result(app.action_save());
  }
  if (c == "add-node") {
    // add-node TYPE [X Y] [as ID]
    std::size_t i = 2;
    Point p = canvas.view_center();
    if (w.size() >= 4 && w[2] != "as") {
      p = {number(w[2]), number(w[3])};
      i = 4;
    }
    std::string id;
    if (w.size() == i + 2 && w[i] == "as")
      id = w[i + 1];
    else if (w.size() != i)
      throw std::invalid_argument("usage: add-node TYPE [X Y] [as ID]");
    std::string made;
    EditResult r = doc.add_node(w[1], p, id, &made);
    if (r) {
      canvas.select({made});
      std::cout << "added " << made << std::endl;
    }
    return result(r);
  }
  if (c == "delete") {
    if (w.size() < 2) throw std::invalid_argument("usage: delete ID...");
    canvas.select({w.begin() + 1, w.end()});
    return result(canvas.delete_selection(doc));
  }
  if (c == "rename") {
    need(2, 2, "rename ID NEW_ID");
    return result(doc.rename_node(w[1], w[2]));
  }
  if (c == "move") {
    need(3, 3, "move ID X Y");
    return result(doc.move_nodes({{w[1], Point{number(w[2]), number(w[3])}}}));
  }
  if (c == "select") {
    if (w.size() < 2) throw std::invalid_argument("usage: select ID...");
    for (std::size_t i = 1; i < w.size(); ++i)
      if (!doc.graph().find_node(w[i])) return "no node '" + w[i] + "'";
    canvas.select({w.begin() + 1, w.end()});
    return "";
  }
  if (c == "select-all") {
    canvas.select_all(doc);
    return "";
  }
  if (c == "link") {
    need(2, 2, "link FROM.PORT TO.PORT");
    return result(canvas.link_by_drag(doc, port(w[1]), port(w[2])));
  }
  if (c == "drag-link") {
    need(2, 2, "drag-link FROM.PORT TO.PORT");
    canvas.preview_link_drag(port(w[1]), port(w[2]));
    return "";
  }
  if (c == "release") {
    need(0, 0, "release");
    return result(canvas.release_preview(doc));
  }
  if (c == "unlink") {
    need(2, 2, "unlink FROM.PORT TO.PORT");
    return result(doc.remove_link(port(w[1]), port(w[2])));
  }
  if (c == "set-param") {
    if (w.size() < 4) throw std::invalid_argument("usage: set-param NODE PARAM VALUE");
    const NodeInstance* n = doc.graph().find_node(w[1]);
    if (!n) return "no node '" + w[1] + "'";
    const NodeDecl* d = NodeRegistry::instance().find(n->type);
    const ParamDecl* pd = d ? d->find_param(w[2]) : nullptr;
    if (!pd) return result(doc.set_param(w[1], w[2], json(rest)));  // the document names the params
    json value;
    try {
      value = param_value_from_text(*pd, rest);
    } catch (const std::exception& e) {
      return "node '" + w[1] + "' param '" + w[2] + "': " + e.what();
    }
    return result(doc.set_param(w[1], w[2], value));
  }
  if (c == "reset-param") {
    need(2, 2, "reset-param NODE PARAM");
    return result(doc.reset_param(w[1], w[2]));
  }
  if (c == "undo" || c == "redo") {
    need(0, 0, "undo | redo");
    const bool ok = c == "undo" ? doc.can_undo() : doc.can_redo();
    if (!ok) return "nothing to " + c;
    c == "undo" ? app.action_undo() : app.action_redo();
    return "";
  }
  if (c == "duplicate") return result(canvas.duplicate_selection(doc));
  if (c == "copy") {
    app.clipboard() = canvas.copy_selection(doc);
    return canvas.selection().empty() ? "nothing selected to copy" : "";
  }
  if (c == "paste") return result(canvas.paste(doc, app.clipboard()));
  if (c == "layout") {
    EditResult r = doc.auto_layout(false);
    canvas.frame_all(doc);
    return result(r);
  }
  if (c == "frame-all") {
    canvas.frame_all(doc);
    return "";
  }
  if (c == "zoom") {
    need(1, 1, "zoom FACTOR");
    const ImVec2 centre = canvas.canvas_to_screen(canvas.view_center());
    canvas.zoom_at(number(w[1]), centre);
    return "";
  }
  if (c == "pan") {
    need(2, 2, "pan DX DY");
    const Point p = canvas.pan();
    canvas.set_view({p.x + number(w[1]) / canvas.zoom(), p.y + number(w[2]) / canvas.zoom()},
                    canvas.zoom());
    return "";
  }
  if (c == "run") {
    need(0, 2, "run [live [SECONDS]]");
    const bool live = w.size() >= 2 && w[1] == "live";
    if (w.size() >= 2 && !live) throw std::invalid_argument("usage: run [live [SECONDS]]");
    return result(app.action_run(live, w.size() == 3 ? number(w[2]) : app.run_settings.duration_s));
  }
  if (c == "stop") {
    app.action_stop();
    return "";
  }
  if (c == "wait-run") {
    need(0, 1, "wait-run [TIMEOUT_S]");
    waiting_run_ = true;
    wait_deadline_s_ = now_s() + (w.size() == 2 ? number(w[1]) : 120.0);
    return "";
  }
  if (c == "view") {
    need(1, 1, "view problems|run|slice|mesh|overlay|curve");
    static const std::vector<std::string> tabs = {"problems", "run",     "slice",
                                                  "mesh",     "overlay", "curve"};
    if (std::find(tabs.begin(), tabs.end(), w[1]) == tabs.end())
      throw std::invalid_argument(
          "view: expected problems, run, slice, mesh, overlay or curve, found '" + w[1] + "'");
    app.viewers().focus_tab = w[1];
    frames_left_ = 1;  // the tab switches on the next frame
    return "";
  }
  if (c == "screenshot") {
    need(1, 1, "screenshot PATH");
    app.request_screenshot(w[1]);
    return "";
  }
  if (c == "frames") {
    need(1, 1, "frames N");
    frames_left_ = std::max(0, static_cast<int>(number(w[1])) - 1);
    return "";
  }
  if (c == "echo") {
    std::string t;
    for (std::size_t i = 1; i < w.size(); ++i) t += (i > 1 ? " " : "") + w[i];
    std::cout << t << std::endl;
    return "";
  }
  if (c == "expect-dirty") {
    need(1, 1, "expect-dirty yes|no");
    const bool want = w[1] == "yes";
    if (doc.dirty() != want)
      return std::string("the document is ") + (doc.dirty() ? "dirty" : "clean");
    return "";
  }
  if (c == "expect-nodes" || c == "expect-links") {
    need(1, 1, "expect-nodes N | expect-links N");
    const std::size_t want = static_cast<std::size_t>(number(w[1]));
    const std::size_t have =
        c == "expect-nodes" ? doc.graph().nodes().size() : doc.graph().links().size();
    if (want != have) return "expected " + w[1] + ", found " + std::to_string(have);
    return "";
  }
  if (c == "expect-state") {
    need(2, 2, "expect-state NODE STATE");
    auto it = app.run_view().find(w[1]);
    const std::string have =
        it == app.run_view().end() ? "none" : std::string(to_string(it->second.state));
    if (have != w[2]) return "node '" + w[1] + "' is " + have + ", expected " + w[2];
    return "";
  }
  if (c == "autosave-now") {
    app.autosave_now();
    return "";
  }
  if (c == "crash") {
    std::cout << "crashing on purpose (the recovery file stays)" << std::endl;
    std::_Exit(70);
  }
  if (c == "recover") return result(app.accept_recovery());
  if (c == "discard-recovery") {
    if (!app.recovery_offered()) return "no recovery file was offered";
    app.discard_recovery();
    return "";
  }
  if (c == "close") {
    app.request_quit(false);
    return app.should_quit() ? "" : "unsaved changes: the confirmation dialog is open";
  }
  if (c == "quit") {
    app.request_quit(true);
    return "";
  }
  throw std::invalid_argument("unknown command '" + c + "'");
}

}  // namespace cathflow::editor
