// cathflow/editor/script.hpp — scripted mode (`cathflow-editor --script FILE`).
//
// A small command language, one command per line ('#' starts a comment, "..." quotes a word):
//
//   open PATH                 new                       save [PATH]
//   add-node TYPE [X Y] [as ID]                         delete ID...
//   rename ID NEW_ID          move ID X Y               select ID...   select-all
//   link FROM.PORT TO.PORT    (the canvas's drag-and-drop path; refusals print core's reason)
//   drag-link FROM TO         (hold the drag on screen: lit ports, reason at the cursor)
//   release                   (drop the held drag)
//   unlink FROM TO            set-param NODE PARAM VALUE...   reset-param NODE PARAM
//   undo  redo  duplicate  copy  paste  layout  frame-all  zoom FACTOR  pan DX DY
//   run [live [SECONDS]]      stop      wait-run [TIMEOUT_S]
//   view problems|run|slice|mesh|overlay|curve       (bring a bottom tab forward)
//   screenshot PATH           frames N                echo TEXT...
//   expect-fail COMMAND...    (the command must be refused; the script fails otherwise)
//   expect-dirty yes|no       expect-nodes N   expect-links N   expect-state NODE STATE
//   autosave-now  crash  recover  discard-recovery  quit
//
// Each command runs between two frames of the real UI (menus, canvas and panels call the same
// App/Canvas/Document methods), then the UI draws at least one frame. Every command prints one
// line "FILE:LINE: COMMAND: ok|refused: REASON". A refused command (other than under
// expect-fail) makes the script's exit code 1; a bad script line (unknown command, wrong
// arguments) stops it with exit code 2.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace cathflow::editor {

class App;

class Script {
 public:
  bool load(const std::filesystem::path& file, std::string* error);
  /// Runs the next command when the previous one's frames are done; false when finished.
  bool step(App& app);
  int exit_code() const { return exit_code_; }

 private:
  struct Line {
    int number = 0;
    std::vector<std::string> words;
    std::string text;
  };
  /// Executes one command; returns "" when ok, else the refusal. Throws std::invalid_argument
  /// for a malformed line.
  std::string execute(App& app, const std::vector<std::string>& w, const std::string& rest_from_3);

  std::filesystem::path file_;
  std::vector<Line> lines_;
  std::size_t next_ = 0;
  int frames_left_ = 0;
  bool waiting_run_ = false;
  double wait_deadline_s_ = 0;
  int exit_code_ = 0;
  bool finished_ = false;
};

}  // namespace cathflow::editor
